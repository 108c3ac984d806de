"""Zone statistics of the GeoPackage zones: the same numbers as scipy.ndimage's."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from hazardmap.io.vector import FOUR_CONNECTED, _label_extremes


def test_label_extremes__equal_ndimage_minimum_maximum_also_without_finite_values() -> None:
    """Issue 13: per-label min/max by ufunc.at over the zone cells, not ndimage's sort of
    the whole grid; a label with no finite value gets 0, as ndimage gives it."""
    rng = np.random.default_rng(7)
    labels, n = ndimage.label(rng.random((120, 90)) < 0.35, structure=FOUR_CONNECTED)
    values = rng.normal(1500.0, 300.0, labels.shape)
    values[rng.random(labels.shape) < 0.3] = np.nan
    values[labels == 1] = np.nan  # a zone without one finite value
    lo, hi = _label_extremes(values, labels.astype(np.int32), n)
    masked = np.where(np.isfinite(values), labels, 0)
    index = np.arange(1, n + 1)
    want_lo = np.asarray(ndimage.minimum(values, masked, index), dtype=np.float64)
    want_hi = np.asarray(ndimage.maximum(values, masked, index), dtype=np.float64)
    assert n > 100 and lo[0] == hi[0] == 0.0
    assert np.array_equal(lo, want_lo) and np.array_equal(hi, want_hi)
    assert lo.dtype == hi.dtype == np.float64


def test_label_extremes__no_zone() -> None:
    lo, hi = _label_extremes(np.ones((4, 4)), np.zeros((4, 4), np.int32), 0)
    assert lo.size == hi.size == 0
