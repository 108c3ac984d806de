"""COG overviews computed while a layer is written (issue 13): GDAL's levels, GDAL's file.

The reference is GDAL itself: its COG driver computing the overviews of the same layer
(``OVERVIEWS=AUTO``), read back level by level, and the whole file it writes.
"""

from __future__ import annotations

import filecmp
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
import rasterio
import rasterio.shutil
import xarray as xr
from affine import Affine
from rasterio.io import MemoryFile

from hazardmap.io import geotiff, overviews
from hazardmap.io.overviews import Pyramid, exact_levels, halve, overview_shapes
from hazardmap.io.strips import GeotiffRows
from hazardmap.mapping import map_hazard
from hazardmap.synthetic import synthetic_dem

RNG = np.random.default_rng(20261217)


def _profile(values: npt.NDArray[Any], nodata: float) -> dict[str, Any]:
    return geotiff.single_band_profile(
        values.shape, values.dtype.name, nodata, "EPSG:32632", Affine(10, 0, 0, 0, -10, 0)
    )


def _gdal_levels(values: npt.NDArray[Any], resampling: str, nodata: float) -> list[Any]:
    """Every overview level of GDAL's own COG of ``values``."""
    with MemoryFile() as mem, MemoryFile(ext=".tif") as cog:
        with mem.open(**_profile(values, nodata)) as dst:
            dst.write(values, 1)
        with mem.open() as src:
            rasterio.shutil.copy(
                src, cog.name, driver="COG", blocksize=256, overviews="AUTO",
                overview_resampling=resampling,
            )  # fmt: skip
        with rasterio.open(cog.name) as f:
            count = len(f.overviews(1))
        out = []
        for level in range(count):
            with rasterio.open(cog.name, overview_level=level) as f:
                out.append(f.read(1))
        return out


def _floats(shape: tuple[int, int]) -> npt.NDArray[np.float32]:
    """Values over 12 orders of magnitude with 10 % nodata and a block of it."""
    scale = RNG.choice([1e-6, 1.0, 1e3, 1e6], size=shape)
    values = (RNG.standard_normal(shape) * scale).astype(np.float32)
    values[RNG.random(shape) < 0.1] = geotiff.FLOAT_NODATA
    values[: shape[0] // 4, : shape[1] // 3] = geotiff.FLOAT_NODATA
    return values


def _classes(shape: tuple[int, int]) -> npt.NDArray[np.uint8]:
    """Classes 0-3 with nodata 255: many 2-2 ties and windows of nodata."""
    values = RNG.choice(np.array([0, 1, 2, 3, 255], np.uint8), size=shape)
    values[:64, :64] = 255
    return values


@pytest.mark.parametrize(
    "shape", [(8192, 8192), (555, 490), (257, 257), (256, 256), (513, 512), (5000, 3000),
              (100, 3000), (1, 5000)],
)  # fmt: skip
def test_levels_are_the_cog_drivers(shape: tuple[int, int]) -> None:
    probe = np.zeros(shape, np.uint8) if shape[0] * shape[1] < 2**24 else None
    expected = {
        (8192, 8192): [(4096, 4096), (2048, 2048), (1024, 1024), (512, 512), (256, 256)],
        (5000, 3000): [(2500, 1500), (1250, 750), (625, 375), (312, 187), (156, 93)],
    }
    if probe is None:
        assert overview_shapes(shape) == expected[shape]
        return
    got = [level.shape for level in _gdal_levels(probe, "NEAREST", 255)]
    assert overview_shapes(shape) == got
    if shape in expected:
        assert got == expected[shape]


def test_exact_levels_stop_at_the_first_odd_side() -> None:
    assert exact_levels((8192, 8192), 9) == 5
    assert exact_levels((8192, 8192), 3) == 3  # bounded by the strips' alignment
    assert exact_levels((1252, 5000), 9) == 2  # 626 x 2500, 313 x 1250, then odd
    assert exact_levels((555, 490), 9) == 0
    assert exact_levels((256, 256), 9) == 0  # no overview at all


@pytest.mark.parametrize(
    ("resampling", "make", "nodata"),
    [("AVERAGE", _floats, geotiff.FLOAT_NODATA), ("MODE", _classes, 255),
     ("NEAREST", _floats, geotiff.FLOAT_NODATA), ("NEAREST", _classes, 255)],
)  # fmt: skip
def test_each_level_is_gdals_from_the_level_before(
    resampling: str, make: Any, nodata: float
) -> None:
    if not overviews.gdal_agrees(resampling):  # the writers then keep GDAL's own levels
        pytest.skip(f"GDAL {rasterio.__gdal_version__} resamples {resampling} otherwise")
    values = make((2048, 1024))
    gdal = _gdal_levels(values, resampling, nodata)
    assert len(gdal) == 3
    before = values
    for level in gdal:
        ours = halve(before, resampling, nodata)
        assert ours.dtype == level.dtype
        np.testing.assert_array_equal(ours, level)
        before = level


def test_mode_tie_goes_to_the_value_first_to_reach_the_count() -> None:
    w = np.array([[1, 2, 2, 1, 255, 3], [2, 1, 1, 2, 255, 255]], np.uint8)
    # windows (1 2 / 2 1): 2 reaches two first; (2 1 / 1 2): 1 does; (255 3 / 255 255): 3
    np.testing.assert_array_equal(halve(w, "MODE", 255), [[2, 1, 3]])
    assert halve(np.full((2, 2), 255, np.uint8), "MODE", 255)[0, 0] == 255


def _write(
    values: npt.NDArray[Any], resampling: str, path: Path, where: Path | None, rows: int
) -> None:
    """A COG as ``write_geotiff`` writes one: a tagged layer, its pyramid, the COG copy."""
    profile = _profile(values, 255 if values.dtype == np.uint8 else geotiff.FLOAT_NODATA)
    pyramid = Pyramid(profile, resampling, where, rows, path.name)
    try:
        with MemoryFile() as mem:
            with mem.open(**profile) as dst:
                for r0 in range(0, values.shape[0], rows):
                    part = values[r0 : r0 + rows]
                    dst.write(part, 1, window=((r0, r0 + len(part)), (0, values.shape[1])))
                    pyramid.add(part, r0)
                dst.update_tags(1, STATISTICS_MEAN="1.5", long_name="a layer")
                dst.update_tags(hazardmap_version="x")
                dst.set_band_description(1, "a layer")
                dst.set_band_unit(1, "degree")
                if values.dtype == np.uint8:
                    dst.write_colormap(1, {0: (9, 9, 9, 255), 1: (255, 0, 0, 255)})
            with mem.open() as src, pyramid.source(src) as cog_source:
                geotiff.copy_cog(cog_source, path, resampling)
    finally:
        pyramid.close()


@pytest.mark.parametrize(
    "shape", [(2048, 2048), (1252, 5000), (4000, 3002), (555, 490), (300, 1030), (6000, 514)]
)
@pytest.mark.parametrize("resampling", ["AVERAGE", "MODE", "NEAREST"])
def test_the_cog_is_gdals_file_byte_for_byte(
    tmp_path: Path, shape: tuple[int, int], resampling: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    values = _classes(shape) if resampling == "MODE" else _floats(shape)
    where = tmp_path if shape[0] % 3 == 0 else None  # level files on disk or in memory
    probe = Pyramid(_profile(values, 0.0), resampling, None, 512, "probe")
    probe.close()
    exact = exact_levels(shape, 9) and overviews.gdal_agrees(resampling)
    assert bool(probe.levels) == bool(exact) or resampling == "NEAREST"  # NEAREST tails: GDAL
    _write(values, resampling, tmp_path / "ours.tif", where, 512)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ours.tif"]  # temporaries gone
    with monkeypatch.context() as m:
        m.setattr(overviews, "KERNELS", {})  # no rule done here: GDAL computes every level
        _write(values, resampling, tmp_path / "gdal.tif", None, 512)
    assert filecmp.cmp(tmp_path / "ours.tif", tmp_path / "gdal.tif", shallow=False)


def test_the_probe_agrees_on_the_gdal_measured() -> None:
    """GDAL 3.10 (the rasterio 1.4 wheels'): the rules above are its rules."""
    if not rasterio.__gdal_version__.startswith("3.10."):
        pytest.skip(f"the rules were measured on GDAL 3.10, not {rasterio.__gdal_version__}")
    assert all(overviews.gdal_agrees(r) for r in ("AVERAGE", "MODE", "NEAREST"))


def test_a_gdal_that_resamples_otherwise_keeps_its_own_levels(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(overviews, "_AGREES", {"AVERAGE": False})
    values = _floats((1024, 1024))
    pyramid = Pyramid(_profile(values, geotiff.FLOAT_NODATA), "AVERAGE", None, 512, "x.tif")
    assert pyramid.levels == 0  # nothing computed here: the COG driver makes every level
    pyramid.close()
    _write(values, "AVERAGE", tmp_path / "ours.tif", None, 512)
    monkeypatch.setattr(overviews, "KERNELS", {})
    _write(values, "AVERAGE", tmp_path / "gdal.tif", None, 512)
    assert filecmp.cmp(tmp_path / "ours.tif", tmp_path / "gdal.tif", shallow=False)


def test_misaligned_strips_are_refused() -> None:
    values = _floats((1024, 1024))
    pyramid = Pyramid(_profile(values, geotiff.FLOAT_NODATA), "AVERAGE", None, 512, "x.tif")
    try:
        with pytest.raises(ValueError, match="not aligned"):
            pyramid.add(values[:101], 0)
    finally:
        pyramid.close()


@pytest.fixture(scope="module")
def ds() -> xr.Dataset:
    dem = synthetic_dem("valley", shape=(1536, 1030), slope_deg=35.0)
    dem[700:705, 40:60] = np.nan
    return map_hazard(dem, {"hs45": 0.45})


@pytest.mark.parametrize("name", ["stress_ratio", "hazard_class", "aspect", "slope"])
def test_both_writers_write_gdals_file(
    tmp_path: Path, ds: xr.Dataset, name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    da = ds[name].isel(scenario=0) if "scenario" in ds[name].dims else ds[name]
    tags = {"hazardmap_version": "x"}
    geotiff.write_geotiff(da, tmp_path / "memory.tif", tags)
    rows = GeotiffRows(da, tmp_path / "rows.tif", tags)
    for r0 in range(0, da.shape[0], 512):
        rows.write(np.asarray(da.values[r0 : r0 + 512]), r0)
    rows.finish()
    with monkeypatch.context() as m:
        m.setattr(overviews, "KERNELS", {})
        geotiff.write_geotiff(da, tmp_path / "gdal.tif", tags)
    assert not list(tmp_path.glob(".*"))  # no level file left behind
    for ours in ("memory.tif", "rows.tif"):
        assert filecmp.cmp(tmp_path / ours, tmp_path / "gdal.tif", shallow=False), ours
