"""Shared helpers of the grid kernels: per-row cell sizes and row-strip evaluation.

Full-grid float temporaries of a large array cost page faults and cache misses (fresh memory
for every intermediate); evaluating an elementwise kernel on strips of rows keeps its
temporaries small and gives identical numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

#: Rows per strip: work arrays of a strip stay in cache (no full-grid float temporaries).
STRIP_ROWS = 64


def by_strips(
    fn: Callable[..., npt.NDArray[Any]], *arrays: npt.NDArray[Any], dtype: Any = np.float32
) -> npt.NDArray[Any]:
    """Apply an elementwise ``fn`` to row strips of same-shaped arrays; same numbers, less memory.

    Full-grid temporaries of a large array cost page faults and cache misses; a strip of
    :data:`STRIP_ROWS` rows keeps them small. ``fn`` must be elementwise along rows.
    """
    out = np.empty(arrays[0].shape, dtype=dtype)
    for r0 in range(0, arrays[0].shape[0], STRIP_ROWS):
        r1 = r0 + STRIP_ROWS
        out[r0:r1] = fn(*(a[r0:r1] for a in arrays))
    return out


Spacing = float | npt.NDArray[np.floating]


def per_row_spacing(spacing: Spacing, ny: int, name: str) -> npt.NDArray[np.float64]:
    """A cell size (m) as a (ny,) float64 array (one value per row), checking shape and sign.

    Raises:
        ValueError: not a float or one value per row, or not finite and positive.
    """
    arr = np.asarray(spacing, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(ny, float(arr))
    if arr.shape != (ny,):
        raise ValueError(
            f"{name} must be a float or a 1-D array with one value per row ({ny}), "
            f"got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be finite and positive (metres), got {arr.min()!r}")
    return arr


def as_float(x: npt.ArrayLike) -> npt.NDArray[np.floating]:
    """``x`` as a floating array (float32 and float64 kept, anything else float64)."""
    arr = np.asarray(x)
    return arr if arr.dtype.kind == "f" else arr.astype(np.float64)
