"""hazard.nc's bands named by scenario in GDAL/QGIS (issue 14): ``hazard_bands/<var>.vrt``,
checked with ``gdalinfo -json`` (GDAL 3.6 labels the NetCDF's own bands ``scenario=``)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import netCDF4
import numpy as np
import pandas as pd
import pytest
import rasterio

from hazardmap.io.netcdf import open_result, write_netcdf
from hazardmap.io.netcdf_bands import BANDS_DIR, write_band_views
from hazardmap.mapping import map_hazard
from hazardmap.pipeline import run_workflow
from hazardmap.synthetic import synthetic_dem
from hazardmap.workflow import load_workflow

WORKFLOW = """
[dem]
synthetic = "valley"
size = [40, 50]
[sweep]
depth_m = [0.3, 0.5]
[output]
formats = ["netcdf", "geotiff"]
"""


def _gdalinfo(target: str, *extra: str) -> dict[str, Any]:
    done = subprocess.run(
        ["gdalinfo", "-json", *extra, target], capture_output=True, text=True, check=True
    )
    result: dict[str, Any] = json.loads(done.stdout)
    return result


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("bands")
    (tmp / "wf.toml").write_text(WORKFLOW)
    return run_workflow(load_workflow(tmp / "wf.toml"), out=tmp / "o").out_dir


def test_run__gdalinfo_names_each_band_by_its_scenario(run_dir: Path) -> None:
    # the NetCDF itself: GDAL 3.6 gives a string dimension's bands an empty label
    raw = _gdalinfo(f'NETCDF:"{run_dir / "hazard.nc"}":hazard_class')
    assert [b["metadata"][""]["NETCDF_DIM_scenario"] for b in raw["bands"]] == ["", ""]
    info = _gdalinfo(str(run_dir / BANDS_DIR / "hazard_class.vrt"))
    assert [b["description"] for b in info["bands"]] == ["hs30", "hs50"]
    assert [b["metadata"][""]["scenario"] for b in info["bands"]] == ["hs30", "hs50"]
    assert info["bands"][1]["metadata"][""]["depth_mean_m"] == "0.5"
    # a class layer opens paletted (colour table + category names), nodata 255
    band = info["bands"][0]
    assert band["type"] == "Byte" and band["colorInterpretation"] == "Palette"
    assert band["noDataValue"] == 255
    assert band["categories"][:4] == [
        "no_collapse_domain",
        "stable_whumpf_only",
        "remote_trigger_zone",
        "triggerable",
    ]
    floats = _gdalinfo(str(run_dir / BANDS_DIR / "stress_ratio.vrt"))
    assert [b["description"] for b in floats["bands"]] == ["hs30", "hs50"]
    assert floats["bands"][0]["type"] == "Float32" and floats["bands"][0]["unit"] == "1"
    assert floats["coordinateSystem"]["wkt"] and floats["size"] == [50, 40]


def test_run__vrt_bands_hold_the_netcdf_values(run_dir: Path) -> None:
    back = open_result(run_dir / "hazard.nc")
    assert list(back["scenario"].values) == ["hs30", "hs50"]  # xarray: names, as before
    for name in ("hazard_class", "stress_ratio"):
        with rasterio.open(run_dir / BANDS_DIR / f"{name}.vrt") as src:
            assert src.descriptions == ("hs30", "hs50")
            assert src.transform == back.rio.transform() and src.crs == back.rio.crs
            for i, scen in enumerate(("hs30", "hs50"), start=1):
                got = src.read(i, masked=True).astype(np.float64).filled(np.nan)
                want = back[name].sel(scenario=scen).values.astype(np.float64)
                if name == "hazard_class":
                    want = np.where(want == 255, np.nan, want)
                np.testing.assert_allclose(got, want, rtol=0, atol=0, equal_nan=True)
    back.close()


def test_names_survive_statistics_and_a_moved_folder(run_dir: Path, tmp_path: Path) -> None:
    moved = tmp_path / "moved"
    shutil.copytree(run_dir, moved)
    vrt = str(moved / BANDS_DIR / "hazard_class.vrt")
    stats = _gdalinfo(vrt, "-stats")  # GDAL saves statistics (a PAM sidecar would lose names)
    assert stats["bands"][1]["maximum"] == 3
    again = _gdalinfo(vrt)
    assert [b["description"] for b in again["bands"]] == ["hs30", "hs50"]
    assert again["bands"][1]["metadata"][""]["STATISTICS_MAXIMUM"] == "3"


def test_series__time_axis_kept_bands_named_by_scenario(tmp_path: Path) -> None:
    ds = map_hazard(synthetic_dem("valley", shape=(20, 30)), {"d1": 0.4, "d2": 0.6})
    times = pd.date_range("2026-01-01", periods=2, freq="1D").to_numpy()
    ds = ds.assign_coords(time=("scenario", times, {"standard_name": "time"}))
    write_netcdf(ds, tmp_path / "hazard.nc")
    paths = write_band_views(tmp_path / "hazard.nc")
    assert tmp_path / BANDS_DIR / "hazard_class.vrt" in paths
    assert not any(p.stem in ("elevation", "slope") for p in paths)  # (y, x): one band
    raw = _gdalinfo(f'NETCDF:"{tmp_path / "hazard.nc"}":hazard_class')
    assert [b["metadata"][""]["NETCDF_DIM_time"] for b in raw["bands"]] == ["490896", "490920"]
    info = _gdalinfo(str(tmp_path / BANDS_DIR / "hazard_class.vrt"))
    assert [b["description"] for b in info["bands"]] == ["d1", "d2"]
    assert info["bands"][1]["metadata"][""]["time"] == "2026-01-02T00:00:00"
    with netCDF4.Dataset(tmp_path / "hazard.nc") as nc:  # the file is not touched
        assert nc["hazard_class"].dimensions == ("time", "y", "x")


def test_run__views_of_the_layers_written_as_geotiffs(run_dir: Path) -> None:
    views = {p.stem for p in (run_dir / BANDS_DIR).glob("*.vrt")}
    tifs = {p.stem for p in (run_dir / "hs30").glob("*.tif")}
    assert list((run_dir / "changes").glob("*.tif"))  # a sweep's pair: change layers
    assert views == tifs | {"change"} and "hazard_class" in views
    with netCDF4.Dataset(run_dir / "hazard.nc") as nc:  # more banded layers in the NetCDF
        assert {"shear_stress", "slab_thickness"} <= set(nc.variables) - views


def test_layers__only_those_asked(tmp_path: Path) -> None:
    ds = map_hazard(synthetic_dem("valley", shape=(20, 30)), {"d1": 0.4, "d2": 0.5})
    write_netcdf(ds, tmp_path / "hazard.nc")
    paths = write_band_views(tmp_path / "hazard.nc", {"hazard_class", "slope", "nothing"})
    assert paths == [tmp_path / BANDS_DIR / "hazard_class.vrt"]


def test_no_banded_variable__no_folder(tmp_path: Path) -> None:
    ds = map_hazard(synthetic_dem("valley", shape=(20, 30)), {"d1": 0.4})
    write_netcdf(ds[["elevation", "slope"]], tmp_path / "hazard.nc")
    assert write_band_views(tmp_path / "hazard.nc") == []
    assert not (tmp_path / BANDS_DIR).exists()


def test_netcdf_only_run__band_views_of_the_standard_layers(tmp_path: Path) -> None:
    (tmp_path / "wf.toml").write_text(WORKFLOW.replace('["netcdf", "geotiff"]', '["netcdf"]'))
    out = run_workflow(load_workflow(tmp_path / "wf.toml"), out=tmp_path / "o").out_dir
    assert not list(out.rglob("*.tif"))  # no GeoTIFFs asked, none written
    views = {p.stem for p in (out / BANDS_DIR).glob("*.vrt")}
    assert {"hazard_class", "stress_ratio", "change"} <= views
    assert "shear_stress" not in views  # the standard set, as the GeoTIFFs would be
    info = _gdalinfo(str(out / BANDS_DIR / "hazard_class.vrt"))
    assert [b["description"] for b in info["bands"]] == ["hs30", "hs50"]
