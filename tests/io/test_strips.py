"""The strip writers of a streamed run (issue 13): the in-memory writers' files, by rows."""

from __future__ import annotations

from pathlib import Path

import netCDF4
import numpy as np
import pytest
import rasterio
import xarray as xr

from hazardmap.io import geotiff, netcdf
from hazardmap.io.strips import GeotiffRows, NetcdfRows
from hazardmap.mapping import map_hazard
from hazardmap.synthetic import synthetic_dem


@pytest.fixture(scope="module")
def ds() -> xr.Dataset:
    dem = synthetic_dem("valley", shape=(1100, 300), slope_deg=35.0)
    dem[700:705, 40:60] = np.nan
    return map_hazard(dem, {"hs45": 0.45})


def test_geotiff_rows_write_what_write_geotiff_writes(tmp_path: Path, ds: xr.Dataset) -> None:
    for name in ("stress_ratio", "hazard_class"):
        da = ds[name].isel(scenario=0)
        ref, new = tmp_path / f"ref_{name}.tif", tmp_path / f"new_{name}.tif"
        geotiff.write_geotiff(da, ref, {"hazardmap_version": "x"})
        rows = GeotiffRows(da, new, {"hazardmap_version": "x"})
        for r0 in range(0, da.shape[0], 512):  # two full strips and a partial one
            rows.write(np.asarray(da.values[r0 : r0 + 512]), r0)
        rows.finish()
        assert not (tmp_path / f".{new.name}.strips.tif").exists()  # the temporary is gone
        with rasterio.open(ref) as a, rasterio.open(new) as b:
            assert a.tags(1) == b.tags(1) and a.tags() == b.tags()
            np.testing.assert_array_equal(a.read(1), b.read(1))
            assert a.overviews(1) == b.overviews(1)
        assert ref.with_suffix(".qml").read_text() == new.with_suffix(".qml").read_text()


def test_strips_must_start_on_the_chunk_grid(tmp_path: Path, ds: xr.Dataset) -> None:
    da = ds["slope"]
    rows = GeotiffRows(da, tmp_path / "slope.tif", {})
    with pytest.raises(ValueError, match="not aligned"):
        rows.write(np.asarray(da.values[100:200]), 100)
    rows.abort()
    assert not list(tmp_path.glob("*.tif"))  # nothing left behind
    out, encoding = netcdf.cf_dataset(ds)
    netcdf.write_structure(out, encoding, tmp_path / "h.nc", [str(n) for n in out.data_vars])
    nc = NetcdfRows(tmp_path / "h.nc")
    with pytest.raises(ValueError, match="chunk grid"):
        nc.write("slope", np.asarray(da.values[100:200]), 100, None)
    nc.write("slope", np.asarray(da.values), 0, None)
    nc.close({"depth_mean_m": np.array([0.25])})
    with netCDF4.Dataset(tmp_path / "h.nc") as f:
        np.testing.assert_array_equal(f["slope"][:].filled(np.nan), ds["slope"].values)
        assert float(f["depth_mean_m"][0]) == 0.25
