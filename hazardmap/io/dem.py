"""The one DEM reader, in memory (numpy) or lazily in blocks (dask), with one set of checks.

The header facts (band, dtype, nodata, scale/offset, transform, CRS, vertical unit) are read
once and checked once; values are read whole (``chunks=None``) or lazily in windows of
``chunks`` cells, and the value checks (undeclared nodata sentinels −9999/−32768/|v| ≥ 1e30,
±inf, all-nodata, :data:`ELEVATION_RANGE_M`) are computed per block, a group of blocks at a
time, so memory stays bounded: both ways give the same verdict and the same message (the
table of refused inputs is in ``docs/errors.md``). Nodata becomes NaN, band scale/offset
are applied, heights become metres, south-up rasters are flipped to north-up.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import dask.array as dsa
import numpy as np
import numpy.typing as npt
import xarray as xr
from affine import Affine
from dask.base import tokenize
from dask.delayed import delayed
from pyproj import CRS
from pyproj.exceptions import CRSError

from hazardmap.exceptions import GridError, InputDataError
from hazardmap.fields.backend import compute_in_groups
from hazardmap.fields.grid import coords_from_transform, grid_crs
from hazardmap.io.band import (
    BandHeader,
    ValueStats,
    check_geographic_bounds,
    read_header,
    window_stats,
)

log = logging.getLogger(__name__)

#: Plausible elevation range (m); outside it the DEM is probably in feet or corrupt.
ELEVATION_RANGE_M = (-500.0, 9000.0)

#: Fewest rows/columns of a DEM: the 3×3 slope stencil needs at least this many.
MIN_DEM_CELLS = 3

#: Metres per vertical unit accepted by ``z_unit`` (``[dem] z_unit``).
Z_UNITS_M = {"m": 1.0, "ft": 0.3048, "us-ft": 1200.0 / 3937.0}

# --- the DEM ------------------------------------------------------------------------------


def dem_crs(path: Path, crs: str | None, file_crs: CRS | None) -> CRS:
    """The DEM's CRS: ``crs`` (the workflow's ``[dem] crs``) or the file's.

    Raises:
        GridError: ``crs`` is not a CRS, or neither is given.
    """
    if crs is not None:
        try:
            return CRS.from_user_input(crs)
        except CRSError as exc:
            raise GridError(
                f"DEM {path}: [dem] crs = {crs!r} is not a CRS pyproj understands; give e.g. "
                "'EPSG:31287' or a WKT string"
            ) from exc
    if file_crs is None:
        raise GridError(
            f"DEM {path}: has no CRS; give [dem] crs = 'EPSG:xxxx' in the workflow or fix the "
            "file (gdal_edit.py -a_srs EPSG:xxxx)"
        )
    return file_crs


def _vertical_unit(crs: CRS) -> float | None:
    """Metres per vertical unit of a compound/vertical CRS, or None if it has none."""
    parts = [crs, *crs.sub_crs_list]
    for part in parts:
        if part.is_vertical and part.axis_info:
            return float(part.axis_info[0].unit_conversion_factor)
    return None


def z_factor(crs: CRS, z_unit: str | None, source: str) -> float:
    """Metres per unit of the DEM's heights: from the CRS when it says, else ``z_unit`` or m.

    Warns when the horizontal unit is feet and neither the CRS nor ``z_unit`` give the
    vertical unit (heights are then taken as metres).

    Raises:
        InputDataError: an unknown ``z_unit``, or one that contradicts the vertical CRS.
    """
    if z_unit is not None and z_unit not in Z_UNITS_M:
        raise InputDataError(
            f"DEM {source}: z_unit = {z_unit!r}; expected one of {', '.join(Z_UNITS_M)}"
        )
    from_crs = _vertical_unit(crs)
    given = None if z_unit is None else Z_UNITS_M[z_unit]
    if from_crs is not None:
        if given is not None and abs(given - from_crs) > 1e-9:
            raise InputDataError(
                f"DEM {source}: z_unit = {z_unit!r} contradicts the file's vertical CRS "
                f"({from_crs:.10g} m per unit); drop [dem] z_unit or fix the CRS"
            )
        return from_crs
    if given is not None:
        return given
    horizontal = crs.axis_info[0].unit_conversion_factor if crs.axis_info else 1.0
    if not crs.is_geographic and abs(horizontal - 1.0) > 1e-6:
        log.warning(
            "DEM %s: the CRS's horizontal unit is %s but the vertical unit is not given; "
            'heights are taken as metres (set [dem] z_unit = "ft" or "us-ft" if they '
            "are feet)",
            source,
            crs.axis_info[0].unit_name,
        )
    return 1.0


def check_dem_shape(shape: tuple[int, int], source: str) -> None:
    """Refuse a grid under :data:`MIN_DEM_CELLS` cells in either direction.

    Raises:
        InputDataError: as above.
    """
    if min(shape) < MIN_DEM_CELLS:
        raise InputDataError(
            f"DEM {source}: {shape[0]}x{shape[1]} cells; the slope stencil needs "
            f"at least {MIN_DEM_CELLS}x{MIN_DEM_CELLS}: give a larger DEM"
        )


def check_dem_stats(stats: ValueStats, source: str, check_range: bool) -> None:
    """Refuse an all-nodata DEM and (optionally) implausible heights (m).

    Raises:
        InputDataError: as above.
    """
    if stats.n_valid == 0:
        raise InputDataError(
            f"DEM {source}: every cell is nodata; check the file's nodata value and band"
        )
    if not check_range:
        return
    lo, hi = stats.lo, stats.hi
    if lo < ELEVATION_RANGE_M[0] or hi > ELEVATION_RANGE_M[1]:
        raise InputDataError(
            f"DEM {source}: elevations {lo:.6g}..{hi:.6g} lie outside the plausible range "
            f"{ELEVATION_RANGE_M[0]:g}..{ELEVATION_RANGE_M[1]:g} m: feet, wrong units, or an "
            "undeclared nodata value; convert to metres or set the file's nodata (or, if the "
            "heights are right, allow them: [dem] allow_any_elevation = true)"
        )


def check_dem_values(values: npt.NDArray[np.floating[Any]], source: str, check_range: bool) -> None:
    """The DEM checks on values already in memory (m): size, all-nodata, range.

    Raises:
        InputDataError: as :func:`check_dem_shape` and :func:`check_dem_stats`.
    """
    check_dem_shape((int(values.shape[0]), int(values.shape[1])), source)
    check_dem_stats(ValueStats.of_values(values), source, check_range)


def _block_windows(shape: tuple[int, int], chunks: int) -> list[tuple[int, int, int, int]]:
    ny, nx = shape
    return [
        (r, min(r + chunks, ny), c, min(c + chunks, nx))
        for r in range(0, ny, chunks)
        for c in range(0, nx, chunks)
    ]


def _lazy_stats(header: BandHeader, chunks: int) -> ValueStats:
    """The value statistics of every block, computed a group of blocks at a time."""
    tasks = [delayed(window_stats)(header, *w) for w in _block_windows(header.shape, chunks)]
    total = ValueStats.empty()
    for one in compute_in_groups(tasks):
        total = total.merge(one)
    return total


class _LazyBand:
    """An array-like whose slices read windows of the band (what dask.array wraps)."""

    def __init__(self, header: BandHeader) -> None:
        self.header = header
        self.shape = header.shape
        self.dtype = np.dtype(np.float32)
        self.ndim = 2

    def __getitem__(self, key: tuple[slice, slice]) -> npt.NDArray[np.float32]:
        r0, r1, _ = key[0].indices(self.shape[0])
        c0, c1, _ = key[1].indices(self.shape[1])
        return self.header.values(self.header.read_raw(r0, r1, c0, c1))


def _lazy_values(header: BandHeader, chunks: int) -> dsa.Array:
    path = header.path
    stamp = path.stat().st_mtime_ns if path.exists() else 0
    h = header
    key = (h.band, h.shape, h.south_up, h.scale, h.offset, h.z_factor)
    name = "read-dem-" + tokenize(str(path), stamp, key, chunks)
    meta = np.empty((0, 0), dtype=np.float32)
    lazy: dsa.Array = dsa.from_array(  # type: ignore[no-untyped-call]  # dask is untyped
        _LazyBand(header), chunks=(chunks, chunks), name=name, meta=meta
    )
    return lazy


def _grid_array(
    data: npt.NDArray[np.float32] | dsa.Array, transform: Affine, crs: CRS, path: Path
) -> xr.DataArray:
    ny, nx = (int(n) for n in data.shape)
    da = xr.DataArray(data, dims=("y", "x"), coords=coords_from_transform(transform, ny, nx))
    da.name = "elevation"
    da.attrs.update({"units": "m", "source": str(path)})
    # in place: the default copies the whole grid twice (~1.3 s and +8 B/cell at 8192²)
    da.rio.write_crs(crs, inplace=True)
    da.rio.write_transform(transform, inplace=True)
    return da


def read_dem(
    path: Path,
    *,
    crs: str | None = None,
    band: int | None = None,
    check_range: bool = True,
    z_unit: str | None = None,
    chunks: int | None = None,
) -> xr.DataArray:
    """Read a DEM (elevation in m) as a float32 (y, x) DataArray with CRS and transform.

    Args:
        path: any raster the guarded opener accepts.
        crs: CRS to use when the file has none (or to override a wrong one), e.g. "EPSG:31287".
        band: 1-based band of a multi-band file.
        check_range: refuse elevations outside :data:`ELEVATION_RANGE_M` (m). Undeclared
            nodata values and ±inf are refused either way.
        z_unit: unit of the heights ("m", "ft", "us-ft") when the CRS does not say.
        chunks: None reads the values into memory (numpy); N returns a dask array of
            N×N-cell blocks read by windows.

    Raises:
        InputDataError: missing/unreadable/truncated file, multi-band without ``band``,
            undeclared nodata values, implausible values, fewer than 3×3 cells.
        GridError: no CRS, rotated transform, geographic coordinates out of range.
    """
    path = Path(path)
    header = read_header(path, "DEM", band)
    use_crs = dem_crs(path, crs, header.crs)
    check_geographic_bounds(header.transform, header.shape, use_crs, f"DEM {path}")
    check_dem_shape(header.shape, str(path))
    header = header.with_z_factor(z_factor(use_crs, z_unit, str(path)))
    if chunks is None:
        raw = header.read_raw(0, header.shape[0], 0, header.shape[1])
        stats = ValueStats.of_raw(raw, header)
        stats.check_raw(header)
        check_dem_stats(stats, str(path), check_range)
        da = _grid_array(header.values(raw), header.transform, use_crs, path)
    else:
        stats = _lazy_stats(header, chunks)
        stats.check_raw(header)
        check_dem_stats(stats, str(path), check_range)
        da = _grid_array(_lazy_values(header, chunks), header.transform, use_crs, path)
    grid_crs(da)
    return da
