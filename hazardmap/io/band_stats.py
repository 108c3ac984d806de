"""GDAL ``STATISTICS_*`` band tags, accumulated block by block (the one statistics rule).

Every GeoTIFF we write carries the minimum, maximum, mean, standard deviation and valid
percentage of its valid cells (finite, not nodata), as ``gdalinfo -stats`` would report them.
:class:`BandStats` adds blocks (row strips of an in-memory layer, the dask blocks of a lazy
one) with Chan et al.'s pairwise update of count, mean and the sum of squared deviations in
float64 — numerically as stable as a two-pass computation, with block-sized temporaries only
(a whole-grid ``std`` allocated 8 B/cell at the run's peak).
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

#: Rows per strip when a whole in-memory layer is summarised.
STRIP_ROWS = 512

_scratch = threading.local()


def _deviations(n: int) -> npt.NDArray[np.float64]:
    """This thread's float64 work array of ``n`` values (issue 13, session 8: a fresh 32 MB
    array per 512-row strip of an 8192-column layer was 0.7 s of page faults in the full
    job; reused, the same subtraction and pairwise sum give the same bits)."""
    buf: npt.NDArray[np.float64] | None = getattr(_scratch, "dev", None)
    if buf is None or buf.size < n:
        buf = _scratch.dev = np.empty(n, np.float64)
    return buf[:n]


class BandStats:
    """Running statistics of the valid cells of one band."""

    def __init__(self, nodata: float | None = None) -> None:
        self.nodata = nodata
        self.cells = 0  #: every cell seen, valid or not
        self.count = 0
        self.mean = 0.0
        self.m2 = 0.0  #: sum of squared deviations from the mean
        self.lo, self.hi = math.inf, -math.inf

    def add(self, block: npt.NDArray[np.number[Any]]) -> None:
        """Add a block of cells (any shape)."""
        self.cells += block.size
        moments = _compiled_moments(block, self.nodata)
        n, mean, m2, lo, hi = moments or _numpy_moments(block, self.nodata)
        if n == 0:
            return
        total = self.count + n
        delta = mean - self.mean
        self.mean += delta * n / total
        self.m2 += m2 + delta * delta * self.count * n / total
        self.count = total
        self.lo, self.hi = min(self.lo, lo), max(self.hi, hi)

    def tags(self) -> dict[str, str]:
        """The ``STATISTICS_*`` tags (none if no cell is valid)."""
        if self.count == 0:
            return {}
        stats = {
            "STATISTICS_MINIMUM": self.lo,
            "STATISTICS_MAXIMUM": self.hi,
            "STATISTICS_MEAN": self.mean,
            "STATISTICS_STDDEV": math.sqrt(max(self.m2 / self.count, 0.0)),
            "STATISTICS_VALID_PERCENT": 100.0 * self.count / self.cells,
        }
        return {k: repr(float(v)) for k, v in stats.items()}


Moments = tuple[int, float, float, float, float]  #: count, mean, Σ dev², min, max


def _numpy_moments(block: npt.NDArray[np.number[Any]], nodata: float | None) -> Moments:
    """The moments of a block's valid cells by numpy (the reference of the compiled pass)."""
    valid = np.isfinite(block)
    if nodata is not None and not np.isnan(nodata):
        valid &= block != nodata
    # every cell valid (most strips): the cells in the same order without a copy, so
    # the same sums bit for bit (issue 13)
    values = block.ravel() if valid.all() else block[valid]
    n = int(values.size)
    if n == 0:
        return 0, 0.0, 0.0, math.inf, -math.inf
    mean = float(values.mean(dtype=np.float64))
    dev = np.subtract(values, mean, out=_deviations(n), dtype=np.float64)
    # Σ dev² as numpy's pairwise sum, not np.dot: OpenBLAS splits a dot over its threads
    # (the last digits then depend on the core count) and its idle threads spin on a
    # core after each call, through the rest of the write (session 5)
    m2 = float(np.square(dev, out=dev).sum())
    return n, mean, m2, float(values.min()), float(values.max())


#: numpy's buffer (elements) of a reduction that casts: a float32 block's float64 sum is
#: the pairwise sums of pieces of this many values, added one after another.
NUMPY_BUFFER = 8192


def _compiled_moments(block: npt.NDArray[np.number[Any]], nodata: float | None) -> Moments | None:
    """:func:`_numpy_moments` without its float64 copy and masks (issue 13, session 10: a
    quarter of the GeoTIFF writer thread's CPU in the full job), the same sums bit for bit:
    numpy's min and max, then its pairwise summation repeated in compiled loops, piece by
    piece as numpy sums. None where numpy's own sums are kept: not float32/float64, a cell
    not finite or possibly nodata, or a numpy that sums otherwise (:func:`_agrees`)."""
    if block.dtype not in (np.float32, np.float64) or block.size == 0 or not _agrees():
        return None
    flat = np.ascontiguousarray(block).reshape(-1)
    lo, hi = float(flat.min()), float(flat.max())  # NaN if a cell is NaN
    maybe_nodata = nodata is not None and lo <= nodata <= hi
    if not (math.isfinite(lo) and math.isfinite(hi)) or maybe_nodata:
        return None
    piece = NUMPY_BUFFER if flat.dtype == np.float32 else flat.size
    total = _piece_sums(flat, piece)
    mean = total / flat.size
    return int(flat.size), mean, float(_pairwise(flat, 0, flat.size, mean, True)), lo, hi


_AGREES: dict[str, bool] = {}


def _agrees() -> bool:
    """Whether the compiled sums are numpy's here, checked once on probes (a numpy that
    buffers or sums otherwise keeps its own)."""
    if "numpy" not in _AGREES:
        _AGREES["numpy"] = True  # the compiled pass, checked against numpy below
        rng = np.random.default_rng(13)
        probe = rng.standard_normal(3 * NUMPY_BUFFER + 77) * 1e3 + 5.0
        small = probe[:1000].astype(np.float32)
        cases: list[npt.NDArray[Any]] = [probe.astype(np.float32), probe, small]
        _AGREES["numpy"] = all(_compiled_moments(b, None) == _numpy_moments(b, None) for b in cases)
    return _AGREES["numpy"]


@njit(nogil=True, cache=True, inline="always")
def _term(a: Any, i: int, mean: float, squares: bool) -> float:
    v = np.float64(a[i])
    if squares:
        d = v - mean
        return d * d
    return v


@njit(nogil=True, cache=True)
def _leaf(a: Any, lo: int, n: int, mean: float, squares: bool) -> float:
    """numpy's pairwise sum of at most 128 values: 8 accumulators, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += _term(a, i, mean, squares)
        return res
    r0, r1 = _term(a, lo, mean, squares), _term(a, lo + 1, mean, squares)
    r2, r3 = _term(a, lo + 2, mean, squares), _term(a, lo + 3, mean, squares)
    r4, r5 = _term(a, lo + 4, mean, squares), _term(a, lo + 5, mean, squares)
    r6, r7 = _term(a, lo + 6, mean, squares), _term(a, lo + 7, mean, squares)
    i = lo + 8
    while i < lo + n - n % 8:
        r0, r1 = r0 + _term(a, i, mean, squares), r1 + _term(a, i + 1, mean, squares)
        r2, r3 = r2 + _term(a, i + 2, mean, squares), r3 + _term(a, i + 3, mean, squares)
        r4, r5 = r4 + _term(a, i + 4, mean, squares), r5 + _term(a, i + 5, mean, squares)
        r6, r7 = r6 + _term(a, i + 6, mean, squares), r7 + _term(a, i + 7, mean, squares)
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for k in range(i, lo + n):
        res += _term(a, k, mean, squares)
    return res


@njit(nogil=True, cache=True)
def _pairwise(a: Any, lo: int, n: int, mean: float, squares: bool) -> float:
    """numpy's pairwise sum (``loops_utils.h``: halves rounded down to a multiple of 8,
    leaves of at most 128) of ``a[lo:lo+n]`` in float64, or of its squared deviations from
    ``mean`` (``squares``). Its recursion walked with an explicit stack (numba's cache
    does not keep recursive functions)."""
    if n <= 128:
        return _leaf(a, lo, n, mean, squares)
    starts, sizes = np.empty(64, np.int64), np.empty(64, np.int64)
    lefts, has_left = np.empty(64, np.float64), np.zeros(64, np.bool_)
    top, starts[0], sizes[0] = 0, lo, n
    while True:
        m = sizes[top]
        if m > 128:  # down to the left half
            half = m // 2 - (m // 2) % 8
            starts[top + 1], sizes[top + 1], has_left[top + 1] = starts[top], half, False
            top += 1
            continue
        res = _leaf(a, starts[top], m, mean, squares)
        while True:  # up: a left half waits for its right half, a right half is added
            top -= 1
            if top < 0:
                return res
            if not has_left[top]:
                lefts[top], has_left[top] = res, True
                half = sizes[top] // 2 - (sizes[top] // 2) % 8
                starts[top + 1], sizes[top + 1] = starts[top] + half, sizes[top] - half
                has_left[top + 1] = False
                top += 1
                break
            res = lefts[top] + res


@njit(nogil=True, cache=True)
def _piece_sums(a: Any, piece: int) -> float:
    """The float64 sum of ``a`` as numpy's buffered reduction adds it: pieces of ``piece``
    values, each by its pairwise sum."""
    total = 0.0
    for p in range(0, a.size, piece):
        total += _pairwise(a, p, min(piece, a.size - p), 0.0, False)
    return total


def band_statistics(
    values: npt.NDArray[np.number[Any]], nodata: float | None = None
) -> dict[str, str]:
    """GDAL ``STATISTICS_*`` band tags of the valid cells (finite, not ``nodata``) of a
    whole band, summed in row strips of :data:`STRIP_ROWS`; none if no cell is valid."""
    stats = BandStats(nodata)
    flat = values.reshape(-1, values.shape[-1]) if values.ndim > 1 else values.reshape(1, -1)
    for r in range(0, flat.shape[0], STRIP_ROWS):
        stats.add(flat[r : r + STRIP_ROWS])
    return stats.tags()
