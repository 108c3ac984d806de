"""Reading input rasters: DEMs and snow-depth rasters (anything GDAL/rasterio opens).

Nodata becomes NaN, the CRS and transform are kept on the returned DataArray (rioxarray).
South-up rasters are flipped to north-up; rotated or sheared ones are refused.
Depth rasters on another grid or CRS are reprojected onto the DEM grid (bilinear).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import numpy.typing as npt
import rasterio
import rasterio.errors
import xarray as xr
from affine import Affine
from pyproj import CRS
from pyproj.exceptions import CRSError
from rasterio.warp import Resampling, reproject

from hazardmap.exceptions import GridError, InputDataError
from hazardmap.fields.grid import grid_crs, make_grid_array, north_up_transform, same_grid

log = logging.getLogger(__name__)

#: Plausible elevation range (m); outside it the DEM is probably in feet or corrupt.
ELEVATION_RANGE_M = (-500.0, 9000.0)

#: A depth raster whose median exceeds this (m) is probably in centimetres.
MAX_PLAUSIBLE_MEDIAN_DEPTH_M = 20.0


def _open(path: Path, what: str) -> rasterio.DatasetReader:
    if not path.exists():
        raise InputDataError(f"{what} {path}: file not found; check the path in the workflow")
    try:
        return rasterio.open(path)
    except rasterio.errors.RasterioError as exc:
        raise InputDataError(
            f"{what} {path}: not a raster GDAL can read ({exc}); give a GeoTIFF, ESRI ASCII "
            "grid or another GDAL raster"
        ) from exc


def _read_band(
    ds: rasterio.DatasetReader, path: Path, what: str, band: int | None
) -> tuple[npt.NDArray[np.float32], Affine]:
    """Read one band as float32 with nodata → NaN, flipped to north-up if needed."""
    if band is None:
        if ds.count != 1:
            raise InputDataError(
                f"{what} {path}: has {ds.count} bands; say which one to use with "
                "[dem] band = N (1-based)"
            )
        band = 1
    if not 1 <= band <= ds.count:
        raise InputDataError(f"{what} {path}: band {band} requested, the file has {ds.count}")
    try:
        data = ds.read(band, masked=True)
    except rasterio.errors.RasterioError as exc:
        raise InputDataError(
            f"{what} {path}: cannot read band {band} ({exc}); file corrupt?"
        ) from exc
    values = np.ma.filled(data.astype(np.float32), np.nan)
    values[~np.isfinite(values)] = np.nan
    transform = ds.transform
    if transform.b == 0 and transform.d == 0 and transform.e > 0:
        log.info("%s %s is south-up: flipping rows to north-up", what, path)
        values = values[::-1].copy()
        transform = Affine(
            transform.a, 0.0, transform.c, 0.0, -transform.e, transform.f + transform.e * ds.height
        )
    return values, north_up_transform(transform, f"{what} {path}")


def read_dem(path: Path, crs: str | None = None, band: int | None = None) -> xr.DataArray:
    """Read a DEM (elevation in m) into a float32 (y, x) DataArray with CRS and transform.

    Args:
        path: any raster rasterio opens.
        crs: CRS to use when the file has none (or to override a wrong one), e.g. "EPSG:31287".
        band: 1-based band of a multi-band file.

    Raises:
        InputDataError: missing/unreadable file, multi-band without ``band``, implausible values.
        GridError: no CRS, rotated transform, geographic coordinates out of range.
    """
    path = Path(path)
    with _open(path, "DEM") as ds:
        values, transform = _read_band(ds, path, "DEM", band)
        file_crs = ds.crs
    if crs is not None:
        try:
            use_crs = CRS.from_user_input(crs)
        except CRSError as exc:
            raise GridError(f"[dem] crs = {crs!r} is not a CRS pyproj understands") from exc
    elif file_crs is None:
        raise GridError(
            f"DEM {path}: has no CRS; give [dem] crs = 'EPSG:xxxx' in the workflow or fix the "
            "file (gdal_edit.py -a_srs EPSG:xxxx)"
        )
    else:
        use_crs = CRS.from_user_input(file_crs)
    if not np.isfinite(values).any():
        raise InputDataError(f"DEM {path}: every cell is nodata")
    lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    if lo < ELEVATION_RANGE_M[0] or hi > ELEVATION_RANGE_M[1]:
        raise InputDataError(
            f"DEM {path}: elevations {lo:.6g}..{hi:.6g} lie outside the plausible range "
            f"{ELEVATION_RANGE_M[0]:g}..{ELEVATION_RANGE_M[1]:g} m: feet, wrong units, or an "
            "undeclared nodata value; convert to metres or set the file's nodata"
        )
    da = make_grid_array(
        values, transform, use_crs, "elevation", {"units": "m", "source": str(path)}
    )
    grid_crs(da)
    return da


def read_depth_raster(path: Path, dem: xr.DataArray) -> xr.DataArray:
    """Read a vertical snow-depth raster (m) onto the DEM grid.

    On the DEM's grid it is used as is; on another grid or CRS it is reprojected onto the DEM
    grid with bilinear resampling (rasterio.warp). DEM cells outside the depth raster become
    nodata (NaN).

    Raises:
        InputDataError: missing/unreadable file, negative depths, depths that look like cm.
        GridError: no CRS, or no overlap with the DEM.
    """
    path = Path(path)
    with _open(path, "depth raster") as ds:
        values, transform = _read_band(ds, path, "depth raster", None)
        src_crs = ds.crs
    if src_crs is None:
        raise GridError(
            f"depth raster {path}: has no CRS; assign the DEM's CRS "
            f"(gdal_edit.py -a_srs {grid_crs(dem).to_string()} {path.name})"
        )
    src = make_grid_array(values, transform, src_crs, "snow_depth")
    if same_grid(src, dem):
        depth = values
    else:
        depth = np.full(dem.shape, np.nan, dtype=np.float32)
        reproject(
            values,
            depth,
            src_transform=transform,
            src_crs=src_crs,
            src_nodata=np.nan,
            dst_transform=dem.rio.transform(),
            dst_crs=grid_crs(dem),
            dst_nodata=np.nan,
            resampling=Resampling.bilinear,
        )
        if not np.isfinite(depth).any():
            raise GridError(
                f"depth raster {path}: does not overlap the DEM (after reprojection to the "
                "DEM's CRS no DEM cell has a depth); check both files' CRS and extent"
            )
    check_depth_values(depth, str(path))
    return depth_array(depth, dem, source=str(path))


def check_depth_values(depth: npt.NDArray[np.floating], source: str) -> None:
    """Refuse negative depths and depths that look like centimetres."""
    finite = depth[np.isfinite(depth)]
    if finite.size == 0:
        return
    if finite.min() < 0:
        n = int((finite < 0).sum())
        raise InputDataError(
            f"depth {source}: {n} cells have negative depth (min {finite.min():.4g} m); snow "
            "depth must be ≥ 0 m: fix the raster or set those cells to nodata"
        )
    median = float(np.median(finite))
    if median > MAX_PLAUSIBLE_MEDIAN_DEPTH_M:
        raise InputDataError(
            f"depth {source}: median depth {median:.4g} m is implausible (> "
            f"{MAX_PLAUSIBLE_MEDIAN_DEPTH_M:g} m); centimetres? depths must be in metres"
        )


def depth_array(values: npt.NDArray[np.floating], dem: xr.DataArray, source: str) -> xr.DataArray:
    """Wrap depth values on the DEM grid as a DataArray with CF attributes."""
    da = dem.copy(data=np.asarray(values, dtype=np.float32))
    da.name = "snow_depth"
    da.attrs = {"units": "m", "long_name": "vertical snow depth h_parallel", "source": source}
    return da
