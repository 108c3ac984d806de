"""Thread-parallel driver of the Flow-Py core (hazardmap.kernels.runout_core).

Flow-Py routes every release cell on its own, so release cells can be split into chunks
routed on separate threads and their output stacks combined: maxima by max, sums and counts
by sum (in chunk order), the zone id by the largest z_δ (ties: smallest id). The maxima, the
counts, the zone ids and the reach are therefore the same for any number of threads, bit
for bit; only the two flux sums (routing, deposited) change in their last bits with the
grouping. Chunks: see :func:`chunk_ids`. Memory: one output stack of 10 float64 per grid
cell per chunk.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import numpy.typing as npt
from numba import njit, prange

from hazardmap.kernels.runout_core import (
    N_ENT_F,
    N_OUT,
    O_COUNT,
    O_DEP,
    O_FLUX,
    O_FP,
    O_LEN,
    O_ROUT,
    O_ROUTED,
    O_SL,
    O_ZD,
    O_ZONE,
    O_ZONE_ZD,
    fold_path,
    neighbour_spacing,
    route_release_cell,
)
from hazardmap.kernels.runout_loop import cell_grid, new_stack, route_all
from hazardmap.kernels.runout_skip import kth_listed, listed_tree, mark_dominated, unlist_reached

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
_MAX_FIELDS = np.array([O_ZD, O_FLUX, O_FP, O_SL, O_LEN], dtype=np.int64)
_SUM_FIELDS = np.array([O_ROUT, O_DEP, O_COUNT, O_ROUTED], dtype=np.int64)


@njit(cache=True)
def combine_cell(stacks: F64, r: int, c: int, out: F64) -> None:
    """Combine the chunks' values of one cell into ``out[r, c]``."""
    out[r, c] = stacks[0, r, c]
    for k in range(1, stacks.shape[0]):
        for f in _MAX_FIELDS:
            out[r, c, f] = max(out[r, c, f], stacks[k, r, c, f])
        for f in _SUM_FIELDS:
            out[r, c, f] += stacks[k, r, c, f]
        zd = stacks[k, r, c, O_ZONE_ZD]
        zone = stacks[k, r, c, O_ZONE]
        best = out[r, c, O_ZONE_ZD]
        if zd > best or (zd == best and zd >= 0.0 and zone < out[r, c, O_ZONE]):
            out[r, c, O_ZONE_ZD] = zd
            out[r, c, O_ZONE] = zone


@njit(cache=True)
def combine_stacks(stacks: F64) -> F64:
    """The output stack of all chunks together, (n_chunks, ny, nx, N_OUT) -> (ny, nx, N_OUT)."""
    out = np.empty(stacks.shape[1:])
    for r in range(stacks.shape[1]):
        for c in range(stacks.shape[2]):
            combine_cell(stacks, r, c, out)
    return out


@njit(cache=True, parallel=True)
def route_parallel(
    dem: F64,
    valid: npt.NDArray[np.bool_],
    cells: tuple[I64, I64, I64],
    chunk_of: I64,
    spacing: tuple[F64, F64],
    par: F64,
    dominance_flux: float,
) -> F64:
    """``route_all`` over the chunks of release cells ``chunk_of`` (0 … n−1), one per thread.

    ``cells`` = (rows, cols, zone ids) in routing order; each chunk keeps that order.
    """
    rows, cols, zones = cells
    ny, nx = dem.shape
    n_chunks = int(chunk_of.max()) + 1 if chunk_of.shape[0] > 0 else 1
    stacks = np.empty((n_chunks, ny, nx, N_OUT))
    for k in prange(n_chunks):
        sel = np.nonzero(chunk_of == k)[0]
        stacks[k] = route_all(
            dem,
            valid,
            rows[sel],
            cols[sel],
            zones[sel],
            spacing[0],
            spacing[1],
            par,
            dominance_flux,
        )
    return combine_stacks(stacks)


def chunk_ids(zones: I64, n_chunks: int, by_zone: bool) -> I64:
    """Chunk of each release cell (given in routing order).

    Interleaved (cell i to chunk i mod n: similar work per chunk, the cells being ordered by
    elevation), or ``by_zone``: whole zones to chunks, the largest zone first to the chunk
    with the fewest cells so far (ties: the smaller chunk), so that a zone's cells stay in
    one chunk in their order and the dominance skip (``route_all``) does not depend on
    ``n_chunks``.
    """
    if not by_zone:
        return np.arange(zones.shape[0], dtype=np.int64) % n_chunks
    ids, counts = np.unique(zones, return_counts=True)
    load = np.zeros(n_chunks, dtype=np.int64)
    chunk_of_zone: dict[int, int] = {}
    for i in np.lexsort((ids, -counts)):
        k = int(np.argmin(load))
        chunk_of_zone[int(ids[i])] = k
        load[k] += counts[i]
    return np.array([chunk_of_zone[int(z)] for z in zones], dtype=np.int64)


# Preview mode on several threads (``route_preview``). Which release cell is routed next
# depends on every earlier path, so the next few candidates (the cells the serial loop would
# route if no path unlisted another) are routed side by side, speculatively, and then taken
# in the serial order: a candidate is kept only if the serial loop reaches it, its path is
# folded in that order, and the rest are routed again in the next batch if still listed.
# The result is that of the serial loop (``route_all(..., preview=True)``), bit for bit.
Skip = tuple[I64, npt.NDArray[np.bool_], float]
SlotArgs = tuple[
    tuple[I64, I64],
    F64,
    npt.NDArray[np.bool_],
    tuple[F64, F64, F64],
    F64,
    tuple[I64, F64, I64, I64],
]
SLOT_VISITS = 4096  #: first capacity (visits) of a slot's tables; doubled when a path outgrows it
Listing = tuple[I64, npt.NDArray[np.bool_], I64]


@njit(cache=True)
def next_routed(it: int, valid: npt.NDArray[np.bool_], cells: tuple[I64, I64], dom: Skip,
                tree: I64) -> tuple[int, int]:  # fmt: skip
    """The serial loop from list index ``it``: (release cell it routes, next index), or −1."""
    rows, cols = cells
    while True:
        i = kth_listed(tree, it)
        if i < 0:
            return -1, it
        it += 1
        if valid[rows[i], cols[i]] and not dom[1][rows[i], cols[i]]:
            return i, it


@njit(cache=True)
def candidates(it: int, valid: npt.NDArray[np.bool_], cells: tuple[I64, I64], dom: Skip,
               tree: I64, out: I64) -> int:  # fmt: skip
    """The next ``len(out)`` cells the serial loop would route if no path unlisted any."""
    k = 0
    while k < out.shape[0]:
        i, it = next_routed(it, valid, cells, dom, tree)
        if i < 0:
            break
        out[k] = i
        k += 1
    return k


@njit(cache=True, nogil=True)
def route_slot(
    i: int, cells: tuple[I64, I64], dem: F64, valid: npt.NDArray[np.bool_],
    sp: tuple[F64, F64, F64], par: F64, slots: tuple[I64, F64, I64, I64], s: int,
) -> int:  # fmt: skip
    """Route release cell ``i`` into slot ``s``'s fixed tables; its number of visits, or −1
    if the tables were too small. Releases the GIL (slots run on Python threads)."""
    ti, tf, tl, pend = slots
    store = (ti[s], tf[s], tl[s])
    return route_release_cell(cells[0][i], cells[1][i], dem, valid, sp, par, pend[s], store, True)[
        3
    ]


def route_batch(pool: ThreadPoolExecutor, cand: I64, k: int, args: SlotArgs, counts: I64) -> None:
    """Route candidates ``cand[:k]`` side by side, one per slot: slot 0 on this thread, the
    others on ``pool``'s (``args`` = route_slot's cells, dem, valid, spacing, par, slots)."""
    cells, dem, valid, sp, par, slots = args

    def run(s: int) -> int:
        return int(route_slot(int(cand[s]), cells, dem, valid, sp, par, slots, s))

    futures = [pool.submit(run, s) for s in range(1, k)]
    counts[0] = run(0)
    for s, fut in enumerate(futures, start=1):
        counts[s] = fut.result()


def _slots(n: int, cap: int, shape: tuple[int, int]) -> tuple[I64, F64, I64, I64]:
    return (
        np.empty((n, cap, 5), np.int64),
        np.empty((n, cap, N_ENT_F)),
        np.empty((n, cap, 2), np.int64),
        np.full((n, *shape), -1, np.int64),
    )


@njit(cache=True)
def commit(
    it: int, cand: I64, k: int, counts: I64, state: tuple[F64, Skip, Listing],
    cells: tuple[I64, I64, I64], valid: npt.NDArray[np.bool_], slots: tuple[I64, F64, I64, I64],
) -> tuple[int, bool]:  # fmt: skip
    """Take the batch's paths in the serial loop's order; returns (list index, finished)."""
    out, dom, (position, listed, tree) = state
    rows, cols, zones = cells
    while True:
        i, nxt = next_routed(it, valid, (rows, cols), dom, tree)
        if i < 0:
            return it, True
        s = 0
        while s < k and cand[s] != i:
            s += 1
        if s == k:
            return it, False
        it = nxt
        ti, tf = slots[0][s], slots[1][s]
        fold_path(counts[s], zones[i], ti, tf, out)
        mark_dominated(counts[s], zones[i], ti, tf, dom)
        unlist_reached(counts[s], ti, tf, position, listed, tree)
        out[rows[i], cols[i], O_ROUTED] = 1.0
        cand[s] = -1


def route_preview(
    dem: F64, valid: npt.NDArray[np.bool_], cells: tuple[I64, I64, I64], spacing: tuple[F64, F64],
    par: F64, dominance_flux: float, n_slots: int,
) -> F64:  # fmt: skip
    """``route_all(..., preview=True)`` with ``n_slots`` paths routed side by side."""
    rows, cols, zones = cells
    shape = (dem.shape[0], dem.shape[1])
    out = new_stack(*shape)
    sp = (spacing[0], spacing[1], neighbour_spacing(spacing[0], spacing[1]))
    dom = (cell_grid(rows, cols, zones, shape), np.zeros(shape, np.bool_), dominance_flux)
    n = rows.shape[0]
    listing = (cell_grid(rows, cols, np.arange(n), shape), np.ones(n, np.bool_), listed_tree(n))
    cand, counts = np.empty(n_slots, np.int64), np.empty(n_slots, np.int64)
    slots, it = _slots(n_slots, SLOT_VISITS, shape), 0
    with ThreadPoolExecutor(max_workers=max(n_slots - 1, 1)) as pool:
        while True:
            k = candidates(it, valid, (rows, cols), dom, listing[2], cand)
            if k == 0:
                return out
            route_batch(pool, cand, k, ((rows, cols), dem, valid, sp, par, slots), counts)
            if counts[:k].min() < 0:  # a path outgrew its slot: larger slots, same batch again
                slots = _slots(n_slots, 2 * slots[0].shape[1], shape)
                continue
            it, done = commit(it, cand, k, counts, (out, dom, listing), cells, valid, slots)
            if done:
                return out
