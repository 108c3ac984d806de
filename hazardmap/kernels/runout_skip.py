"""The dominance skip of the Flow-Py runout (issue 16): which release cells need no routing.

A release cell that an earlier (higher) release cell of the same zone reached with z_δ > 0
and at least a share f of flux is *dominated*: its own path starts with z_δ = 0 and flux 1
from the same cell, so most of what it would add is already there. ``route_all`` (in
:mod:`hazardmap.kernels.runout_core`) skips dominated cells when f > 0; this is an
approximation whose error is measured in benchmarks/results/runout.md.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


@njit(cache=True)
def mark_dominated(
    n: int, zone: int, ent_i: I64, ent_f: F64, dom: tuple[I64, npt.NDArray[np.bool_], float]
) -> None:
    """Mark the release cells of ``zone`` that this path passed with flux ≥ ``dom[2]``.

    ``ent_i``/``ent_f``: the path's visit tables (columns 0, 1 = row, col; 0 = flux), ``n``
    visits.

    ``dom`` = (release label per cell, dominated flag per cell, flux limit; ≤ 0 = off). Such
    a cell is *dominated*: the path reaches it with z_δ > 0 (the cell's own path starts with
    0) and at least that share of its own starting flux 1, so routing it adds little (see
    ``route_all``).
    """
    labels, dominated, limit = dom
    if limit <= 0.0:
        return
    for i in range(n):
        r, c = ent_i[i, 0], ent_i[i, 1]
        if i > 0 and labels[r, c] == zone and ent_f[i, 0] >= limit:
            dominated[r, c] = True
