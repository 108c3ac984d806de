"""Float grids as stored: float32, with a fill value where a value is not kept (issue 13).

The NetCDF writer (``_FillValue`` where NaN) and the GeoTIFF writer (nodata where not
finite) both cast a float block to float32 and fill the cells not kept. numpy does that in
three or four passes (cast copy, mask, negated mask, ``copyto``); :func:`filled_float32` is
one compiled pass with the same values: the mask is taken on the values before the cast
(a finite float64 beyond float32's range still becomes ±inf, as ``astype`` makes it).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

F32 = npt.NDArray[np.float32]


def filled_float32(values: npt.NDArray[Any], fill: float, *, nonfinite: bool) -> F32:
    """``values`` as float32 with ``fill`` where NaN (``nonfinite``: where not finite).

    Native contiguous float32/float64 grids take the compiled pass; other arrays numpy's
    (the same values)."""
    ok = values.dtype in (np.float32, np.float64) and values.dtype.isnative
    if not (ok and values.flags.c_contiguous):
        with np.errstate(over="ignore"):  # beyond float32: ±inf, as the compiled cast
            out = values.astype(np.float32)
        bad = ~np.isfinite(values) if nonfinite else np.isnan(values)
        np.copyto(out, np.float32(fill), where=bad)
        return out
    out = np.empty(values.shape, np.float32)
    _fill_into(values.reshape(-1), np.float32(fill), nonfinite, out.reshape(-1))
    return out


@njit(nogil=True, cache=True)
def _fill_into(src: Any, fill: np.float32, nonfinite: bool, out: F32) -> None:
    for i in range(src.size):
        v = src[i]
        bad = not np.isfinite(v) if nonfinite else np.isnan(v)
        out[i] = fill if bad else np.float32(v)
