"""Memory of a series run, mapped and written to hazard.nc, is bounded by about one step
(issue 17).

Two fresh processes map the same synthetic series, 6 and 24 daily steps, on a small grid, and
write hazard.nc (with the day-to-day change layers); the peak RSS of the longer one may exceed
the shorter one's by much less than the 18 extra steps' size (here: less than 2 steps'
worth). Before the step-by-step writer (every step of a block computed at once, and
netCDF-C's 64 MiB chunk cache per variable keeping every step read back) the difference was
~28-36 steps' worth.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from pyproj import CRS

from hazardmap.io.geotiff import write_geotiff
from hazardmap.synthetic import synthetic_dem

ROOT = Path(__file__).resolve().parents[1]
SIDE = 384

CHILD = """
import json, resource, sys
from pathlib import Path
from hazardmap.fields.change import with_changes
from hazardmap.io.netcdf import write_netcdf
from hazardmap.pipeline import map_workflow
from hazardmap.series_run import expand_series
from hazardmap.workflow import load_workflow
wf = load_workflow(Path(sys.argv[1]))
ds = with_changes(map_workflow(wf, int(sys.argv[3]) or None), list(expand_series(wf).compare_pairs))
write_netcdf(ds, Path(sys.argv[2]))
print(json.dumps({"peak_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def _inputs(tmp: Path, steps: int) -> Path:
    dem = synthetic_dem("valley", shape=(SIDE, SIDE), cell_size_m=5.0, slope_deg=35.0)
    write_geotiff(dem, tmp / "dem.tif")
    x, y = dem["x"].values, dem["y"].values
    rng = np.random.default_rng(1)
    base = 40.0 + 30.0 * rng.random((SIDE, SIDE), dtype=np.float32)  # cm
    days = np.arange(steps, dtype=np.float32)[:, None, None]
    hs = (base[None] * (0.5 + 0.05 * (days % 12))).astype(np.float32)
    crs = CRS.from_user_input(dem.rio.crs.to_wkt())
    xr.Dataset(
        {
            "hs": (("time", "y", "x"), hs, {"units": "cm", "grid_mapping": "crs"}),
            "crs": ((), np.int32(0), {"crs_wkt": crs.to_wkt()}),
        },
        coords={"time": pd.date_range("2026-01-01", periods=steps), "x": x, "y": y},
    ).to_netcdf(tmp / "hs.nc")
    wf = tmp / "wf.toml"
    wf.write_text(
        f'[dem]\npath = "{tmp / "dem.tif"}"\n[[scenario]]\nname = "s"\n'
        f'depth_raster = "{tmp / "hs.nc"}"\nvariable = "hs"\n'
        f'[output]\ndir = "{tmp / "out"}"\nformats = ["netcdf"]\n'
    )
    return wf


def _peak_and_step_bytes(tmp: Path, steps: int, chunks: int) -> tuple[float, float]:
    tmp.mkdir()
    wf = _inputs(tmp, steps)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(wf), str(tmp / "hazard.nc"), str(chunks)],
        check=True,
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
    )
    peak = json.loads(done.stdout.strip().splitlines()[-1])["peak_kib"] * 1024.0
    with xr.open_dataset(tmp / "hazard.nc") as ds:
        assert ds.sizes["time"] == steps
        per_step = sum(float(v.nbytes) for v in ds.data_vars.values() if "time" in v.dims)
    return peak, per_step / steps


@pytest.mark.parametrize("chunks", [0, 256], ids=["numpy", "dask"])
def test_peak_rss_does_not_grow_with_the_steps(tmp_path: Path, chunks: int) -> None:
    few, step_bytes = _peak_and_step_bytes(tmp_path / "few", 6, chunks)
    many, _ = _peak_and_step_bytes(tmp_path / "many", 24, chunks)
    assert step_bytes > 3e6  # a step is big enough for the difference to show (~4.7 MB)
    assert many - few < 2 * step_bytes, (many - few) / step_bytes
