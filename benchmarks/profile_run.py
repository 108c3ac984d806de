"""Profile (issue 13, session 12): where a ``hazardmap run`` spends its time, by phase.

Runs ``python -m hazardmap.cli run WORKFLOW`` under py-spy (``record --subprocesses
--threads --format raw``: the run's threads and its picture worker process, sampled at
``--rate`` Hz) and sums the samples of every thread by what it was doing, from the deepest
frame that names it: imports, DEM and depth reading, the scenario layers (terrain, fused
kernels, weak-layer model, wind, connectivity), runout, the NetCDF writer, the GeoTIFF
writer (GDAL's COG copies included: a thread inside rasterio's copy is sampled in it), the
pictures (the worker process), the GeoPackage and the AvaFrame hand-off, the QGIS project,
waiting (a thread parked on a lock, a queue or a future), and the rest. A sample is a
thread seen running: the sums are thread-seconds (both cores busy give 2 s per second),
close to CPU seconds; py-spy counts a thread waiting for the GIL as running.

Prints a markdown table (thread-seconds per process and phase, the run's wall time) and the
hazardmap functions seen most (their deepest frame), and writes it to ``--results``.

Needs py-spy (``pip install py-spy``; on Linux it may need ``ptrace`` rights: run as the
user who may trace its children, or root).

Usage: ``python benchmarks/profile_run.py WORKFLOW [--out DIR] [--rate 100]
[--results benchmarks/results/profile_demo.md] [--keep-raw PATH] [-- RUN OPTIONS...]``
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: (phase, substrings of a frame): the deepest frame that matches a rule names the phase;
#: rules are tried from the leaf up, first match wins (so a GDAL copy inside the GeoTIFF
#: writer counts as GeoTIFF, an import inside a writer as an import).
RULES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("imports", ("<frozen importlib._bootstrap>",)),
    (
        "pictures",
        (
            "hazardmap/io/quicklook",
            "hazardmap/io/comparison_plots",
            "hazardmap/io/pictures",
            "hazardmap/io/png_file",
            "matplotlib/",
        ),
    ),
    ("NetCDF", ("hazardmap/io/netcdf", "hazardmap/io/hdf5_chunks", "netCDF4", "h5py/")),
    (
        "GeoTIFF",
        (
            "hazardmap/io/geotiff",
            "hazardmap/io/overviews",
            "hazardmap/io/strips",
            "hazardmap/io/band_stats",
            "hazardmap/io/styles",
            "hazardmap/io/encoding",
        ),
    ),
    ("GeoPackage", ("hazardmap/io/vector", "pyogrio/")),
    ("AvaFrame", ("hazardmap/io/avaframe",)),
    ("QGIS project", ("hazardmap/io/qgis_project",)),
    ("runout", ("hazardmap/kernels/runout", "hazardmap/fields/runout")),
    (
        "reading",
        (
            "hazardmap/io/dem",
            "hazardmap/io/depth",
            "hazardmap/io/band",
            "hazardmap/io/masked_read",
            "hazardmap/io/opener",
        ),
    ),
    (
        "scenario layers",
        ("hazardmap/kernels/", "hazardmap/fields/", "hazardmap/mapping/", "hazardmap/stream_run"),
    ),
    ("commit", ("hazardmap/io/staging", "hazardmap/io/atomic")),
)
#: Leaf frames of a thread that is parked, not working.
WAITING = re.compile(
    r"^(wait|_wait_for_tstate_lock|acquire|get|result|join|_worker|select|poll|read) \("
    r"|\(threading\.py|\(queue\.py|concurrent/futures/_base\.py"
)


def phase(frames: list[str]) -> str:
    """The phase of one sampled stack (its frames from the root to the leaf)."""
    if frames and WAITING.search(frames[-1]):
        return "waiting"
    for frame in reversed(frames):
        for name, needles in RULES:
            if any(n in frame for n in needles):
                return name
    return "other"


Seconds = dict[str, float]


def aggregate(lines: Iterable[str], rate: float) -> tuple[dict[str, Seconds], Seconds]:
    """Thread-seconds per process (``main``/``pictures``) and phase, and per hazardmap
    function (its deepest frame), from py-spy's raw lines (``frame;frame;... count``)."""
    per: dict[str, Seconds] = collections.defaultdict(lambda: collections.defaultdict(float))
    functions: Seconds = collections.defaultdict(float)
    for line in lines:
        stack, _, count = line.rstrip("\n").rpartition(" ")
        if not stack or not count.isdigit():
            continue
        frames = stack.split(";")
        child = any(f.startswith("process ") and "hazardmap.io.pictures" in f for f in frames)
        process = "pictures" if child else "main"
        body = [f for f in frames if not f.startswith(("process ", "thread "))]
        seconds = int(count) / rate
        kind = phase(body)
        per[process][kind] = per[process].get(kind, 0.0) + seconds
        ours = [f for f in body if "hazardmap/" in f]
        if ours:
            name = ours[-1].split(" (")[0] + " (" + ours[-1].split("hazardmap/")[-1]
            functions[name] = functions.get(name, 0.0) + seconds
    return per, functions


def table(per: dict[str, Seconds], wall: float, top: Seconds) -> str:
    """The markdown report."""
    phases = sorted(
        {p for c in per.values() for p in c},
        key=lambda p: -sum(c.get(p, 0.0) for c in per.values()),
    )
    procs = sorted(per, key=lambda p: p != "main")
    rows = [
        "| phase | " + " | ".join(procs) + " | total |",
        "| --- |" + " --- |" * (len(procs) + 1),
    ]
    for p in phases:
        vals = [per[q].get(p, 0.0) for q in procs]
        rows.append(f"| {p} | " + " | ".join(f"{v:.2f}" for v in vals) + f" | {sum(vals):.2f} |")
    totals = [sum(per[q].values()) for q in procs]
    rows.append("| **all** | " + " | ".join(f"{v:.2f}" for v in totals) + f" | {sum(totals):.2f} |")
    rows += [
        "",
        f"Wall time of the run under py-spy: {wall:.2f} s.",
        "",
        "| hazardmap function (deepest frame) | thread-s |",
        "| --- | --- |",
    ]
    most = sorted(top.items(), key=lambda kv: -kv[1])[:20]
    rows += [f"| `{name}` | {s:.2f} |" for name, s in most]
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("workflow", type=Path)
    ap.add_argument(
        "--out", type=Path, help="output directory of the run (default: a temporary one)"
    )
    ap.add_argument("--rate", type=float, default=100.0, help="samples per second")
    ap.add_argument("--results", type=Path, help="write the markdown report here")
    ap.add_argument("--keep-raw", type=Path, help="keep py-spy's raw samples here")
    argv = sys.argv[1:] if argv is None else argv
    cut = argv.index("--") if "--" in argv else len(argv)
    args = ap.parse_args(argv[:cut])
    args.run_options = argv[cut + 1 :]  # more options of hazardmap run, after --
    spy = shutil.which("py-spy")
    if spy is None:
        print("profile_run.py needs py-spy on PATH: pip install py-spy", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="hazardmap-profile-") as tmp:
        out = args.out or Path(tmp) / "out"
        raw = args.keep_raw or Path(tmp) / "samples.raw"
        run = [
            sys.executable,
            "-m",
            "hazardmap.cli",
            "run",
            str(args.workflow),
            "--overwrite",
            "--out",
            str(out),
            *args.run_options,
        ]
        cmd = [
            spy,
            "record",
            "--subprocesses",
            "--threads",
            "--format",
            "raw",
            "--rate",
            f"{args.rate:g}",
            "-o",
            str(raw),
            "--",
            *run,
        ]
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join(
                p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p
            ),
        }
        t0 = time.perf_counter()
        done = subprocess.run(cmd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if done.returncode != 0 or not raw.exists():
            print(done.stderr[-3000:], file=sys.stderr)
            return done.returncode or 1
        with raw.open() as f:
            per, top = aggregate(f, args.rate)
    head = (
        f"# Profile of `hazardmap run {args.workflow}` ({time.strftime('%Y-%m-%d %H:%M')})\n\n"
        f"`python benchmarks/profile_run.py {args.workflow}`: py-spy at {args.rate:g} Hz, "
        f"thread-seconds per process and phase (see the script's docstring).\n\n"
    )
    report = head + table(per, wall, top)
    print(report)
    if args.results:
        args.results.write_text(report, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
