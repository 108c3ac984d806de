"""Tests of the mass-conserving snow redistribution (hazardmap.kernels.wind_redistribution)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hazardmap.kernels import wind_redistribution as kwr
from hazardmap.kernels.wind_exposure import upwind_slope_sx
from hazardmap.kernels.wind_redistribution import redistribute_depth
from tests.kernels.terrain_cases import hills

F64 = npt.NDArray[np.float64]


# --------------------------------------------------------------------------- redistribution


def relative_volume_error(before: F64, after: F64, area: F64 | float = 1.0) -> float:
    """|Σ h_w A − Σ h A| / Σ h A over valid cells, in float64."""
    a = np.broadcast_to(np.asarray(area, dtype=np.float64), before.shape)
    ok = np.isfinite(before)
    v0 = float(np.sum(before[ok].astype(np.float64) * a[ok]))
    v1 = float(np.sum(after[ok].astype(np.float64) * a[ok]))
    return abs(v1 - v0) / v0 if v0 > 0 else abs(v1 - v0)


@st.composite
def wind_cases(draw: st.DrawFn) -> dict[str, object]:
    ny = draw(st.integers(2, 40))
    nx = draw(st.integers(2, 40))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    z = hills(ny, nx, seed, n_hills=draw(st.integers(0, 5))) + rng.normal(0, 2, (ny, nx))
    z[rng.random((ny, nx)) < draw(st.floats(0, 0.3))] = np.nan
    depth = rng.uniform(0, 3, (ny, nx)) * (rng.random((ny, nx)) > 0.2)
    depth[rng.random((ny, nx)) < draw(st.floats(0, 0.3))] = np.nan
    return {
        "z": z,
        "depth": depth.astype(draw(st.sampled_from([np.float32, np.float64]))),
        "from_deg": draw(st.floats(0, 360)),
        "strength": draw(st.floats(0, 10)),
        "max_factor": draw(st.none() | st.floats(1, 5)),
        "max_depth_m": draw(st.none() | st.floats(0, 4)),
        "area": rng.uniform(20, 30, ny) if draw(st.booleans()) else 25.0,
        "labels": rng.integers(0, 3, (ny, nx)) if draw(st.booleans()) else None,
    }


@settings(max_examples=80, deadline=None)
@given(case=wind_cases())
def test_redistribute__volume_conserved_and_nonnegative(case: dict[str, object]) -> None:
    z = case["z"]
    depth = case["depth"]
    assert isinstance(z, np.ndarray) and isinstance(depth, np.ndarray)
    sx = upwind_slope_sx(z, 5.0, 5.0, float(case["from_deg"]))  # type: ignore[arg-type]
    area = case["area"]
    labels = case["labels"]
    out = redistribute_depth(
        depth,
        sx,
        float(case["strength"]),  # type: ignore[arg-type]
        max_factor=case["max_factor"],  # type: ignore[arg-type]
        max_depth_m=case["max_depth_m"],  # type: ignore[arg-type]
        cell_area_m2=area,  # type: ignore[arg-type]
        labels=labels,  # type: ignore[arg-type]
    )
    assert out.dtype == depth.dtype
    np.testing.assert_array_equal(np.isnan(out), np.isnan(depth))
    ok = np.isfinite(depth)
    assert np.all(out[ok] >= 0)
    cell_area = np.broadcast_to(
        np.asarray(area)[:, None] if np.ndim(area) == 1 else np.asarray(area), depth.shape
    )
    if labels is None:
        assert relative_volume_error(depth, out, cell_area) < 1e-6
    else:
        assert isinstance(labels, np.ndarray)
        for value in np.unique(labels):
            part = labels == value
            d_part, o_part = np.where(part, depth, np.nan), np.where(part, out, np.nan)
            assert relative_volume_error(d_part, o_part, cell_area) < 1e-6
    sx_ok = np.nan_to_num(sx, nan=0.0)
    assert np.all(out[ok & (sx_ok > 0)] >= depth[ok & (sx_ok > 0)])
    assert np.all(out[ok & (sx_ok < 0)] <= depth[ok & (sx_ok < 0)])
    np.testing.assert_array_equal(out[ok & (sx_ok == 0)], depth[ok & (sx_ok == 0)])


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(1, 60),
    cap_m=st.floats(0.0, 3.0),
    strength=st.floats(0.1, 5.0),
)
def test_redistribute__capped_deposit_is_one_water_level(
    seed: int, n: int, cap_m: float, strength: float
) -> None:
    """Water-filling: every receiving cell below the cap gains λ·tan Sx with one λ, and every
    cell at the cap would have gained at least as much without it."""
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.0, 2.0, (1, n))
    sx = rng.uniform(-40.0, 40.0, (1, n))
    out = redistribute_depth(depth, sx, strength, max_depth_m=cap_m)
    assert relative_volume_error(depth, out) < 1e-9
    recv = sx[0] > 0
    gain = out[0, recv] - depth[0, recv]
    tan_sx = np.tan(np.radians(sx[0, recv]))
    room = np.maximum(cap_m - depth[0, recv], 0.0)
    assert np.all(gain <= room + 1e-12)
    open_cells = gain < room - 1e-12
    if np.any(open_cells) and np.any(gain > 0):
        levels = gain[open_cells] / tan_sx[open_cells]
        np.testing.assert_allclose(levels, levels[0], rtol=1e-9, atol=1e-12)
        full = ~open_cells
        assert np.all(levels[0] * tan_sx[full] >= room[full] - 1e-9)


def simple_case() -> tuple[F64, F64]:
    """Depth 1 m; two exposed cells (Sx −20°, −40°), three sheltered (10°, 20°, 30°)."""
    sx = np.array([[-20.0, -40.0, 0.0, 10.0, 20.0, 30.0, np.nan]])
    return np.ones_like(sx), sx


def test_redistribute__scour_and_deposition_follow_the_scheme() -> None:
    depth, sx = simple_case()
    out = redistribute_depth(depth, sx, strength=1.0)
    t = np.tan(np.radians(sx[0, :6]))
    scour = np.minimum(1.0, -t[:2])
    np.testing.assert_allclose(out[0, :2], 1.0 - scour, rtol=1e-12)
    lam = scour.sum() / t[3:].sum()
    np.testing.assert_allclose(out[0, 3:6], 1.0 + lam * t[3:], rtol=1e-12)
    assert out[0, 2] == 1.0 and out[0, 6] == 1.0  # Sx = 0 and NaN Sx: unchanged
    assert relative_volume_error(depth, out) < 1e-12


def test_redistribute__depth_cap_redistributes_excess() -> None:
    depth, sx = simple_case()
    free = redistribute_depth(depth, sx, strength=1.0)
    assert free[0, 5] > 1.6  # without a cap the most sheltered cell gets the most
    out = redistribute_depth(depth, sx, strength=1.0, max_depth_m=1.6)
    assert np.all(out <= 1.6 + 1e-12)
    assert out[0, 5] == pytest.approx(1.6)
    assert out[0, 3] > free[0, 3]  # the excess went to the less sheltered cells
    assert relative_volume_error(depth, out) < 1e-12


def test_redistribute__all_receivers_full_scales_the_scour() -> None:
    depth, sx = simple_case()
    out = redistribute_depth(depth, sx, strength=1.0, max_factor=1.1)
    np.testing.assert_allclose(out[0, 3:6], 1.1, rtol=1e-12)
    removed = 2.0 - out[0, :2].sum()
    assert removed == pytest.approx(0.3, rel=1e-12)
    free = redistribute_depth(depth, sx, strength=1.0)
    ratio = (1.0 - out[0, :2]) / (1.0 - free[0, :2])
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)  # both scaled alike
    assert relative_volume_error(depth, out) < 1e-12


def test_redistribute__nothing_sheltered_leaves_depth_unchanged() -> None:
    depth = np.full((1, 3), 0.8)
    sx = np.array([[-10.0, -5.0, 0.0]])
    np.testing.assert_array_equal(redistribute_depth(depth, sx), depth)


def test_redistribute__labels_keep_each_region_budget() -> None:
    depth = np.ones((1, 4))
    sx = np.array([[-30.0, 20.0, 10.0, 0.0]])
    labels = np.array([[1, 1, 2, 2]])
    out = redistribute_depth(depth, sx, labels=labels)
    assert out[0, :2].sum() == pytest.approx(2.0, rel=1e-12)
    np.testing.assert_array_equal(out[0, 2:], 1.0)  # region 2 has no scour to deposit
    whole = redistribute_depth(depth, sx)
    assert whole[0, 2] > 1.0


def test_redistribute__cell_area_conserves_true_volume() -> None:
    depth, sx = simple_case()
    area = np.array([[1.0, 1.0, 1.0, 1.0, 1.0, 4.0, 1.0]])
    out = redistribute_depth(depth, sx, cell_area_m2=area)
    assert relative_volume_error(depth, out, area) < 1e-12
    assert relative_volume_error(depth, out) > 1e-3  # the unweighted sum is not conserved


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"strength": -1.0}, "strength"),
        ({"max_factor": 0.5}, "max_factor"),
        ({"max_depth_m": -1.0}, "max_depth_m"),
        ({"cell_area_m2": np.ones(5)}, "cell_area_m2"),
        ({"cell_area_m2": 0.0}, "cell_area_m2"),
        ({"labels": np.ones((1, 7))}, "labels"),
    ],
)
def test_redistribute__bad_arguments_are_refused(kwargs: dict[str, object], match: str) -> None:
    depth, sx = simple_case()
    with pytest.raises(ValueError, match=match):
        redistribute_depth(depth, sx, **kwargs)  # type: ignore[arg-type]


def test_redistribute__negative_depth_is_refused() -> None:
    with pytest.raises(ValueError, match="depth_m"):
        redistribute_depth(np.array([[-0.1, 1.0]]), np.zeros((1, 2)))


def test_redistribute_depth__a_fully_scoured_cell_keeps_exactly_nothing() -> None:
    """Without a cap all of the scoured volume is placed: placed / scoured is 1 up to the
    rounding of the sums, which may fall below 1 (by machine); a cell losing all of its
    snow is then 0, not 1e-16 m (as in the blockwise form)."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        depth = rng.uniform(0.1, 1.5, (40, 40))
        sx = rng.uniform(-60.0, 40.0, (40, 40))
        area = rng.uniform(20.0, 30.0, 40)
        hw = kwr.redistribute_depth(depth, sx, 2.0, cell_area_m2=area)
        full = 2.0 * np.tan(np.radians(-sx)) >= 1.0
        assert full.any()
        assert np.all(hw[full] == 0.0)
        blocks = kwr.apply_redistribution(depth, sx, 2.0, 0.0, True)
        assert np.all(blocks[full] == 0.0)
