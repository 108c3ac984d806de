"""Chunked (dask) input for DEMs larger than memory: lazy, windowed reads via rioxarray.

The same checks as :func:`hazardmap.io.rasters.read_dem` (CRS, north-up transform,
plausible elevations), without loading the grid: the elevation range is a dask reduction
(one streaming pass).
"""

from __future__ import annotations

from pathlib import Path

import dask
import numpy as np
import rasterio
import rasterio.errors
import rioxarray
import xarray as xr
from pyproj import CRS
from rasterio._err import CPLE_BaseError

from hazardmap.exceptions import GridError, InputDataError
from hazardmap.fields.chunked import compute_in_groups
from hazardmap.fields.grid import north_up_transform
from hazardmap.io.rasters import ELEVATION_RANGE_M, NODATA_SENTINELS, check_geographic_bounds


def _block_stats(block: np.ndarray) -> tuple[float, float, float]:
    """Min, max and count of undeclared-nodata sentinels of one DEM block (NaN if empty)."""
    finite = block[np.isfinite(block)]
    sentinel = np.isin(block, NODATA_SENTINELS) | (np.abs(block) >= 1e30)
    if finite.size == 0:
        return np.nan, np.nan, float(sentinel.sum())
    return float(finite.min()), float(finite.max()), float(sentinel.sum())


def read_dem_chunked(
    path: Path,
    chunks: int,
    crs: str | None = None,
    band: int | None = None,
    check_range: bool = True,
) -> xr.DataArray:
    """Open a DEM lazily as a float32 dask-backed DataArray with blocks of ``chunks`` cells.

    Raises:
        InputDataError: missing/unreadable file, multi-band without ``band``, implausible values.
        GridError: no CRS, rotated or south-up transform.
    """
    path = Path(path)
    if not path.exists():
        raise InputDataError(f"DEM {path}: file not found; check the path in the workflow")
    try:
        da = rioxarray.open_rasterio(path, chunks={"y": chunks, "x": chunks}, masked=True)
    except (rasterio.errors.RasterioError, ValueError) as exc:
        raise InputDataError(f"DEM {path}: not a raster GDAL can read ({exc})") from exc
    assert isinstance(da, xr.DataArray)
    if da.sizes.get("band", 1) != 1 and band is None:
        raise InputDataError(f"DEM {path}: has {da.sizes['band']} bands; set [dem] band = N")
    da = da.isel(band=(band or 1) - 1, drop=True)
    transform = north_up_transform(da.rio.transform(), f"DEM {path}")
    if crs is not None:
        da = da.rio.write_crs(CRS.from_user_input(crs))
    elif da.rio.crs is None:
        raise GridError(f"DEM {path}: has no CRS; give [dem] crs = 'EPSG:xxxx' in the workflow")
    shape = (int(da.sizes["y"]), int(da.sizes["x"]))
    check_geographic_bounds(transform, shape, CRS.from_user_input(da.rio.crs), str(path))
    dem = da.astype(np.float32)
    try:
        stats = np.array(
            compute_in_groups(
                [dask.delayed(_block_stats)(b) for b in dem.data.to_delayed().ravel()]
            )
        )
        ok = np.isfinite(stats[:, 0])
        lo = float(stats[ok, 0].min()) if ok.any() else np.nan
        hi = float(stats[ok, 1].max()) if ok.any() else np.nan
        n_sentinel = float(stats[:, 2].sum())
    except (rasterio.errors.RasterioError, CPLE_BaseError) as exc:
        raise InputDataError(
            f"DEM {path}: cannot read it ({exc}); the file is truncated or "
            "corrupt: re-export or re-download it"
        ) from exc
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise InputDataError(f"DEM {path}: every cell is nodata")
    if n_sentinel:
        raise InputDataError(
            f"DEM {path}: {int(n_sentinel)} cells hold a typical nodata value (-9999, -32768, "
            "±3.4e38) but the file declares none; set it: gdal_edit.py -a_nodata VALUE file"
        )
    if check_range and (lo < ELEVATION_RANGE_M[0] or hi > ELEVATION_RANGE_M[1]):
        raise InputDataError(
            f"DEM {path}: elevations {lo:.6g}..{hi:.6g} lie outside the plausible range "
            f"{ELEVATION_RANGE_M[0]:g}..{ELEVATION_RANGE_M[1]:g} m; convert to metres"
        )
    dem.name = "elevation"
    dem.attrs = {"units": "m", "source": str(path)}
    return dem
