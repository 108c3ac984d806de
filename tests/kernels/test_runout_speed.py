"""Issue 16, session 3: the faster runout — closed-form Holmgren weights, threads that do not
change the layers, and the dominance skip of release cells (hazardmap.kernels.runout)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from hazardmap.kernels.runout import RunoutResult, runout
from hazardmap.kernels.runout_core import half_angle_tan
from hazardmap.kernels.runout_parallel import chunk_ids

CELL_M = 10.0
F64 = npt.NDArray[np.float64]


def bowl_slope() -> tuple[F64, npt.NDArray[np.int32]]:
    """A 35° slope falling south onto a floor, curved across (flow converges and spreads),
    three release zones of 4 x 6 cells stacked down the slope (dominance can act)."""
    ny, nx = 90, 51
    r = np.arange(ny, dtype=np.float64)[:, None] * np.ones((1, nx))
    z = np.where(r < 30, (30 - r) * CELL_M * math.tan(math.radians(35.0)), 0.0) + 100.0
    z += 0.03 * (np.arange(nx)[None, :] - 25.0) ** 2
    rel = np.zeros(z.shape, dtype=np.int32)
    rel[3:9, 10:16] = 1
    rel[4:12, 30:34] = 2
    rel[14:20, 22:26] = 3
    return z, rel


FIELDS = (
    "reach",
    "z_delta_m",
    "travel_angle_deg",
    "sl_travel_angle_deg",
    "travel_length_m",
    "cell_count",
    "flux",
    "release_zone",
    "routed",
)


def assert_bit_identical(a: RunoutResult, b: RunoutResult) -> None:
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_allclose(a.routing_flux_sum, b.routing_flux_sum, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a.deposited_flux_sum, b.deposited_flux_sum, rtol=1e-12, atol=1e-15)


def test_half_angle_tan__equals_com4flowpys_atan_tan() -> None:
    s = np.concatenate([np.linspace(-50, 50, 2001), [-1e3, -1e-9, 0.0, 1e-9, 1e3]])
    ref = np.tan((np.arctan(s) + 0.5 * np.pi) / 2.0)
    got = np.array([half_angle_tan(float(v)) for v in s])
    np.testing.assert_allclose(got, ref, rtol=1e-12)
    assert half_angle_tan(0.0) == 1.0


@pytest.mark.parametrize("dominance", [0.0, 0.3])
def test_threads__layers_bit_identical_for_any_thread_count(dominance: float) -> None:
    z, rel = bowl_slope()
    one = runout(z, rel, CELL_M, dominance_flux=dominance)
    for n in (2, 3):
        assert_bit_identical(one, runout(z, rel, CELL_M, n_threads=n, dominance_flux=dominance))


def test_chunk_ids__whole_zones_balanced_or_interleaved() -> None:
    zones = np.array([5, 5, 5, 5, 2, 2, 7, 5, 2], dtype=np.int64)
    by_zone = chunk_ids(zones, 2, by_zone=True)
    for z in (2, 5, 7):
        assert len(set(by_zone[zones == z].tolist())) == 1  # a zone stays in one chunk
    assert by_zone[zones == 5][0] != by_zone[zones == 2][0]  # the largest two split
    np.testing.assert_array_equal(chunk_ids(zones, 3, by_zone=False), np.arange(9) % 3)


def test_dominance__subset_of_full_routing_and_off_is_exact() -> None:
    z, rel = bowl_slope()
    full = runout(z, rel, CELL_M)
    assert_bit_identical(full, runout(z, rel, CELL_M, dominance_flux=0.0))
    assert full.routed.sum() == (rel > 0).sum()  # every release cell routed
    skip = runout(z, rel, CELL_M, dominance_flux=0.3)
    n_skip = int((rel > 0).sum() - skip.routed.sum())
    assert 0 < n_skip < (rel > 0).sum()
    # fewer, otherwise identical paths: reach and z_delta can only shrink
    assert not (skip.reach & ~full.reach).any()
    both = skip.reach
    assert (skip.z_delta_m[both] <= full.z_delta_m[both]).all()
    # each zone keeps its highest cell (nothing above it can dominate it)
    for k in (1, 2, 3):
        rows, cols = np.nonzero(rel == k)
        top = np.argmax(z[rows, cols])
        assert skip.routed[rows[top], cols[top]]
    # the stricter the limit, the fewer cells are skipped
    strict = runout(z, rel, CELL_M, dominance_flux=0.9)
    assert strict.routed.sum() >= skip.routed.sum()
    iou = (skip.reach & full.reach).sum() / full.reach.sum()
    assert iou > 0.9


def test_dominance__bad_limit_refused() -> None:
    z, rel = bowl_slope()
    with pytest.raises(ValueError, match="dominance_flux"):
        runout(z, rel, CELL_M, dominance_flux=1.5)
