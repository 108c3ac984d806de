"""Row-strip evaluation of elementwise kernels on large grids.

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
