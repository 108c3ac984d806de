"""Reading DEMs and depth rasters: formats, nodata, CRS, transforms, bad inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rasterio
from affine import Affine

from hazardmap.exceptions import GridError, InputDataError
from hazardmap.io.rasters import read_dem, read_depth_raster
from tests.conftest import BUNDLED_DEM


def _write(path: Path, data: np.ndarray, transform: Affine, crs: str | None, **kw: object) -> Path:
    profile = {
        "driver": "GTiff",
        "width": data.shape[-1],
        "height": data.shape[-2],
        "count": 1 if data.ndim == 2 else data.shape[0],
        "dtype": str(data.dtype),
        "transform": transform,
        **kw,
    }
    if crs:
        profile["crs"] = crs
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(data if data.ndim == 3 else data[None])
    return path


T = Affine(5.0, 0, 100_000, 0, -5.0, 300_000)


def test_read_dem__nodata_becomes_nan_and_crs_kept() -> None:
    dem = read_dem(BUNDLED_DEM)
    with rasterio.open(BUNDLED_DEM) as ds:
        raw = ds.read(1)
        assert dem.rio.crs == ds.crs and dem.rio.transform() == ds.transform
    np.testing.assert_array_equal(np.isnan(dem.values), raw == -9999)
    assert dem.dtype == np.float32


def test_read_dem__esri_ascii_grid(tmp_path: Path) -> None:
    z = np.arange(20, dtype=np.float32).reshape(4, 5) + 1000
    z[0, 0] = -9999
    path = tmp_path / "dem.asc"
    with rasterio.open(
        path,
        "w",
        driver="AAIGrid",
        width=5,
        height=4,
        count=1,
        dtype="float32",
        transform=T,
        crs="EPSG:31287",
        nodata=-9999,
    ) as dst:
        dst.write(z[None])
    dem = read_dem(path)
    assert np.isnan(dem.values[0, 0]) and dem.values[3, 4] == 1019
    assert dem.rio.crs.to_epsg() == 31287


def test_read_dem__no_crs_refused_unless_given(tmp_path: Path) -> None:
    path = _write(tmp_path / "nocrs.tif", np.full((4, 4), 1000, np.float32), T, None)
    with pytest.raises(GridError, match=r"no CRS.*crs ="):
        read_dem(path)
    assert read_dem(path, crs="EPSG:31287").rio.crs.to_epsg() == 31287


def test_read_dem__rotated_transform_refused(tmp_path: Path) -> None:
    rotated = Affine(5.0, 1.0, 100_000, 1.0, -5.0, 300_000)
    path = _write(tmp_path / "rot.tif", np.full((4, 4), 1000, np.float32), rotated, "EPSG:31287")
    with pytest.raises(GridError, match="rotated"):
        read_dem(path)


def test_read_dem__south_up_is_flipped(tmp_path: Path) -> None:
    z = np.arange(16, dtype=np.float32).reshape(4, 4) + 1000
    south_up = Affine(5.0, 0, 100_000, 0, 5.0, 300_000)
    path = _write(tmp_path / "south.tif", z, south_up, "EPSG:31287")
    dem = read_dem(path)
    np.testing.assert_array_equal(dem.values, z[::-1])
    assert dem.rio.transform() == Affine(5.0, 0, 100_000, 0, -5.0, 300_020)


def test_read_dem__missing_and_corrupt_files_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(InputDataError, match=r"nope\.tif: file not found"):
        read_dem(tmp_path / "nope.tif")
    bad = tmp_path / "bad.tif"
    bad.write_bytes(b"not a tiff at all")
    with pytest.raises(InputDataError, match=r"bad\.tif: not a raster"):
        read_dem(bad)


def test_read_dem__feet_or_garbage_refused(tmp_path: Path) -> None:
    path = _write(tmp_path / "feet.tif", np.full((4, 4), 12000, np.float32), T, "EPSG:31287")
    with pytest.raises(InputDataError, match="plausible range"):
        read_dem(path)


def test_read_dem__multiband_needs_band(tmp_path: Path) -> None:
    path = _write(tmp_path / "mb.tif", np.full((2, 4, 4), 1000, np.float32), T, "EPSG:31287")
    with pytest.raises(InputDataError, match="2 bands"):
        read_dem(path)
    assert read_dem(path, band=2).shape == (4, 4)


def test_depth_raster__same_grid_used_as_is_other_crs_reprojected(tmp_path: Path) -> None:
    dem = read_dem(BUNDLED_DEM)
    with rasterio.open(BUNDLED_DEM) as ds:
        same = _write(
            tmp_path / "same.tif", np.full(ds.shape, 0.4, np.float32), ds.transform, ds.crs.to_wkt()
        )
    d = read_depth_raster(same, dem)
    np.testing.assert_array_equal(d.values, np.float32(0.4))
    # the same depth field on a UTM grid must land on the DEM grid
    b = dem.rio.bounds()
    from rasterio.warp import transform_bounds

    w, s, e, n = transform_bounds(dem.rio.crs, "EPSG:32632", *b)
    utm = Affine(10.0, 0, w - 100, 0, -10.0, n + 100)
    nx, ny = int((e - w + 200) / 10), int((n - s + 200) / 10)
    other = _write(tmp_path / "utm.tif", np.full((ny, nx), 0.6, np.float32), utm, "EPSG:32632")
    d = read_depth_raster(other, dem)
    valid = np.isfinite(d.values)
    assert valid.mean() > 0.99
    np.testing.assert_allclose(d.values[valid], 0.6, rtol=1e-6)


def test_depth_raster__no_overlap_negative_and_centimetres_refused(tmp_path: Path) -> None:
    dem = read_dem(BUNDLED_DEM)
    far = _write(
        tmp_path / "far.tif",
        np.full((4, 4), 0.5, np.float32),
        Affine(5.0, 0, 900_000, 0, -5.0, 900_000),
        "EPSG:31287",
    )
    with pytest.raises(GridError, match="does not overlap"):
        read_depth_raster(far, dem)
    with rasterio.open(BUNDLED_DEM) as ds:
        neg = np.full(ds.shape, 0.5, np.float32)
        neg[10, 10] = -0.1
        negp = _write(tmp_path / "neg.tif", neg, ds.transform, ds.crs.to_wkt())
        cm = _write(
            tmp_path / "cm.tif", np.full(ds.shape, 45.0, np.float32), ds.transform, ds.crs.to_wkt()
        )
    with pytest.raises(InputDataError, match=r"neg\.tif: 1 cells have negative depth"):
        read_depth_raster(negp, dem)
    with pytest.raises(InputDataError, match="centimetres"):
        read_depth_raster(cm, dem)
