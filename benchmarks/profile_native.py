"""Profile (issue 13, session 14): the CPU of a ``hazardmap run`` by library, C included.

py-spy (``profile_run.py``) sees Python frames: a thread inside GDAL's COG copy counts as
"GeoTIFF" whether it compresses, copies tiles or waits for the GIL. This script runs the
same command under Linux ``perf record`` (every thread of the run and of its picture
worker, sampled at ``--rate`` Hz of CPU time) and sums the samples by the shared library
(perf's "dso") they were taken in: ZSTD (inside rasterio's bundled libblosc), ISA-L's
deflate, libtiff (the floating-point predictor, tile packing), GDAL, HDF5, the kernel (page
cache copies of ``write``/``read``, page faults), the Python interpreter, numba's compiled
kernels (``[JIT]``), numpy, libc (``memcpy``, ``malloc``), libm (``atan2``, ``exp``,
``cbrt``), matplotlib (FreeType, Agg) and the rest. A sample is one CPU busy for 1/rate s,
so the sums are CPU seconds (two busy cores give 2 s per second of wall).

Prints a markdown table (CPU seconds per group, their share, the largest libraries of
each) and writes it to ``--results``.

Needs ``perf`` (Debian: ``apt-get install linux-perf``) and the right to use it (root, or
``kernel.perf_event_paranoid`` ≤ 1).

Usage: ``python benchmarks/profile_native.py WORKFLOW [--rate 499] [--results PATH]
[-- RUN OPTIONS...]``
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

#: (group, substrings of a library's name): the first group that matches names it.
GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("ZSTD (GeoTIFF tiles; in rasterio's libblosc)", ("libblosc", "libzstd")),
    ("deflate (ISA-L: NetCDF chunks, PNG)", ("isal",)),
    ("libtiff (predictor, tiles)", ("libtiff",)),
    ("GDAL", ("libgdal",)),
    ("HDF5, netCDF", ("libhdf5", "h5", "netCDF4", "libnetcdf")),
    ("kernel (page cache copies, page faults)", ("[kernel",)),
    ("Python interpreter", ("libpython",)),
    ("numba kernels (JIT)", ("[JIT]", "libllvmlite", "_dispatcher", "_nrt_python")),
    ("numpy", ("_multiarray_umath", "numpy", "libscipy_openblas")),
    ("scipy", ("_nd_image", "_ni_label", "scipy")),
    ("libc (memcpy, malloc)", ("libc.so", "libc-", "ld-linux")),
    ("libm (atan2, exp, cbrt)", ("libm.so", "libm-")),
    ("matplotlib (FreeType, Agg)", ("ft2font", "_backend_agg", "_image", "_path")),
    ("GEOS, SQLite, PROJ", ("libgeos", "libsqlite", "libproj")),
)

LINE = re.compile(r"^\s*([\d.]+)%\s+(\d+)\s+(.+?)\s*$")


def group(dso: str) -> str:
    """The group of one library name."""
    for name, needles in GROUPS:
        if any(n in dso for n in needles):
            return name
    return "other"


def by_library(lines: Iterable[str], rate: float) -> dict[str, float]:
    """CPU seconds per library from ``perf report -n --sort dso --stdio`` lines."""
    seconds: dict[str, float] = collections.defaultdict(float)
    for line in lines:
        if line.startswith("#"):
            continue
        m = LINE.match(line)
        if m:
            dso = re.sub(r"\[JIT\] tid \d+", "[JIT]", m.group(3))
            seconds[dso] += int(m.group(2)) / rate
    return seconds


def table(libs: dict[str, float], wall: float) -> str:
    """The markdown report: groups by CPU seconds, with their largest libraries."""
    groups: dict[str, dict[str, float]] = collections.defaultdict(dict)
    for dso, s in libs.items():
        groups[group(dso)][dso] = s
    total = sum(libs.values())
    rows = ["| group | CPU s | share | largest libraries (CPU s) |", "| --- | --- | --- | --- |"]
    for name, members in sorted(groups.items(), key=lambda kv: -sum(kv[1].values())):
        s = sum(members.values())
        top = sorted(members.items(), key=lambda kv: -kv[1])[:2]
        libs_text = ", ".join(f"`{Path(d).name[:40]}` {v:.2f}" for d, v in top)
        rows.append(f"| {name} | {s:.2f} | {100 * s / total:.1f} % | {libs_text} |")
    rows.append(f"| **all** | **{total:.2f}** | 100 % | |")
    rows += ["", f"Wall time of the run under perf: {wall:.2f} s (CPU / wall: {total / wall:.2f})."]
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("workflow", type=Path)
    ap.add_argument("--rate", type=float, default=499.0, help="samples per CPU second")
    ap.add_argument("--results", type=Path, help="write the markdown report here")
    argv = sys.argv[1:] if argv is None else argv
    cut = argv.index("--") if "--" in argv else len(argv)
    args = ap.parse_args(argv[:cut])
    run_options = argv[cut + 1 :]  # more options of hazardmap run, after --
    perf = shutil.which("perf")
    if perf is None:
        print("profile_native.py needs perf on PATH (apt-get install linux-perf)", file=sys.stderr)
        return 2
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p),
    }
    with tempfile.TemporaryDirectory(prefix="hazardmap-perf-") as tmp:
        data = Path(tmp) / "perf.data"
        run = [sys.executable, "-m", "hazardmap.cli", "run", str(args.workflow), "--overwrite"]
        run += ["--out", str(Path(tmp) / "out"), "-q", *run_options]
        cmd = [perf, "record", "-F", f"{args.rate:g}", "-o", str(data), "--", *run]
        t0 = time.perf_counter()
        done = subprocess.run(cmd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if done.returncode != 0 or not data.exists():
            print(done.stderr[-3000:], file=sys.stderr)
            return done.returncode or 1
        report = subprocess.run(
            [perf, "report", "-i", str(data), "-n", "--sort", "dso", "--stdio"],
            capture_output=True,
            text=True,
            check=True,
        )
    libs = by_library(report.stdout.splitlines(), args.rate)
    shown = " ".join([str(args.workflow), *(["--", *run_options] if run_options else [])])
    head = (
        f"# CPU by library of `hazardmap run {args.workflow.name}` "
        f"({time.strftime('%Y-%m-%d %H:%M')})\n\n"
        f"`python benchmarks/profile_native.py {shown}`: perf at {args.rate:g} Hz, CPU "
        f"seconds of every thread of the run and its picture worker by library (see the "
        f"script's docstring).\n\n"
    )
    text = head + table(libs, wall)
    print(text)
    if args.results:
        args.results.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
