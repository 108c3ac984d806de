"""Summary statistics of a scenario's depth (hazardmap.mapping.coords)."""

from __future__ import annotations

import numpy as np

from hazardmap.mapping.coords import _mean_max, finite_sum_count_max


def _copying(part: np.ndarray) -> tuple[float, int, float]:
    values = part[np.isfinite(part)]
    if not values.size:
        return 0.0, 0, -np.inf
    return float(values.sum(dtype=np.float64)), int(values.size), float(values.max())


def test_finite_sum_count_max__same_bits_as_summing_the_finite_values_out() -> None:
    rng = np.random.default_rng(7)
    part = (rng.random((512, 1237)) * 3.7).astype(np.float32)
    assert finite_sum_count_max(part) == _copying(part)  # no NaN: summed in place
    part[3, 5:9] = np.nan
    part[400, 0] = np.inf
    assert finite_sum_count_max(part) == _copying(part)
    part[:] = np.nan
    assert finite_sum_count_max(part) == (0.0, 0, -np.inf)


def test_mean_max__over_strips_with_and_without_nodata() -> None:
    grid = np.full((1100, 30), 0.25, np.float32)
    grid[600:, :] = np.nan
    grid[10, 3] = 2.0
    mean, peak = _mean_max(grid)
    assert peak == 2.0
    assert mean == (0.25 * (600 * 30 - 1) + 2.0) / (600 * 30)
    assert all(np.isnan(_mean_max(np.full((3, 3), np.nan, np.float32))))
