"""Benchmark (issue 13, session 5): rows ``compute`` and ``scenario`` of ``bench_scale.py``
for two checkouts side by side, alternately, each round next to one ``gdaldem slope``.

Each round runs ``gdaldem slope -compute_edges`` and then, per checkout, one fresh child
(``bench_scale.COMPUTE``: DEM read untimed, a 256² warm-up, then ``map_hazard`` + ``load``
for 1 and for 3 scenarios, timed); the checkouts take turns in going first. Prints, per
checkout, the medians and the pair-by-pair ratios: compute / gdaldem and (t(3) − t(1)) / 2 /
t(1), plus the child's CPU time and minor page faults (the shared machine's load shows in
wall times; CPU time and faults do not depend on it as much).

Usage: ``python benchmarks/bench_compute.py --dem DEM.tif --base /path/to/old/checkout
[--rounds 5] [--env NAME=VALUE ...] [--base-env NAME=VALUE ...]`` (without ``--dem``: the
synthetic 8192² DEM of ``bench_scale.py`` in a temporary directory; ``--size`` to change
it; ``--base-env``: for the base's children only, e.g. ``--base . --base-env
NUMPY_MADVISE_HUGEPAGE=1`` compares this checkout with itself on huge pages).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_scale import COMPUTE, DEPTH_M, EXTRA_DEPTHS_M, REPO, write_dem


def child(tree: Path, dem: Path, extra_env: dict[str, str]) -> dict[str, Any]:
    """One compute child of checkout ``tree``: its times, CPU seconds and minor faults."""
    env = {**os.environ, **extra_env, "PYTHONPATH": str(tree)}
    depths = [str(d) for d in (DEPTH_M, *EXTRA_DEPTHS_M)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run(
        [sys.executable, "-c", COMPUTE, str(dem), "1", *depths],
        capture_output=True,
        text=True,
        env=env,
        check=True,
        cwd=tree,  # ``python -c`` puts the working directory first on sys.path
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    out: dict[str, Any] = json.loads(p.stdout)
    out["cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    out["sys_s"] = after.ru_stime - before.ru_stime
    out["minflt"] = after.ru_minflt - before.ru_minflt
    return out


def check_tree(tree: Path, extra_env: dict[str, str]) -> None:
    """The children of ``tree`` import its hazardmap (not the editable install's)."""
    env = {**os.environ, **extra_env, "PYTHONPATH": str(tree)}
    code = "import hazardmap; print(hazardmap.__file__)"
    p = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tree
    )
    if not Path(p.stdout.strip()).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"{tree}: the children would import {p.stdout.strip()}")


def gdaldem(dem: Path, work: Path) -> float:
    out = work / "gdaldem_slope.tif"
    t0 = time.perf_counter()
    subprocess.run(["gdaldem", "slope", "-compute_edges", "-q", str(dem), str(out)], check=True)
    wall = time.perf_counter() - t0
    out.unlink()
    return wall


def summary(name: str, runs: list[dict[str, Any]], g: list[float]) -> str:
    one = [r["one_s"][0] for r in runs]
    many = [r["many_s"][0] for r in runs]
    k = 1 + len(EXTRA_DEPTHS_M)
    extra = [(m - o) / (k - 1) / o for m, o in zip(many, one, strict=True)]
    compute = [o / gd for o, gd in zip(one, g, strict=True)]
    med = statistics.median
    return (
        f"{name}: compute {med(one):.2f} s = {med(compute):.2f}× gdaldem "
        f"(pairs {', '.join(f'{x:.2f}' for x in compute)}); "
        f"scenario {med(extra):.2f} (pairs {', '.join(f'{x:.2f}' for x in extra)}); "
        f"child CPU {med([r['cpu_s'] for r in runs]):.1f} s "
        f"(sys {med([r['sys_s'] for r in runs]):.1f}), "
        f"minor faults {med([r['minflt'] for r in runs]) / 1e3:.0f}k"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dem", type=Path, default=None)
    ap.add_argument("--size", type=int, default=8192)
    ap.add_argument("--base", type=Path, required=True, help="the checkout to compare with")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--env", action="append", default=[], help="NAME=VALUE for the children")
    ap.add_argument("--base-env", action="append", default=[], help="NAME=VALUE, base only")
    args = ap.parse_args(argv)
    extra_env = dict(e.split("=", 1) for e in args.env)
    base_env = {**extra_env, **dict(e.split("=", 1) for e in args.base_env)}
    envs = {"base": base_env, "this": extra_env}
    trees = {"base": args.base.resolve(), "this": REPO}
    for name, tree in trees.items():
        check_tree(tree, envs[name])
    with tempfile.TemporaryDirectory(prefix="hazardmap-compute-") as tmp:
        work = Path(tmp)
        dem = args.dem or write_dem(work / "dem.tif", args.size)
        g: list[float] = []
        runs: dict[str, list[dict[str, Any]]] = {n: [] for n in trees}
        for i in range(args.rounds):
            g.append(gdaldem(dem, work))
            order = list(trees) if i % 2 == 0 else list(reversed(trees))
            for name in order:
                runs[name].append(child(trees[name], dem, envs[name]))
            print(f"  round {i + 1}/{args.rounds}, gdaldem {g[-1]:.2f} s", file=sys.stderr)
    print(f"gdaldem median {statistics.median(g):.2f} s over {args.rounds} rounds")
    for name in trees:
        extra = " ".join(f"{k}={v}" for k, v in envs[name].items())
        print(summary(f"{name} ({trees[name]}{', ' + extra if extra else ''})", runs[name], g))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
