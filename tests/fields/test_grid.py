"""Geographic grids: per-row metric cell sizes from the ellipsoid."""

from __future__ import annotations

import numpy as np
import rasterio
from affine import Affine
from pyproj import Transformer
from rasterio.warp import Resampling, calculate_default_transform, reproject

from hazardmap.fields import terrain as ft
from hazardmap.fields.grid import cell_sizes, make_grid_array
from tests.conftest import BUNDLED_DEM


def test_geographic_plane_at_47n__slope_and_aspect_within_0_05_deg() -> None:
    slope_deg, aspect_deg = 30.0, 120.0
    res = 1.0 / 3600.0  # a 1″ tile
    ny, nx = 120, 160
    transform = Affine(res, 0, 11.0, 0, -res, 47.02)
    lon = transform.c + res * (np.arange(nx) + 0.5)
    lat = transform.f - res * (np.arange(ny) + 0.5)
    lon2, lat2 = np.meshgrid(lon, lat)
    tm = Transformer.from_crs(
        "EPSG:4326",
        f"+proj=tmerc +lat_0={lat.mean()} +lon_0={lon.mean()} +ellps=WGS84",
        always_xy=True,
    )
    east, north = tm.transform(lon2, lat2)
    az = np.radians(aspect_deg)
    z = 2000.0 - np.tan(np.radians(slope_deg)) * (east * np.sin(az) + north * np.cos(az))
    dem = make_grid_array(z.astype(np.float64), transform, "EPSG:4326")
    s = ft.slope(dem).values[1:-1, 1:-1]
    a = ft.aspect(dem).values[1:-1, 1:-1]
    assert np.abs(s - slope_deg).max() < 0.05
    assert np.abs(a - aspect_deg).max() < 0.05
    sizes = cell_sizes(dem)
    assert 20.0 < sizes.dx_m.mean() < 22.0 and 30.5 < sizes.dy_m.mean() < 31.2
    assert sizes.dx_m[0] < sizes.dx_m[-1]  # narrower cells to the north


def test_real_dem_reprojected_to_4326__median_slope_within_0_5_deg() -> None:
    with rasterio.open(BUNDLED_DEM) as src:
        z = src.read(1, masked=True).astype("float32").filled(np.nan)
        dst_t, w, h = calculate_default_transform(
            src.crs, "EPSG:4326", src.width, src.height, *src.bounds
        )
        projected = make_grid_array(z, src.transform, src.crs)
        src_crs, src_t = src.crs, src.transform
    geo = np.full((h, w), np.nan, np.float32)
    reproject(
        z,
        geo,
        src_transform=src_t,
        src_crs=src_crs,
        src_nodata=np.nan,
        dst_transform=dst_t,
        dst_crs="EPSG:4326",
        dst_nodata=np.nan,
        resampling=Resampling.bilinear,
    )
    slope_geo = ft.slope(make_grid_array(geo, dst_t, "EPSG:4326")).values
    slope_proj = ft.slope(projected).values.astype(np.float32)
    back = np.full((h, w), np.nan, np.float32)
    reproject(
        slope_proj,
        back,
        src_transform=src_t,
        src_crs=src_crs,
        src_nodata=np.nan,
        dst_transform=dst_t,
        dst_crs="EPSG:4326",
        dst_nodata=np.nan,
        resampling=Resampling.bilinear,
    )
    both = np.isfinite(slope_geo) & np.isfinite(back)
    assert both.sum() > 100_000
    assert float(np.median(np.abs(slope_geo - back)[both])) < 0.5


def test_dask_slope_equals_in_memory_on_geographic_grid() -> None:
    rng = np.random.default_rng(1)
    z = (rng.random((37, 41)) * 50 + 1000).astype(np.float32)
    z[5, 7] = np.nan
    dem = make_grid_array(z, Affine(1 / 3600, 0, 11, 0, -1 / 3600, 47.1), "EPSG:4326")
    chunked = dem.chunk({"y": 9, "x": 10})
    np.testing.assert_array_equal(ft.slope(dem).values, ft.slope(chunked).values)
    np.testing.assert_array_equal(ft.aspect(dem).values, ft.aspect(chunked).values)
