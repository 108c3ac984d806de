"""com4FlowPy's preview mode on several threads (issue 16, session 4).

In preview mode (``route_all(..., preview=True)``) a release cell that an earlier path
reached with z_δ > 0 leaves the list, so which cell is routed next depends on every earlier
path. Here worker threads route, speculatively, the next cells the serial loop would route if
no path unlisted another (:func:`candidates`), each into a slot of its own (visit tables and
visit grid); the main thread takes the paths in the serial loop's order (:func:`next_routed`),
folds each into the output stack and unlists what it reached, exactly as the serial loop;
a speculative path whose cell the serial loop will not route is dropped (:func:`stale`).
The result is that of the serial loop, bit for bit, for any number of threads. The workers
are Python threads running a numba function that releases the GIL (an OpenMP ``prange``
spun its workers and lost to one thread on a loaded machine).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
import numpy.typing as npt
from numba import njit

from hazardmap.kernels.runout_core import (
    Store,
    neighbour_spacing,
    route_release_cell,
    visit_tables,
)
from hazardmap.kernels.runout_loop import (
    Listing,
    Skip,
    loop_state,
    next_routed,
    take_path,
)
from hazardmap.kernels.runout_skip import listed_rank

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
Bool = npt.NDArray[np.bool_]
Slot = tuple[Store, I64]  #: visit tables and scratch (``visit_tables``), visit grid
SLOT_VISITS = 4096  #: first capacity (visits) of a slot; doubled when a path outgrows it


@njit(cache=True)
def candidates(it: int, valid: Bool, cells: tuple[I64, I64], dom: Skip,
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


@njit(cache=True)
def stale(i: int, it: int, cells: tuple[I64, I64], dom: Skip, listing: Listing) -> bool:
    """True if the serial loop, now at list index ``it``, will never route cell ``i``."""
    if not listing[1][i] or dom[1][cells[0][i], cells[1][i]]:
        return True
    return listed_rank(listing[2], i) < it


@njit(cache=True, nogil=True)
def plan(
    it: int, cells: tuple[I64, I64], valid: Bool, dom: Skip, listing: Listing, flight: I64,
    dead: Bool, window: I64,
) -> tuple[int, int, int]:  # fmt: skip
    """One step of the main thread: the cell the serial loop routes now and the next list
    index (:func:`next_routed`), which cells in ``flight`` it will never route (into
    ``dead``, :func:`stale`) and the window of cells to route ahead (its length)."""
    i, nxt = next_routed(it, valid, cells, dom, listing[2])
    for j in range(flight.shape[0]):
        dead[j] = stale(flight[j], it, cells, dom, listing)
    return i, nxt, candidates(it, valid, cells, dom, listing[2], window)


@njit(cache=True, nogil=True)
def route_into(
    r0: int, c0: int, grid: tuple[F64, Bool], sp: tuple[F64, F64, F64], par: F64, slot: Slot
) -> int:
    """Route the release cell at (r0, c0) into ``slot``; its visits, or −1 if the slot is
    too small. Releases the GIL."""
    return route_release_cell(r0, c0, grid[0], grid[1], sp, par, slot[1], slot[0])


def new_slot(cap: int, shape: tuple[int, int]) -> Slot:
    """Empty visit tables for ``cap`` visits and a clear visit grid."""
    return visit_tables(cap), np.full(shape, -1, np.int64)


RouteFn = Callable[[int, Slot], int]


class _Speculation:
    """The slots (at most ``n_slots`` kept) and the paths in flight (cell → slot, future)."""

    def __init__(self, n_slots: int, shape: tuple[int, int], run: RouteFn) -> None:
        self.n_slots, self.shape, self.run = n_slots, shape, run
        self.free = [new_slot(SLOT_VISITS, shape) for _ in range(n_slots)]
        self.flight: dict[int, tuple[Slot, Future[int]]] = {}

    def launch(self, pool: ThreadPoolExecutor, cells: I64) -> None:
        """Route ahead the given cells not yet in flight, while slots are free."""
        for c in (int(v) for v in cells):
            if c not in self.flight and self.free:
                slot = self.free.pop()
                self.flight[c] = (slot, pool.submit(self.run, c, slot))

    def reclaim(self, dead: list[int]) -> None:
        """Free the slots of finished paths the serial loop will not take."""
        for c in dead:
            slot, fut = self.flight[c]
            if fut.done():
                del self.flight[c]
                self.free.append(slot)

    def take(self, i: int) -> tuple[Slot, int]:
        """Cell ``i``'s slot and visits: from its path in flight, else routed here."""
        if i in self.flight:
            slot, fut = self.flight.pop(i)
            n = fut.result()
        else:
            slot = self.free.pop() if self.free else new_slot(SLOT_VISITS, self.shape)
            n = self.run(i, slot)
        while n < 0:  # the path outgrew the slot: a larger one
            slot = new_slot(2 * slot[0][0].shape[0], self.shape)
            n = self.run(i, slot)
        return slot, n

    def give_back(self, slot: Slot) -> None:
        if len(self.free) + len(self.flight) < self.n_slots:
            self.free.append(slot)


def route_preview(
    dem: F64, valid: Bool, cells: tuple[I64, I64, I64], spacing: tuple[F64, F64],
    par: F64, dominance_flux: float, n_threads: int,
) -> F64:  # fmt: skip
    """``route_all(..., preview=True)`` with paths routed ahead on ``n_threads`` threads."""
    rows, cols, zones = cells
    shape = (dem.shape[0], dem.shape[1])
    state = loop_state(rows, cols, zones, shape, dominance_flux)
    out, dom, listing = state
    sp = (spacing[0], spacing[1], neighbour_spacing(spacing[0], spacing[1]))

    def run(c: int, slot: Slot) -> int:
        return int(route_into(int(rows[c]), int(cols[c]), (dem, valid), sp, par, slot))

    spec = _Speculation(2 * n_threads, shape, run)
    window = np.empty(2 * n_threads, np.int64)
    it = 0
    with ThreadPoolExecutor(max_workers=n_threads) as pool:
        while True:
            flight = np.fromiter(spec.flight, np.int64, len(spec.flight))
            dead = np.empty(flight.shape[0], np.bool_)
            i, nxt, k = plan(it, (rows, cols), valid, dom, listing, flight, dead, window)
            if i < 0:
                return out
            spec.reclaim(flight[dead].tolist())
            spec.launch(pool, window[:k])
            slot, visits = spec.take(i)
            take_path(i, visits, cells, (slot[0][0], slot[0][1]), state, True)
            spec.give_back(slot)
            it = nxt
