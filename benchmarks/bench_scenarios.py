"""Benchmark: cost of extra depth scenarios (one terrain pass, outputs written).

Generates a synthetic DEM (``--size``², 5 m), then times ``hazardmap run`` (in a fresh
process, NetCDF + GeoTIFF written) with 1 scenario and with N scenarios (``--scenarios``,
default 10), median of ``--repeats``. Prints a markdown table with the cost of each extra
scenario as a ratio of the first (target ≤ 0.3) and writes ``results/scenarios.json``.

    python benchmarks/bench_scenarios.py --size 4096 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rasterio
from affine import Affine

HERE = Path(__file__).resolve().parent


def make_dem(path: Path, n: int) -> None:
    """Smooth synthetic mountains, 5 m cells, slopes 0–60°, written by row strips."""
    profile = {
        "driver": "GTiff",
        "width": n,
        "height": n,
        "count": 1,
        "dtype": "float32",
        "crs": "EPSG:32632",
        "transform": Affine(5, 0, 650_000, 0, -5, 5_230_000),
        "tiled": True,
        "nodata": -9999.0,
    }
    with rasterio.open(path, "w", **profile) as dst:
        for r0 in range(0, n, 1024):
            rows = min(1024, n - r0)
            y, x = np.mgrid[r0 : r0 + rows, 0:n].astype(np.float32) * 5.0
            z = (
                1500
                + 300 * np.sin(x / 900) * np.cos(y / 700)
                + 150 * np.sin(x / 230 + 1) * np.sin(y / 310)
                + 40 * np.cos(x / 60) * np.sin(y / 75)
            )
            dst.write(z.astype(np.float32), 1, window=rasterio.windows.Window(0, r0, n, rows))


def workflow(path: Path, dem: Path, depths: list[float], out: Path) -> Path:
    scen = "".join(f'[[scenario]]\nname = "s{i}"\ndepth_m = {d}\n' for i, d in enumerate(depths))
    path.write_text(
        f'[dem]\npath = "{dem}"\n{scen}[output]\ndir = "{out}"\nformats = ["netcdf", "geotiff"]\n'
    )
    return path


def run(wf: Path) -> float:
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "hazardmap.cli", "-q", "run", str(wf), "--overwrite"], check=True
    )
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=4096)
    parser.add_argument("--scenarios", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="hazardmap-scen-") as tmp:
        work = Path(tmp)
        dem = work / "dem.tif"
        make_dem(dem, args.size)
        depths = list(np.round(np.linspace(0.2, 0.8, args.scenarios), 3))
        one = workflow(work / "one.toml", dem, depths[:1], work / "out1")
        many = workflow(work / "many.toml", dem, depths, work / "outN")
        t1 = statistics.median(run(one) for _ in range(args.repeats))
        tn = statistics.median(run(many) for _ in range(args.repeats))
    extra = (tn - t1) / (args.scenarios - 1)
    result = {
        "size": args.size,
        "scenarios": args.scenarios,
        "repeats": args.repeats,
        "one_scenario_s": t1,
        "n_scenarios_s": tn,
        "per_extra_scenario_s": extra,
        "ratio_extra_to_first": extra / t1,
        "target": 0.3,
    }
    n = args.scenarios
    print(f"| size | 1 scenario | {n} scenarios | per extra scenario | ratio to first | target |")
    print("| --- | --- | --- | --- | --- | --- |")
    print(f"| {args.size}² | {t1:.1f} s | {tn:.1f} s | {extra:.2f} s | {extra / t1:.2f} | ≤ 0.3 |")
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "scenarios.json").write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
