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
        valid = np.isfinite(block)
        if self.nodata is not None and not np.isnan(self.nodata):
            valid &= block != self.nodata
        # every cell valid (most strips): the cells in the same order without a copy, so
        # the same sums bit for bit (issue 13)
        values = block.ravel() if valid.all() else block[valid]
        n = int(values.size)
        if n == 0:
            return
        mean = float(values.mean(dtype=np.float64))
        dev = np.subtract(values, mean, out=_deviations(n), dtype=np.float64)
        # Σ dev² as numpy's pairwise sum, not np.dot: OpenBLAS splits a dot over its threads
        # (the last digits then depend on the core count) and its idle threads spin on a
        # core after each call, through the rest of the write (session 5)
        m2 = float(np.square(dev, out=dev).sum())
        total = self.count + n
        delta = mean - self.mean
        self.mean += delta * n / total
        self.m2 += m2 + delta * delta * self.count * n / total
        self.count = total
        self.lo, self.hi = min(self.lo, float(values.min())), max(self.hi, float(values.max()))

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
