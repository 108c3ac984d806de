"""A band window read with its nodata masked, decoded once (issue 13, session 7).

``rasterio``'s ``read(masked=True)`` asks GDAL for the band's mask too; when that mask is
the nodata value's (``GMF_NODATA``), GDAL's nodata mask band reads — decodes — the window a
second time to compare it with the nodata value. An 8192² ZSTD DEM: 1.49 s masked against
0.67 s plain. :func:`read_masked` reads the window once and compares in numpy exactly as
GDAL's ``GDALNoDataMaskBand`` does (``gcore/gdalnodatamaskband.cpp``):

- integer bands (8 to 32 bits): equal to the nodata value cast to the band's type (C++
  ``static_cast``: truncated toward zero);
- float bands: NaN where the nodata value is NaN, else GDAL's ``ARE_REAL_EQUAL``: equal, or
  ``|v − nodata| < FLT_EPSILON · |v + nodata| · 2`` in the band's precision (float16 bands in
  float32, as GDAL's work type).

Any other mask (alpha band, per-dataset or internal mask, all valid, 64-bit or complex
values) is read by rasterio as before. The result is the masked array rasterio returns
(same data, same mask, the nodata value as fill value); tests compare the two on every case.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit
from rasterio.enums import MaskFlags
from rasterio.windows import Window

#: Band types compared here (the others keep rasterio's masked read).
_INTEGERS = frozenset({"uint8", "int8", "uint16", "int16", "uint32", "int32"})
_FLOATS: dict[str, type[np.floating[Any]]] = {
    "float16": np.float32,
    "float32": np.float32,
    "float64": np.float64,
}

_FLT_EPSILON = float(np.finfo(np.float32).eps)


#: Rows compared at a time (bounded temporaries).
_STRIP_ROWS = 256


def nodata_mask(data: npt.NDArray[Any], nodata: float) -> npt.NDArray[np.bool_]:
    """True where GDAL's nodata mask band says nodata (its value 0), for the band types of
    :data:`_INTEGERS` and :data:`_FLOATS`; compared by row strips (no full-size temporaries).

    float32 and float64 bands with a number as nodata: one compiled pass, the same
    operations in the band's precision (issue 13, session 10: an 8192² DEM 0.3-0.5 s of
    numpy passes, on the run's serial start, instead of ~0.05 s)."""
    out = np.empty(data.shape, dtype=bool)
    if _compiled(data.dtype.name, nodata):
        _near(np.ascontiguousarray(data).reshape(-1), nodata, out.reshape(-1))
        return out
    for r0 in range(0, data.shape[0], _STRIP_ROWS):
        rows = slice(r0, r0 + _STRIP_ROWS)
        out[rows] = _nodata_strip(data[rows], nodata)
    return out


def _nodata_strip(data: npt.NDArray[Any], nodata: float) -> npt.NDArray[np.bool_]:
    kind = data.dtype.name
    if kind in _INTEGERS:
        same: npt.NDArray[np.bool_] = np.equal(data, data.dtype.type(int(nodata)))
        return same
    work = _FLOATS[kind]
    values = data.astype(work, copy=False)
    nd = work(nodata)
    if math.isnan(float(nd)):
        nan: npt.NDArray[np.bool_] = np.isnan(values)
        return nan
    with np.errstate(over="ignore", invalid="ignore"):
        near: npt.NDArray[np.bool_] = np.abs(values - nd) < (
            work(_FLT_EPSILON) * np.abs(values + nd) * work(2)
        )
    near |= values == nd
    return near


def _compiled(dtype: str, nodata: float) -> bool:
    """Whether :func:`nodata_mask` compares a band of ``dtype`` in one compiled pass."""
    return dtype in ("float32", "float64") and not math.isnan(nodata)


def _near(flat: npt.NDArray[Any], nodata: float, out: npt.NDArray[np.bool_]) -> None:
    """:func:`_near_into` with its constants in the type of ``flat``."""
    work = flat.dtype.type
    _near_into(flat, work(nodata), work(_FLT_EPSILON), work(2), out)


@njit(nogil=True, cache=True)
def _near_into(values: Any, nd: Any, eps: Any, two: Any, out: npt.NDArray[np.bool_]) -> None:
    """GDAL's ``ARE_REAL_EQUAL(v, nd)`` as :func:`_nodata_strip` computes it, in the
    precision of ``values`` (``nd``, ``eps`` and ``two`` of the same type)."""
    for i in range(values.size):
        v = values[i]
        out[i] = abs(v - nd) < eps * abs(v + nd) * two or v == nd


def fast_nodata(ds: Any, band: int) -> float | None:
    """The band's nodata value if its mask is that value's alone and :func:`nodata_mask`
    knows its type; None where rasterio's masked read is kept."""
    flags = list(ds.mask_flag_enums[band - 1])
    nodata = ds.nodatavals[band - 1]
    dtype = ds.dtypes[band - 1]
    known = dtype in _INTEGERS or dtype in _FLOATS
    return float(nodata) if flags == [MaskFlags.nodata] and nodata is not None and known else None


def read_masked(ds: Any, band: int, window: Window) -> np.ma.MaskedArray[Any, Any]:
    """``ds.read(band, window=window, masked=True)``, decoding the window once where the mask
    is the nodata value's (:func:`fast_nodata`)."""
    nodata = fast_nodata(ds, band)
    if nodata is None:
        masked: np.ma.MaskedArray[Any, Any] = ds.read(band, window=window, masked=True)
        return masked
    loading = _load_kernel(ds.dtypes[band - 1], nodata)
    data = ds.read(band, window=window)
    if loading is not None:
        loading.join()
    return np.ma.MaskedArray(data, mask=nodata_mask(data, nodata), fill_value=nodata)


def _load_kernel(dtype: str, nodata: float) -> threading.Thread | None:
    """Load the compiled comparison in a thread while GDAL decodes the window (issue 13,
    session 10: a process's first compiled call starts numba, 0.25-0.5 s, which otherwise
    follows the read on the run's serial start)."""
    if not _compiled(dtype, nodata):
        return None
    thread = threading.Thread(target=_near, args=(np.zeros(1, dtype), nodata, np.zeros(1, bool)))
    thread.start()
    return thread
