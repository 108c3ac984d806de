"""One band of one input raster: header facts read once, raw windows, value statistics.

Shared by the DEM reader (:mod:`hazardmap.io.dem`) and the depth-raster reader
(:mod:`hazardmap.io.depth`), so both check values the same way, in memory or per block.
Every open goes through :func:`hazardmap.io.opener.open_raster`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt
import rasterio
import rasterio.errors
import rasterio.windows
from affine import Affine
from pyproj import CRS
from rasterio._err import CPLE_BaseError

from hazardmap.exceptions import GridError, InputDataError
from hazardmap.fields.grid import north_up_transform
from hazardmap.io.masked_read import read_masked
from hazardmap.io.opener import open_raster
from hazardmap.kernels.fused import finite_range

log = logging.getLogger(__name__)

#: A band's stored values with nodata masked (any dtype rasterio reads).
RawBand: TypeAlias = "np.ma.MaskedArray[Any, np.dtype[Any]]"

#: Values that GIS tools write for nodata; present but undeclared, they are refused.
NODATA_SENTINELS = (-9999.0, -32768.0)

#: |value| at or above this is a float "max" sentinel (±3.4e38, ±1.8e308) or garbage.
HUGE_VALUE = 1e30

#: Slack (degrees) on the ±90°/±360° bounds of a geographic grid.
GEOGRAPHIC_TOLERANCE_DEG = 1e-6


def _mask(raw: RawBand) -> npt.NDArray[np.bool_]:
    """The nodata mask of a raw band as a full boolean array."""
    return np.broadcast_to(np.asarray(raw.mask, dtype=bool), raw.shape)


_READ_ERRORS = (rasterio.errors.RasterioError, CPLE_BaseError)


def _pick_band(count: int, path: Path, what: str, band: int | None) -> int:
    if band is None:
        if count != 1:
            hint = (
                "say which one to use with [dem] band = N (1-based)"
                if what == "DEM"
                else f"extract one first: gdal_translate -b N {path.name} depth.tif"
            )
            raise InputDataError(f"{what} {path}: has {count} bands; {hint}")
        return 1
    if not 1 <= band <= count:
        raise InputDataError(
            f"{what} {path}: band {band} requested, the file has {count}; "
            f"give [dem] band = 1..{count}"
        )
    return band


@dataclass(frozen=True)
class BandHeader:
    """What is known of one band before reading its values (read once, checked once).

    ``transform`` is north-up; ``south_up`` says the file's rows run the other way (reads
    flip them). Values are ``(raw * scale + offset) * z_factor`` in float32, nodata NaN.
    """

    path: Path
    what: str
    band: int
    shape: tuple[int, int]
    transform: Affine
    south_up: bool
    crs: CRS | None
    nodata: float | None
    scale: float = 1.0
    offset: float = 0.0
    z_factor: float = 1.0

    def with_z_factor(self, factor: float) -> BandHeader:
        return replace(self, z_factor=factor)

    def window_transform(self, r0: int, c0: int) -> Affine:
        """The north-up transform of the window starting at row ``r0``, column ``c0``."""
        return self.transform * Affine.translation(c0, r0)

    def read_raw(self, r0: int, r1: int, c0: int, c1: int) -> RawBand:
        """Rows r0:r1, columns c0:c1 (north-up indices) as stored, nodata masked."""
        ny = self.shape[0]
        f0, f1 = (ny - r1, ny - r0) if self.south_up else (r0, r1)
        window = rasterio.windows.Window(c0, f0, c1 - c0, f1 - f0)
        with open_raster(self.path, self.what) as ds:
            try:
                data: RawBand = read_masked(ds, self.band, window)  # issue 13: decoded once
            except _READ_ERRORS as exc:
                raise InputDataError(
                    f"{self.what} {self.path}: cannot read band {self.band} ({exc}): the file "
                    "is truncated or corrupt; re-export or re-download it"
                ) from exc
        return data[::-1] if self.south_up else data

    def to_metres(self, value: float) -> float:
        return (value * self.scale + self.offset) * self.z_factor

    def values(self, raw: RawBand) -> npt.NDArray[np.float32]:
        """Raw values as float32 with scale/offset and unit applied, nodata NaN.

        The raw band is spent: a float32 band's own buffer becomes the result (issue 13:
        no copy of the grid; every caller drops ``raw`` after this)."""
        stored = np.asarray(raw.data)
        if self.scale == 1.0 and self.offset == 0.0 and self.z_factor == 1.0:
            out = stored.astype(np.float32, copy=False)
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                metres = (stored.astype(np.float64) * self.scale + self.offset) * self.z_factor
            out = metres.astype(np.float32)
        out[_mask(raw)] = np.nan
        return out


def _file_crs(ds: rasterio.DatasetReader) -> CRS | None:
    return None if ds.crs is None else CRS.from_user_input(ds.crs.to_wkt())


def read_header(path: Path, what: str, band: int | None) -> BandHeader:
    """Open ``path`` (guarded opener) and read one band's header facts.

    Raises:
        InputDataError: unreadable file, bad band choice, complex values.
        GridError: rotated or sheared transform.
    """
    with open_raster(path, what) as ds:
        use = _pick_band(ds.count, path, what, band)
        dtype = np.dtype(ds.dtypes[use - 1])
        if dtype.kind == "c":
            raise InputDataError(
                f"{what} {path}: band {use} is complex ({dtype}); expected real numbers: "
                "convert it (gdal_translate -ot Float32)"
            )
        t = ds.transform
        south_up = t.b == 0 and t.d == 0 and t.e > 0
        if south_up:
            log.info("%s %s is south-up: flipping rows to north-up", what, path)
            t = Affine(t.a, 0.0, t.c, 0.0, -t.e, t.f + t.e * ds.height)
        return BandHeader(
            path=path,
            what=what,
            band=use,
            shape=(int(ds.height), int(ds.width)),
            transform=north_up_transform(t, f"{what} {path}"),
            south_up=south_up,
            crs=_file_crs(ds),
            nodata=None if ds.nodata is None else float(ds.nodata),
            scale=float(ds.scales[use - 1]),
            offset=float(ds.offsets[use - 1]),
        )


@dataclass(frozen=True)
class ValueStats:
    """What the value checks need of a block: merged over blocks, identical for one block."""

    n_inf: int
    n_sentinel: tuple[int, ...]
    n_huge: int
    huge_example: float
    n_valid: int
    lo: float
    hi: float

    @staticmethod
    def empty() -> ValueStats:
        return ValueStats(0, (0,) * len(NODATA_SENTINELS), 0, np.nan, 0, np.inf, -np.inf)

    @staticmethod
    def of_raw(raw: RawBand, header: BandHeader) -> ValueStats:
        """Statistics of raw (stored) values; lo/hi in metres."""
        mask = _mask(raw)
        valid = np.asarray(raw.data)
        valid = valid.ravel() if not mask.any() else valid[~mask]  # issue 13: no copy
        fast = ValueStats._of_finite(valid, header)
        if fast is not None:
            return fast
        is_float = valid.dtype.kind == "f"
        n_inf = int(np.isinf(valid).sum()) if is_float else 0
        counts = tuple(int(np.count_nonzero(valid == s)) for s in NODATA_SENTINELS)
        n_huge, example = 0, np.nan
        if is_float:
            huge = np.abs(valid) >= HUGE_VALUE  # in the file's precision: no float64 copy
            n_huge = int(np.count_nonzero(huge))
            example = float(valid[huge][0]) if n_huge else np.nan
        finite = valid[np.isfinite(valid)] if is_float else valid
        if finite.size == 0:
            return ValueStats(n_inf, counts, n_huge, example, 0, np.inf, -np.inf)
        ends = sorted(header.to_metres(float(v)) for v in (finite.min(), finite.max()))
        return ValueStats(n_inf, counts, n_huge, example, int(finite.size), ends[0], ends[1])

    @staticmethod
    def _of_finite(valid: npt.NDArray[Any], header: BandHeader) -> ValueStats | None:
        """:meth:`of_raw` of float values whose minimum and maximum are finite and below
        :data:`HUGE_VALUE` (then no value is NaN, infinite or huge: the common DEM) from
        two reductions instead of full-size masks; None otherwise."""
        if valid.dtype.kind != "f" or valid.size == 0:
            return None
        lo, hi = float(valid.min()), float(valid.max())  # NaN if any value is NaN
        if not (np.isfinite(lo) and np.isfinite(hi)) or max(-lo, hi) >= HUGE_VALUE:
            return None
        counts = tuple(
            int(np.count_nonzero(valid == v)) if lo <= v <= hi else 0 for v in NODATA_SENTINELS
        )
        ends = sorted(header.to_metres(v) for v in (lo, hi))
        return ValueStats(0, counts, 0, np.nan, int(valid.size), ends[0], ends[1])

    @staticmethod
    def of_values(values: npt.NDArray[np.floating[Any]]) -> ValueStats:
        """Statistics of values already converted (NaN nodata): count and range only (one
        compiled pass in threads, no copy of the finite values)."""
        n, lo, hi = finite_range(values)
        empty = ValueStats.empty()
        return replace(empty, n_valid=n, lo=lo, hi=hi) if n else empty

    def merge(self, other: ValueStats) -> ValueStats:
        return ValueStats(
            self.n_inf + other.n_inf,
            tuple(a + b for a, b in zip(self.n_sentinel, other.n_sentinel, strict=True)),
            self.n_huge + other.n_huge,
            self.huge_example if np.isfinite(self.huge_example) else other.huge_example,
            self.n_valid + other.n_valid,
            min(self.lo, other.lo),
            max(self.hi, other.hi),
        )

    def check_raw(self, header: BandHeader) -> None:
        """Refuse ±inf and common nodata values that the file holds as data (undeclared).

        Raises:
            InputDataError: naming the count, the value and the ``gdal_edit.py`` fix.
        """
        what, path, nodata = header.what, header.path, header.nodata
        if self.n_inf:
            raise InputDataError(
                f"{what} {path}: {self.n_inf} cells are ±infinity; expected finite values or "
                "nodata: set those cells to the file's nodata value"
            )
        declared = "declares no nodata" if nodata is None else f"declares nodata = {nodata:g}"
        for sentinel, n in zip(NODATA_SENTINELS, self.n_sentinel, strict=True):
            if n:
                raise InputDataError(
                    f"{what} {path}: {n} cells hold {sentinel:g}, a common nodata value, but "
                    f"the file {declared}; declare it: gdal_edit.py -a_nodata {sentinel:g} "
                    f"{path.name}"
                )
        if self.n_huge:
            example = self.huge_example
            raise InputDataError(
                f"{what} {path}: {self.n_huge} cells hold {example:.6g} (|value| ≥ "
                f"{HUGE_VALUE:g}: a float 'max' nodata value), but the file {declared}; "
                f"declare it: gdal_edit.py -a_nodata {example:.9g} {path.name}"
            )


def window_stats(header: BandHeader, r0: int, r1: int, c0: int, c1: int) -> ValueStats:
    """Read one window and return its :class:`ValueStats` (one dask task per block)."""
    return ValueStats.of_raw(header.read_raw(r0, r1, c0, c1), header)


def check_geographic_bounds(
    transform: Affine, shape: tuple[int, int], crs: CRS, source: str
) -> None:
    """Refuse a geographic CRS whose grid bounds leave ±360° in x or ±90° in y.

    Such a grid is almost always metric (UTM, national grid) coordinates labelled WGS 84.
    x is checked against ±360° (both the −180..180 and the 0..360 conventions pass).

    Raises:
        GridError: bounds outside the ranges above.
    """
    if not crs.is_geographic:
        return
    ny, nx = shape
    xs = (transform.c, transform.c + transform.a * nx)
    ys = (transform.f, transform.f + transform.e * ny)
    tol = GEOGRAPHIC_TOLERANCE_DEG
    x_bad = min(xs) < -360 - tol or max(xs) > 360 + tol
    y_bad = min(ys) < -90 - tol or max(ys) > 90 + tol
    if x_bad or y_bad:
        axes = " and ".join(
            a for a, bad in (("x (longitude) beyond ±360°", x_bad), ("y beyond ±90°", y_bad)) if bad
        )
        key = "[dem] crs = 'EPSG:xxxx' or " if source.startswith("DEM") else ""
        raise GridError(
            f"{source}: the CRS is geographic ({crs.name}, degrees) but the grid spans "
            f"x {min(xs):.6g}..{max(xs):.6g}, y {min(ys):.6g}..{max(ys):.6g}: {axes}. These look "
            f"like metric coordinates labelled with a geographic CRS; give the right CRS with "
            f"{key}gdal_edit.py -a_srs EPSG:xxxx on the file"
        )
