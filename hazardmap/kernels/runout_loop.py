"""The loop over release cells of the Flow-Py runout (com4FlowPy's ``flowCore.calculation``).

:func:`route_all` routes the release cells one after the other, each with
:func:`~hazardmap.kernels.runout_core.route_release_cell`, folds every path into the output
stack and applies the release-cell skips of :mod:`hazardmap.kernels.runout_skip` (dominance,
preview mode). Thread-parallel drivers are in :mod:`hazardmap.kernels.runout_parallel`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

from hazardmap.kernels.runout_core import (
    N_ENT_F,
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
    route_release_cell,
)
from hazardmap.kernels.runout_skip import kth_listed, listed_tree, mark_dominated, unlist_reached

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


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


@njit(cache=True, nogil=True)
def route_all(
    dem: F64,
    valid: npt.NDArray[np.bool_],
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
    ny, nx = dem.shape
    out = new_stack(ny, nx)
    pending = np.full((ny, nx), -1, dtype=np.int64)
    sp = (dx, dy, neighbour_spacing(dx, dy))
    ent_i, ent_f = np.empty((1024, 5), np.int64), np.empty((1024, N_ENT_F))
    links = np.empty((1024, 2), np.int64)
    n_rel = rows.shape[0]
    position = cell_grid(rows, cols, np.arange(n_rel), (ny, nx))
    dom = (cell_grid(rows, cols, zones, (ny, nx)), np.zeros((ny, nx), np.bool_), dominance_flux)
    listed, tree = np.ones(n_rel, dtype=np.bool_), listed_tree(n_rel)
    it = 0
    while True:
        i = kth_listed(tree, it) if preview else (it if it < n_rel else -1)
        if i < 0:
            break
        it += 1
        r0, c0 = rows[i], cols[i]
        if not valid[r0, c0] or dom[1][r0, c0]:
            continue
        store = (ent_i, ent_f, links)
        ent_i, ent_f, links, n = route_release_cell(
            r0, c0, dem, valid, sp, par, pending, store, False
        )
        fold_path(n, zones[i], ent_i, ent_f, out)
        mark_dominated(n, zones[i], ent_i, ent_f, dom)
        if preview:
            unlist_reached(n, ent_i, ent_f, position, listed, tree)
        out[r0, c0, O_ROUTED] = 1.0
    return out
