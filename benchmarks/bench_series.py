"""Benchmark: a 365-step snow-depth time series on the bundled DEM, both backends (issue 17).

Makes a daily series of ``--steps`` steps (default 365) from the bundled synthetic storm
cycle (data/tirol_wog_hs_series.nc, its 10 days repeated with a seasonal ramp), then runs
``hazardmap run`` on it (NetCDF only: every step, the season products and the day-to-day
change layers) in a fresh process per backend, in memory and chunked on dask
(``--chunk-size``), each also with ``--base-steps`` steps (default 10) in the same run, so
the memory growth per step is a same-run difference. Records wall time, per-step time, peak
RSS (the child's own ``ru_maxrss``), peak RSS per DEM cell and hazard.nc size; prints a
markdown table and writes ``results/series.json`` and ``results/series.md``.

``--read-once-result`` also measures the proposed change to ``io.netcdf.open_result`` (the
reopened hazard.nc read with a 1 MiB chunk cache per variable, as the series' steps are).

    python benchmarks/bench_series.py --steps 365 --chunk-size 256
    python benchmarks/bench_series.py --steps 24 --base-steps 6       # quick
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SAMPLE = ROOT / "data" / "tirol_wog_hs_series.nc"
DEM = ROOT / "data" / "tirol_wog_5m.tif"
DEM_SHAPE = (555, 490)  # rows, cols


def make_series(path: Path, steps: int) -> None:
    """``steps`` daily steps: the sample's 10-day cycle repeated, scaled 0.6 .. 1.4 over time."""
    with xr.open_dataset(SAMPLE) as src:
        cycle = src["hs"].values  # cm
        ramp = 0.6 + 0.8 * np.arange(steps) / max(1, steps - 1)
        hs = (cycle[np.arange(steps) % cycle.shape[0]] * ramp[:, None, None]).astype(np.float32)
        ds = xr.Dataset(
            {"hs": (("time", "y", "x"), hs, dict(src["hs"].attrs)), "crs": src["crs"]},
            coords={
                "time": pd.date_range("2025-11-01", periods=steps, freq="1D"),
                "y": src["y"],
                "x": src["x"],
            },
        )
        ds.to_netcdf(path)


def workflow(path: Path, series: Path, out: Path) -> Path:
    path.write_text(
        f'[dem]\npath = "{DEM}"\n[[scenario]]\nname = "season"\n'
        f'depth_raster = "{series}"\nvariable = "hs"\n'
        f'[output]\ndir = "{out}"\nformats = ["netcdf"]\n'
    )
    return path


CHILD = """
import json, resource, sys, time
import netCDF4
from pathlib import Path
if sys.argv[3] == "1":  # the proposed open_result: a 1 MiB chunk cache per variable
    import hazardmap.io.netcdf as nc, hazardmap.outputs as outputs
    original = nc.open_result
    def open_result(path, chunks=None):
        old = netCDF4.get_chunk_cache()
        netCDF4.set_chunk_cache(nc.READ_ONCE_CACHE_BYTES)
        try:
            return original(path, chunks)
        finally:
            netCDF4.set_chunk_cache(*old)
    outputs.open_result = open_result
from hazardmap.cli.main import main
start = time.perf_counter()
code = main(["run", sys.argv[1], "--overwrite", "-q", "--chunk-size", sys.argv[2]])
seconds = time.perf_counter() - start
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"seconds": seconds, "peak_rss_mib": peak, "code": code}))
"""


def run(wf: Path, chunks: int, read_once: bool) -> dict[str, float]:
    """Seconds and peak RSS (MiB) of ``hazardmap run`` in a fresh process (0: in memory)."""
    cmd = [sys.executable, "-c", CHILD, str(wf), str(chunks), "1" if read_once else "0"]
    done = subprocess.run(cmd, check=True, cwd=ROOT, capture_output=True, text=True)
    result: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def measure(tmp: Path, steps: int, chunks: int, read_once: bool) -> dict[str, Any]:
    """One run of ``steps`` steps: its times, memory and output size."""
    case = tmp / f"{steps}_{chunks}_{int(read_once)}"
    case.mkdir()
    series = case / "hs.nc"
    make_series(series, steps)
    out = case / "out"
    r = run(workflow(case / "season.toml", series, out), chunks, read_once)
    size = (out / "hazard.nc").stat().st_size / 2**20
    shutil.rmtree(case)
    cells = DEM_SHAPE[0] * DEM_SHAPE[1]
    return {
        "steps": steps,
        "backend": f"dask {chunks}" if chunks else "numpy",
        "open_result_read_once": read_once,
        "seconds": round(r["seconds"], 1),
        "seconds_per_step": round(r["seconds"] / steps, 3),
        "peak_rss_mib": round(r["peak_rss_mib"], 1),
        "peak_rss_bytes_per_cell": round(r["peak_rss_mib"] * 2**20 / cells),
        "hazard_nc_mib": round(size, 1),
    }


def table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| steps | backend | open_result read-once | s | s/step | peak RSS MiB "
        "| RSS B/cell | hazard.nc MiB |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['steps']} | {r['backend']} | {'yes' if r['open_result_read_once'] else 'no'} "
            f"| {r['seconds']} | {r['seconds_per_step']} | {r['peak_rss_mib']} "
            f"| {r['peak_rss_bytes_per_cell']} | {r['hazard_nc_mib']} |"
        )
    return "\n".join(lines)


def growth(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Same-run memory growth per extra step, per backend and variant (MiB per step)."""
    out = []
    for r in rows:
        base = [
            b
            for b in rows
            if b["steps"] < r["steps"]
            and (b["backend"], b["open_result_read_once"])
            == (r["backend"], r["open_result_read_once"])
        ]
        if base:
            b = base[0]
            per = (r["peak_rss_mib"] - b["peak_rss_mib"]) / (r["steps"] - b["steps"])
            out.append(
                {
                    "backend": r["backend"],
                    "open_result_read_once": r["open_result_read_once"],
                    "steps": [b["steps"], r["steps"]],
                    "rss_mib_per_extra_step": round(per, 3),
                    "seconds_ratio": round(r["seconds"] / b["seconds"], 2),
                }
            )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=365)
    ap.add_argument("--base-steps", type=int, default=10)
    ap.add_argument("--chunk-size", type=int, default=256, help="block size of the dask run")
    ap.add_argument("--read-once-result", action="store_true")
    ap.add_argument("--name", default="series", help="results/<name>.json and .md")
    args = ap.parse_args()
    variants = [False, True] if args.read_once_result else [False]
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-series-") as tmp:
        for read_once in variants:
            for chunks in (0, args.chunk_size):
                for steps in (args.base_steps, args.steps):
                    rows.append(measure(Path(tmp), steps, chunks, read_once))
                    print(json.dumps(rows[-1]), flush=True)
    result = {
        "dem_shape": list(DEM_SHAPE),
        "cores": os.cpu_count(),
        "note": "machine shared with other helpers' jobs (loaded); one run per case",
        "runs": rows,
        "growth": growth(rows),
    }
    text = table(rows)
    print(text)
    (HERE / "results" / f"{args.name}.json").write_text(json.dumps(result, indent=2) + "\n")
    (HERE / "results" / f"{args.name}.md").write_text(
        f"# bench_series ({args.steps} steps, bundled DEM {DEM_SHAPE[1]} x {DEM_SHAPE[0]})\n\n"
        f"{text}\n\nGrowth per extra step (same run):\n\n"
        + "\n".join(f"- {json.dumps(g)}" for g in result["growth"])
        + "\n"
    )


if __name__ == "__main__":
    main()
