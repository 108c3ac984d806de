"""Benchmark (issue 13, session 6): the demo with its PNGs drawn by the picture worker
process (``hazardmap.io.pictures``, what ``hazardmap run`` does on ≥ 2 cores) against the
same run drawing them in its own process (the session-5 way), alternately in fresh children.

Prints per variant the wall times, the median, the CPU seconds of the child (worker
included) and the pair-by-pair ratio worker / in-process.

Usage: ``python benchmarks/bench_pictures.py [--rounds 5] [--workflow workflows/demo.toml]``
(run from the repository root; the children import this checkout).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: One run of the workflow (argv: workflow, out dir, variant "worker" or "here").
RUN = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from hazardmap import outputs, pipeline
    from hazardmap.workflow import load_workflow
    if sys.argv[3] == "here":  # the pictures drawn in this process, as before the worker
        pipeline.start_pictures = lambda formats: None
    wf = load_workflow(Path(sys.argv[1]))
    pipeline.run_workflow(wf, out=Path(sys.argv[2]), overwrite=True)
    """
)


def one(workflow: Path, out: Path, variant: str) -> tuple[float, float]:
    """Wall and CPU seconds (the child and its worker) of one run."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-c", RUN, str(workflow), str(out), variant],
        check=True,
        env=env,
        cwd=REPO,
        capture_output=True,
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--workflow", type=Path, default=REPO / "workflows" / "demo.toml")
    args = ap.parse_args(argv)
    times: dict[str, list[tuple[float, float]]] = {"worker": [], "here": []}
    with tempfile.TemporaryDirectory() as tmp:
        one(args.workflow, Path(tmp) / "warm", "here")  # numba caches, font cache: untimed
        for r in range(args.rounds):
            order = ("worker", "here") if r % 2 == 0 else ("here", "worker")
            for variant in order:
                times[variant].append(one(args.workflow, Path(tmp) / variant, variant))
    for variant, runs in times.items():
        walls = [w for w, _ in runs]
        cpus = [c for _, c in runs]
        print(
            f"{variant:6s} wall {' '.join(f'{w:.2f}' for w in walls)} s, "
            f"median {statistics.median(walls):.2f} s; CPU median {statistics.median(cpus):.2f} s"
        )
    pairs = [w[0] / h[0] for w, h in zip(times["worker"], times["here"], strict=True)]
    print(
        f"worker / here, pair by pair: {' '.join(f'{p:.2f}' for p in pairs)}; "
        f"median {statistics.median(pairs):.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
