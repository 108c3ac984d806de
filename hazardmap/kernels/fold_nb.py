"""Compiled bisection of :mod:`hazardmap.kernels.fold`'s fixed-point table (issue 13,
session 13).

The table of N_A and N_R (2¹⁷ + 1 targets on each branch of Σ_0, eq. 10) is built by
bisection to machine precision: each target's bracket is halved until a step moves
neither bound (then every further step repeats it), at most 64 times. numpy did it as
~20 passes over the whole target array per step, holding the GIL between them (0.3-0.45 s
on a fast machine, 1.0-1.3 s on a slow one). Here one call does every target, cell by cell,
without the GIL (``nogil=True``): the run's command starts it in a thread while it imports
the rest of the stack, on the core the imports leave idle, and it takes ~60 % of numpy's
CPU time.

Each step is numpy's arithmetic in the same order (``0.5 (lo + hi)``, Σ_0 of
:func:`~hazardmap.kernels.fold.fixed_point_sigma`, no fast-math), so the roots are the
same floats where numpy's ``exp`` and ``cbrt`` are the C library's; where numpy uses its
own SIMD ``exp`` (AVX-512 machines) a root may differ in its last bits (tests compare to
1e-13 relative). ``cache=True``: compiled once per install (``__pycache__``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

#: Bisection steps at most: the bracket of either branch reaches adjacent floats before.
MAX_STEPS = 64


@njit(nogil=True, cache=True)
def _fixed_point_sigma(n: float) -> float:  # pragma: no cover - compiled
    """Σ_0(N_C) of eq. (10), as :func:`hazardmap.kernels.fold.fixed_point_sigma`."""
    f = (1.0 + 0.5 * n) / (1.0 - 2.0 * n)
    return f * f * (2.0 + 0.5 * (1.0 - n) / np.cbrt(n * n))  # type: ignore[no-any-return]


@njit(nogil=True, cache=True)
def bisect_branch(
    target: npt.NDArray[np.float64],
    lo: float,
    hi: float,
    log: bool,
    out: npt.NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """``out[k]``: the root of Σ_0(N) = ``target[k]`` on one monotone branch of Σ_0.

    ``log=True``: branch A, variable ln N on [lo, hi], Σ_0 decreasing (``out`` is N).
    ``log=False``: branch R, variable N on [lo, hi], Σ_0 increasing.
    """
    for k in range(target.size):
        t = target[k]
        a = lo
        b = hi
        for _ in range(MAX_STEPS):
            mid = 0.5 * (a + b)
            above = _fixed_point_sigma(np.exp(mid) if log else mid) > t
            if above == log:  # branch A: Σ_0(mid) > target, the root is right of mid
                if mid == a:
                    break  # no bound moves: every further step is this one
                a = mid
            else:
                if mid == b:
                    break
                b = mid
        mid = 0.5 * (a + b)
        out[k] = np.exp(mid) if log else mid
