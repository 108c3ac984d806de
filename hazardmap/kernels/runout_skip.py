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

from hazardmap.kernels.borrow import borrowed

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


# com4FlowPy's preview mode (``previewMode``, ``flowCore.calculation``): after each routed
# release cell, every release cell its path reached with z_δ > 0 (float32, as com4FlowPy's
# zDeltaArray) leaves the sorted list of release cells, and the loop index goes on in the
# shortened list. A Fenwick tree over the sorted positions finds the k-th cell still listed.


@njit(cache=True)
def listed_tree(n: int) -> I64:
    """Fenwick tree (1-based, size n + 1) of n listed positions, all present."""
    tree = np.zeros(n + 1, dtype=np.int64)
    for i in range(1, n + 1):
        tree[i] += 1
        j = i + (i & -i)
        if j <= n:
            tree[j] += tree[i]
    return tree


@njit(cache=True)
def unlist(tree: I64, pos: int) -> None:
    """Remove sorted position ``pos`` (0-based) from the list."""
    i = pos + 1
    while i < tree.shape[0]:
        tree[i] -= 1
        i += i & -i


@njit(cache=True)
def kth_listed(tree: I64, k: int) -> int:
    """The sorted position (0-based) of the k-th (0-based) listed cell, −1 if fewer."""
    n = tree.shape[0] - 1
    step = 1
    while step * 2 <= n:
        step *= 2
    pos = 0
    rem = k + 1
    while step > 0:
        if pos + step <= n and tree[pos + step] < rem:
            pos += step
            rem -= tree[pos]
        step //= 2
    return pos if pos < n else -1


@njit(cache=True)
def unlist_reached(
    n: int, ent_i: I64, ent_f: F64, position: I64, listed: npt.NDArray[np.bool_], tree: I64
) -> None:
    """Preview mode: unlist every release cell this path's ``n`` visits reached with
    float32(z_δ) > 0 (``position``: the sorted position of each release cell, −1 elsewhere)."""
    ent_i, ent_f, position, listed = (
        borrowed(ent_i),
        borrowed(ent_f),
        borrowed(position),
        borrowed(listed),
    )
    tree = borrowed(tree)
    for i in range(n):
        r, c = ent_i[i, 0], ent_i[i, 1]
        p = position[r, c]
        if p >= 0 and listed[p] and np.float32(ent_f[i, 1]) > 0:
            listed[p] = False
            unlist(tree, p)


@njit(cache=True)
def listed_rank(tree: I64, pos: int) -> int:
    """The list index of sorted position ``pos`` (listed positions before it)."""
    i = pos
    total = 0
    while i > 0:
        total += tree[i]
        i -= i & -i
    return total
