"""What a run's GeoTIFFs share (issue 13): the grid read once, equal layers copied."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rasterio
import xarray as xr

from hazardmap.fields.layers import ALL_LAYERS
from hazardmap.io import geotiff
from hazardmap.io.geotiff_run import (
    SameLayers,
    copy_geotiff,
    layer_statistics,
    run_grid,
    same_attrs,
    sidecars,
)
from hazardmap.mapping import map_hazard
from hazardmap.synthetic import synthetic_dem


@pytest.fixture(scope="module")
def ds() -> xr.Dataset:
    dem = synthetic_dem("valley", shape=(40, 50), slope_deg=35.0)
    return map_hazard(dem, {"hs40": 0.40, "hs60": 0.60}, layers=ALL_LAYERS)


def test_run_grid__the_layer_profile_of_write_geotiff(ds: xr.Dataset, tmp_path: Path) -> None:
    grid = run_grid(ds)
    geotiff.write_geotiff(ds["slope"], tmp_path / "a.tif", grid=grid)
    geotiff.write_geotiff(ds["slope"], tmp_path / "b.tif")  # grid read from the layer
    assert (tmp_path / "a.tif").read_bytes() == (tmp_path / "b.tif").read_bytes()
    with rasterio.open(tmp_path / "a.tif") as src:
        assert src.transform == ds.rio.transform() and src.crs == ds.rio.crs


def test_same_layers__equal_layer_found_other_values_or_attrs_not(ds: xr.Dataset) -> None:
    same = SameLayers()
    first = ds["critical_depth"].sel(scenario="hs40")  # does not depend on the depth
    assert same.earlier(first) is None
    same.remember(first, Path("hs40/critical_depth.tif"))
    assert same.earlier(ds["critical_depth"].sel(scenario="hs60")) == Path(
        "hs40/critical_depth.tif"
    )
    other = first.copy(data=np.where(np.isnan(first.values), first.values, first.values + 1))
    assert same.earlier(other) is None
    renamed = first.copy()
    renamed.attrs["units"] = "cm"
    assert same.earlier(renamed) is None
    assert same.earlier(ds["shear_stress"].sel(scenario="hs60")) is None  # never seen


def test_same_layers__lazy_layers_neither_remembered_nor_matched(ds: xr.Dataset) -> None:
    same = SameLayers()
    lazy = ds["critical_depth"].sel(scenario="hs40").chunk(16)
    same.remember(lazy, Path("x.tif"))
    assert same.written == {}
    same.remember(ds["critical_depth"].sel(scenario="hs40"), Path("x.tif"))
    assert same.earlier(lazy) is None


def test_same_attrs__arrays_compared_as_arrays() -> None:
    a = {"flag_values": np.array([0, 1, 2], np.uint8), "units": "1"}
    assert same_attrs(a, {"flag_values": np.array([0, 1, 2], np.uint8), "units": "1"})
    assert not same_attrs(a, {"flag_values": np.array([0, 1, 3], np.uint8), "units": "1"})
    assert not same_attrs(a, {"units": "1"})


def test_copy_geotiff__the_file_and_sidecars_the_writer_writes(
    ds: xr.Dataset, tmp_path: Path
) -> None:
    """A categorical layer has a .tif, a .tif.aux.xml and a .qml: the copy of the file
    written for one scenario is byte for byte the file written for the other."""
    hs40 = ds["hazard_class"].sel(scenario="hs40")
    a, b, c = (tmp_path / d / "hazard_class.tif" for d in "abc")
    for path in (a, b, c):
        path.parent.mkdir()
    geotiff.write_geotiff(hs40, a)
    geotiff.write_geotiff(hs40, b)
    copy_geotiff(a, c)
    for written, copied in zip(sidecars(b), sidecars(c), strict=True):
        assert written.is_file() and copied.read_bytes() == written.read_bytes()


def test_layer_statistics__the_tags_write_geotiff_computes(ds: xr.Dataset, tmp_path: Path) -> None:
    """Statistics computed ahead (in one burst, issue 13) give the file written without."""
    shear = ds["shear_stress"].sel(scenario="hs60")
    stats = layer_statistics(shear)
    assert set(stats) >= {"STATISTICS_MEAN", "STATISTICS_STDDEV"}
    geotiff.write_geotiff(shear, tmp_path / "ahead.tif", statistics=stats)
    geotiff.write_geotiff(shear, tmp_path / "here.tif")
    assert (tmp_path / "ahead.tif").read_bytes() == (tmp_path / "here.tif").read_bytes()
    with rasterio.open(tmp_path / "here.tif") as src:
        assert src.tags(1)["STATISTICS_STDDEV"] == stats["STATISTICS_STDDEV"]
    assert layer_statistics(ds["hazard_class"].sel(scenario="hs60")) == {}  # categorical
    assert layer_statistics(shear.chunk(16)) == {}  # lazy: summed by the block writer
