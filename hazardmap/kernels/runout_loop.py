"""The loop over release cells of the Flow-Py runout (com4FlowPy's ``flowCore.calculation``).

:func:`route_all` routes the release cells one after the other, each with
:func:`~hazardmap.kernels.runout_core.route_release_cell`, folds every path into the output
stack and applies the release-cell skips of :mod:`hazardmap.kernels.runout_skip` (dominance,
preview mode). Thread-parallel drivers are in :mod:`hazardmap.kernels.runout_parallel` and
:mod:`hazardmap.kernels.runout_preview`; they share :func:`loop_state`, :func:`next_routed`
and :func:`take_path`, so every driver takes the same cells in the same order.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

from hazardmap.kernels.runout_core import (
    N_OUT,
    O_FLUX,
    O_FP,
    O_LEN,
    O_ROUTED,
    O_SL,
    O_ZD,
    O_ZONE_ZD,
    fold_path,
    neighbour_spacing,
    route_path,
    visit_tables,
)
from hazardmap.kernels.runout_skip import kth_listed, listed_tree, mark_dominated, unlist_reached

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
Bool = npt.NDArray[np.bool_]
Skip = tuple[I64, Bool, float]  #: dominance: zone per cell, dominated flag, flux limit
Listing = tuple[I64, Bool, I64]  #: sorted position per cell, listed flag, Fenwick tree
State = tuple[F64, Skip, Listing]  #: output stack, dominance, list of release cells


@njit(cache=True)
def new_stack(ny: int, nx: int) -> F64:
    """An empty output stack: max fields at −inf, sums and counts 0, zone 0 with z_δ −1."""
    out = np.zeros((ny, nx, N_OUT))
    for f in (O_ZD, O_FLUX, O_FP, O_SL, O_LEN):
        out[:, :, f] = -np.inf
    out[:, :, O_ZONE_ZD] = -1.0
    return out


@njit(cache=True)
def cell_grid(rows: I64, cols: I64, values: I64, shape: tuple[int, int]) -> I64:
    """A grid with ``values[i]`` at (rows[i], cols[i]) and −1 elsewhere."""
    grid = np.full(shape, -1, dtype=np.int64)
    for i in range(rows.shape[0]):
        grid[rows[i], cols[i]] = values[i]
    return grid


@njit(cache=True)
def loop_state(
    rows: I64, cols: I64, zones: I64, shape: tuple[int, int], dominance_flux: float
) -> State:
    """The loop's state: an empty output stack, the dominance flags (with each release
    cell's zone) and the list of release cells (all listed) in the given order."""
    n = rows.shape[0]
    dom = (cell_grid(rows, cols, zones, shape), np.zeros(shape, np.bool_), dominance_flux)
    listing = (cell_grid(rows, cols, np.arange(n), shape), np.ones(n, np.bool_), listed_tree(n))
    return new_stack(shape[0], shape[1]), dom, listing


@njit(cache=True)
def next_routed(it: int, valid: Bool, cells: tuple[I64, I64], dom: Skip,
                tree: I64) -> tuple[int, int]:  # fmt: skip
    """The loop from list index ``it``: (release cell it routes next, next index), or −1.

    Cells that are not valid or dominated are passed over, as com4FlowPy passes over
    release cells with nodata around them. Without preview mode nothing is ever unlisted,
    so the k-th listed cell is the k-th cell."""
    rows, cols = cells
    while True:
        i = kth_listed(tree, it)
        if i < 0:
            return -1, it
        it += 1
        if valid[rows[i], cols[i]] and not dom[1][rows[i], cols[i]]:
            return i, it


@njit(cache=True, nogil=True)
def take_path(
    i: int, n: int, cells: tuple[I64, I64, I64], tables: tuple[I64, F64], state: State,
    preview: bool,
) -> None:  # fmt: skip
    """Take release cell ``i``'s routed path (``n`` visits in ``tables``): fold it into the
    output stack, mark the cells it dominates and, in preview mode, unlist the release
    cells it reached."""
    out, dom, (position, listed, tree) = state
    ent_i, ent_f = tables
    fold_path(n, cells[2][i], ent_i, ent_f, out)
    mark_dominated(n, cells[2][i], ent_i, ent_f, dom)
    if preview:
        unlist_reached(n, ent_i, ent_f, position, listed, tree)
    out[cells[0][i], cells[1][i], O_ROUTED] = 1.0


@njit(cache=True, nogil=True)
def route_all(
    dem: F64,
    valid: Bool,
    rows: I64,
    cols: I64,
    zones: I64,
    dx: F64,
    dy: F64,
    par: F64,
    dominance_flux: float = 0.0,
    preview: bool = False,
) -> F64:
    """Route every release cell (in the given order) and return the output stack (ny, nx, N_OUT).

    ``valid``: cells that may be computed (see ``runout.valid_cells``); release cells that
    are not valid are skipped, as in com4FlowPy. ``dominance_flux`` > 0 also skips a release
    cell that an earlier (higher) release cell of the same zone reached with at least that
    flux (``mark_dominated``); 0 routes every cell (com4FlowPy). ``preview``: com4FlowPy's
    preview mode (``unlist_reached``): a release cell reached with z_δ > 0 by an earlier
    path leaves the list. The result depends only on the order of the cells.
    """
    state = loop_state(rows, cols, zones, (dem.shape[0], dem.shape[1]), dominance_flux)
    pending = np.full(dem.shape, -1, dtype=np.int64)
    sp = (dx, dy, neighbour_spacing(dx, dy))
    store = visit_tables(1024)
    it = 0
    while True:
        i, it = next_routed(it, valid, (rows, cols), state[1], state[2][2])
        if i < 0:
            return state[0]
        store, n = route_path(rows[i], cols[i], dem, valid, sp, par, pending, store)
        take_path(i, n, (rows, cols, zones), (store[0], store[1]), state, preview)
