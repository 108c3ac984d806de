"""com4FlowPy's preview mode on several threads (issue 16, sessions 4–5).

In preview mode (``route_all(..., preview=True)``) a release cell that an earlier path
reached with z_δ > 0 leaves the list, so which cell is routed next depends on every earlier
path. Here the next cells the serial loop would route if no path unlisted another
(:func:`candidates`) are queued and routed ahead, each into a slot of its own (visit tables
and visit grid), by ``n_threads − 1`` worker threads and by the main thread itself while the
path it needs is still being routed (:class:`_Ahead`). The main thread takes the paths in the
serial loop's order (:func:`next_routed`), folds each into the output stack and unlists what
it reached, exactly as the serial loop; a path whose cell the serial loop will not route is
dropped (:func:`stale`). The result is that of the serial loop, bit for bit, for any number
of threads. The routing is a numba function that releases the GIL (an OpenMP ``prange``
spun its workers and lost to one thread on a loaded machine).
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from numba import njit

from hazardmap.kernels.runout_core import (
    Store,
    neighbour_spacing,
    route_path,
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
) -> tuple[Store, int]:
    """Route the release cell at (r0, c0) into ``slot`` (:func:`route_path`: larger tables
    if the path outgrows them): the tables used and the visits. Releases the GIL."""
    return route_path(r0, c0, grid[0], grid[1], sp, par, slot[1], slot[0])


def new_slot(cap: int, shape: tuple[int, int]) -> Slot:
    """Empty visit tables for ``cap`` visits and a clear visit grid."""
    return visit_tables(cap), np.full(shape, -1, np.int64)


RouteFn = Callable[[int, Slot], tuple[Store, int]]


class _Ahead:
    """Release cells routed ahead of the serial loop: a queue in the loop's order, the cells
    being routed, the paths done (cell → slot, visits) and at most ``n_slots`` slots. Worker
    threads take the queue's head; so does the main thread while the path it needs next is
    still being routed (it never waits while there is work). All state is under ``cv``."""

    def __init__(self, n_slots: int, shape: tuple[int, int], run: RouteFn) -> None:
        self.n_slots, self.shape, self.run = n_slots, shape, run
        self.cv = threading.Condition()
        self.queue: list[int] = []
        self.busy: set[int] = set()
        self.dropped: set[int] = set()  # being routed, but the loop will not take them
        self.done: dict[int, tuple[Slot, int]] = {}
        self.free = [new_slot(SLOT_VISITS, shape) for _ in range(n_slots)]
        self.closed = False
        self.error: BaseException | None = None

    def outstanding(self) -> list[int]:
        """The cells queued, being routed (and still wanted) or done (under the lock)."""
        return [*self.queue, *(self.busy - self.dropped), *self.done]

    def _route(self, c: int) -> None:
        """Route the queue's head or cell ``c`` (called under the lock, which it releases
        while routing)."""
        if c in self.queue:
            self.queue.remove(c)
        self.busy.add(c)
        slot = self.free.pop() if self.free else new_slot(SLOT_VISITS, self.shape)
        self.cv.release()
        try:
            store, n = self.run(c, slot)
            slot = (store, slot[1])  # the tables grow when a path outgrows them
        finally:
            self.cv.acquire()
        self.busy.discard(c)
        if c in self.dropped:
            self.dropped.discard(c)
            self.give_back(slot)
        else:
            self.done[c] = (slot, n)
        self.cv.notify_all()

    def work(self) -> None:
        """A worker thread: route the queue's head until closed."""
        with self.cv:
            try:
                while True:
                    while not self.queue and not self.closed:
                        self.cv.wait()
                    if self.closed:
                        return
                    self._route(self.queue[0])
            except BaseException as exc:  # handed to the main thread
                self.error = exc
                self.cv.notify_all()

    def refresh(self, window: I64, dead: list[int]) -> None:
        """Forget the cells the loop will not route (``dead``), queue the window's others."""
        with self.cv:
            for c in dead:
                if c in self.queue:
                    self.queue.remove(c)
                elif c in self.done:
                    self.give_back(self.done.pop(c)[0])
                elif c in self.busy:
                    self.dropped.add(c)
            known = set(self.outstanding())
            for c in (int(v) for v in window):
                if c not in known and len(known) < self.n_slots:
                    self.queue.append(c)
                    known.add(c)
            self.cv.notify_all()

    def take(self, i: int) -> tuple[Slot, int]:
        """Cell ``i``'s path: done ahead, else routed here (routing the queue's head, not
        waiting, while a worker is still on ``i``)."""
        with self.cv:
            while i not in self.done:
                if self.error is not None:
                    raise self.error
                if i not in self.busy:
                    self._route(i)
                elif self.queue:
                    self._route(self.queue[0])
                else:
                    self.cv.wait()
            return self.done.pop(i)

    def give_back(self, slot: Slot) -> None:
        if len(self.free) < self.n_slots:
            self.free.append(slot)

    def close(self) -> None:
        with self.cv:
            self.closed = True
            self.cv.notify_all()


def route_preview(
    dem: F64, valid: Bool, cells: tuple[I64, I64, I64], spacing: tuple[F64, F64],
    par: F64, dominance_flux: float, n_threads: int,
) -> F64:  # fmt: skip
    """``route_all(..., preview=True)`` on ``n_threads`` threads: the main thread and
    ``n_threads`` − 1 workers route the next candidates, the main thread takes the paths in
    the serial order."""
    rows, cols, zones = cells
    shape = (dem.shape[0], dem.shape[1])
    state = loop_state(rows, cols, zones, shape, dominance_flux)
    out, dom, listing = state
    sp = (spacing[0], spacing[1], neighbour_spacing(spacing[0], spacing[1]))

    def run(c: int, slot: Slot) -> tuple[Store, int]:
        store, n = route_into(int(rows[c]), int(cols[c]), (dem, valid), sp, par, slot)
        return store, int(n)

    ahead = _Ahead(2 * n_threads, shape, run)
    window = np.empty(2 * n_threads, np.int64)
    workers = [threading.Thread(target=ahead.work) for _ in range(n_threads - 1)]
    for w in workers:
        w.start()
    it = 0
    try:
        while True:
            with ahead.cv:
                flight = np.array(ahead.outstanding(), np.int64)
            dead = np.empty(flight.shape[0], np.bool_)
            i, nxt, k = plan(it, (rows, cols), valid, dom, listing, flight, dead, window)
            if i < 0:
                return out
            ahead.refresh(window[:k], flight[dead].tolist())
            slot, visits = ahead.take(i)
            take_path(i, visits, cells, (slot[0][0], slot[0][1]), state, True)
            with ahead.cv:
                ahead.give_back(slot)
            it = nxt
    finally:
        ahead.close()
        for w in workers:
            w.join()
