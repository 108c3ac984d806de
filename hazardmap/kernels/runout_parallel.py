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
from numba import njit

from hazardmap.kernels.runout_core import (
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
)
from hazardmap.kernels.runout_loop import route_all

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
_MAX_FIELDS = np.array([O_ZD, O_FLUX, O_FP, O_SL, O_LEN], dtype=np.int64)
_SUM_FIELDS = np.array([O_ROUT, O_DEP, O_COUNT, O_ROUTED], dtype=np.int64)


@njit(cache=True)
def combine_into(out: F64, other: F64) -> None:
    """Fold the output stack of a later chunk, ``other``, into ``out`` (in place)."""
    for r in range(out.shape[0]):
        for c in range(out.shape[1]):
            for f in _MAX_FIELDS:
                out[r, c, f] = max(out[r, c, f], other[r, c, f])
            for f in _SUM_FIELDS:
                out[r, c, f] += other[r, c, f]
            zd = other[r, c, O_ZONE_ZD]
            zone = other[r, c, O_ZONE]
            best = out[r, c, O_ZONE_ZD]
            if zd > best or (zd == best and zd >= 0.0 and zone < out[r, c, O_ZONE]):
                out[r, c, O_ZONE_ZD] = zd
                out[r, c, O_ZONE] = zone


def route_parallel(
    dem: F64,
    valid: npt.NDArray[np.bool_],
    cells: tuple[I64, I64, I64],
    chunk_of: I64,
    spacing: tuple[F64, F64],
    par: F64,
    dominance_flux: float,
) -> F64:
    """``route_all`` over the chunks of release cells ``chunk_of`` (0 … n−1), one thread each.

    ``cells`` = (rows, cols, zone ids) in routing order; each chunk keeps that order. The
    threads are Python threads running ``route_all``, which releases the GIL (numba's OpenMP
    ``prange`` spun its idle workers and lost to one thread on a loaded machine).
    """
    rows, cols, zones = cells
    n_chunks = int(chunk_of.max()) + 1 if chunk_of.shape[0] > 0 else 1

    def chunk(k: int) -> F64:
        sel = np.nonzero(chunk_of == k)[0]
        stack: F64 = route_all(
            dem, valid, rows[sel], cols[sel], zones[sel], spacing[0], spacing[1], par,
            dominance_flux,
        )  # fmt: skip
        return stack

    with ThreadPoolExecutor(max_workers=n_chunks) as pool:
        stacks = list(pool.map(chunk, range(n_chunks)))
    for other in stacks[1:]:  # in chunk order, so the sums round the same way every run
        combine_into(stacks[0], other)
    return stacks[0]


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
