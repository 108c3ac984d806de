"""Summary statistics of a scenario's depth (hazardmap.mapping.coords)."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest

from hazardmap.mapping.coords import DepthSums, finite_sum_count_max


def _mean_max(grid: np.ndarray) -> tuple[float, float]:
    """The reference: finite sums of 512-row strips added in order (as before DepthSums)."""
    total, count, peak = 0.0, 0, -np.inf
    for r in range(0, grid.shape[0], 512):
        t, n, m = finite_sum_count_max(grid[r : r + 512])
        total, count, peak = total + t, count + n, max(peak, m)
    return (total / count, peak) if count else (float("nan"), float("nan"))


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
    sums = DepthSums()
    grid = np.full((1100, 30), 0.25, np.float32)
    grid[600:, :] = np.nan
    grid[10, 3] = 2.0
    sums.add(grid)
    mean, peak = sums.mean_max
    assert peak == 2.0
    assert mean == (0.25 * (600 * 30 - 1) + 2.0) / (600 * 30)
    assert (mean, peak) == _mean_max(grid)
    empty = DepthSums()
    empty.add(np.full((3, 3), np.nan, np.float32))
    assert all(np.isnan(empty.mean_max))


@pytest.mark.parametrize("depth", [0.45, 0.1, 1.7, 3, 0.0])
def test_depth_sums__a_uniform_depth_as_its_layer_summed(depth: float) -> None:
    """A uniform depth's shortcut gives the numbers of summing its float32 layer."""
    grid = np.full((1300, 41), np.float32(depth), np.float32)
    grid[:700] = np.nan  # the first strips hold no cell
    grid[900, :5] = np.nan
    sums = DepthSums.of(depth)
    assert sums.uniform == float(depth)
    sums.add(grid)
    assert sums.mean_max == _mean_max(grid)
    empty = DepthSums.of(depth)
    empty.add(np.full((3, 3), np.nan, np.float32))
    assert all(np.isnan(empty.mean_max))


def test_depth_sums__arrays_and_flags_are_not_uniform() -> None:
    assert DepthSums.of(np.zeros((2, 2))).uniform is None
    assert DepthSums.of(None).uniform is None
    assert DepthSums.of(True).uniform is None
    assert DepthSums.of(0.5, wind=object()).uniform is None  # wind-loaded: not uniform


def test_depth_sums__parts_add_up_as_the_whole() -> None:
    rng = np.random.default_rng(8)
    grid = (rng.random((1100, 37)) * 2.0).astype(np.float32)
    grid[rng.random(grid.shape) < 0.2] = np.nan
    sums = DepthSums()
    sums.add(grid[:512])
    sums.add(grid[512:])
    assert sums.mean_max == _mean_max(grid)


@pytest.mark.parametrize("n_scenarios", [1, 3])
def test_map_hazard__result_freed_when_dropped(n_scenarios: int) -> None:
    """No reference cycle holds map_hazard's layers: dropping the result frees them at once
    (with the cycle collector off), not at Python's next collection."""
    from hazardmap.mapping import map_hazard
    from hazardmap.synthetic import synthetic_dem

    dem = synthetic_dem("cone", (64, 48))
    gc.collect()
    gc.disable()
    try:
        ds = map_hazard(dem, {f"s{i}": 0.4 + 0.2 * i for i in range(n_scenarios)})
        assert "crs_wkt" in ds["spatial_ref"].attrs  # georeferenced (not via ds.rio here:
        # the caller's own use of the accessor caches it on ds, a cycle of its making)
        layers = {n: weakref.ref(v.values) for n, v in ds.data_vars.items() if n != "elevation"}
        assert len(layers) >= 9
        del ds
        alive = [n for n, ref in layers.items() if ref() is not None]
    finally:
        gc.enable()
    assert alive == []
