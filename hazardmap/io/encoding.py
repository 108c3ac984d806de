"""Float grids as stored: cast, with a fill value where a value is not kept (issue 13).

The NetCDF writer (``_FillValue`` where NaN) and the GeoTIFF writer (nodata where not
finite) both cast a float block to the stored type and fill the cells not kept: one rule,
:func:`filled`. numpy does it in three or four passes (cast copy, mask, negated mask,
``copyto``); to float32 from native float32/float64 it is one compiled pass with the same
values: the mask is taken on the values before the cast (a finite float64 beyond float32's
range still becomes ±inf, as ``astype`` makes it).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from hazardmap.kernels.fused import compilable

F32 = npt.NDArray[np.float32]


def filled(
    values: npt.NDArray[Any], dtype: npt.DTypeLike, fill: float, *, nonfinite: bool
) -> npt.NDArray[Any]:
    """``values`` as ``dtype`` with ``fill`` where NaN (``nonfinite``: where not finite)."""
    if np.dtype(dtype) == np.float32 and compilable(values, np.float64) is values:
        out = np.empty(values.shape, np.float32)
        flat = np.ascontiguousarray(values).reshape(-1)
        _fill_into(flat, np.float32(fill), nonfinite, out.reshape(-1))
        return out
    with np.errstate(over="ignore"):  # beyond float32: ±inf, as the compiled cast
        cast = values.astype(dtype)  # a copy; then the fill value where not kept
    bad = ~np.isfinite(values) if nonfinite else np.isnan(values)
    np.copyto(cast, np.float32(fill), where=bad)
    return cast


@njit(nogil=True, cache=True)
def _fill_into(src: Any, fill: np.float32, nonfinite: bool, out: F32) -> None:
    for i in range(src.size):
        v = src[i]
        bad = not np.isfinite(v) if nonfinite else np.isnan(v)
        out[i] = fill if bad else np.float32(v)
