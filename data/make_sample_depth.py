"""Make data/tirol_wog_depth_base.tif, the sample base snow-depth raster.

A plausible (not measured) vertical snow depth on a coarser 10 m grid in UTM 32N (EPSG:32632),
i.e. on another grid and CRS than the DEM, so the reprojection path is exercised: depth grows
with elevation (0.30 m at 1800 m, +0.06 m per 100 m, 0 below about 1300 m) with a gentle
large-scale undulation. Derived from the Land Tirol DEM (CC BY 4.0, see README.md).
Run: python data/make_sample_depth.py
"""

from pathlib import Path

import numpy as np
import rasterio
from rasterio.warp import Resampling, calculate_default_transform, reproject

HERE = Path(__file__).parent

with rasterio.open(HERE / "tirol_wog_5m.tif") as src:
    transform, width, height = calculate_default_transform(
        src.crs, "EPSG:32632", src.width, src.height, *src.bounds, resolution=10.0
    )
    z = np.full((height, width), np.nan, np.float32)
    reproject(
        rasterio.band(src, 1),
        z,
        dst_transform=transform,
        dst_crs="EPSG:32632",
        dst_nodata=np.nan,
        resampling=Resampling.average,
    )
rows, cols = np.mgrid[0:height, 0:width]
wave = 0.05 * np.sin(cols / 40.0) * np.cos(rows / 55.0)
depth = np.clip(0.30 + 0.06 * (z - 1800.0) / 100.0 + wave, 0.0, None).astype(np.float32)
depth[~np.isfinite(z)] = -9999.0
profile = {
    "driver": "GTiff",
    "width": width,
    "height": height,
    "count": 1,
    "dtype": "float32",
    "crs": "EPSG:32632",
    "transform": transform,
    "nodata": -9999.0,
    "compress": "deflate",
    "predictor": 3,
    "tiled": True,
}
with rasterio.open(HERE / "tirol_wog_depth_base.tif", "w", **profile) as dst:
    dst.write(depth, 1)
    dst.set_band_description(1, "sample base vertical snow depth (m), not measured")
    dst.set_band_unit(1, "m")
    dst.update_tags(source="hazardmap data/make_sample_depth.py from Land Tirol DEM (CC BY 4.0)")
print(f"wrote {HERE / 'tirol_wog_depth_base.tif'} ({width}x{height})")
