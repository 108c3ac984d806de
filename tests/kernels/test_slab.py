"""Tests for the slab quantities of paper §3 (eq. 12, critical depth and slope window)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from hazardmap.kernels import slab

RHO, TAU_STAR = 300.0, 480.0  # paper §3.3 / Fig. 3


def _tau_eq13(depth_m: npt.ArrayLike, slope_deg: npt.ArrayLike) -> npt.NDArray[np.float64]:
    a = np.radians(slope_deg)
    return np.asarray(RHO * slab.G_M_S2 * np.asarray(depth_m) * np.cos(a) * np.sin(a))


def test_paper_calibration__30cm_slab_at_33deg_gives_481pa() -> None:
    # §3.3: τ* ≈ 480 Pa from τ = ρ g h sin α with h ≈ 0.30 m, α ≈ 33°.
    tau = RHO * slab.G_M_S2 * 0.30 * np.sin(np.radians(33.0))
    assert tau == pytest.approx(481.0, abs=0.5)


def test_critical_depth__45deg_is_paper_33cm() -> None:
    assert slab.critical_depth(45.0, TAU_STAR, RHO) == pytest.approx(0.326, abs=1e-3)


def test_critical_depth__inverts_eq13() -> None:
    alpha = np.linspace(1.0, 89.0, 89)
    h = slab.critical_depth(alpha, TAU_STAR, RHO)
    np.testing.assert_allclose(_tau_eq13(h, alpha), TAU_STAR, rtol=1e-12)
    np.testing.assert_allclose(h, h[::-1], rtol=1e-12)  # symmetric about 45°
    assert np.argmin(h) == 44


def test_critical_depth__infinite_at_0_and_90_nan_for_nan() -> None:
    h = slab.critical_depth(np.array([0.0, 90.0, -5.0, 95.0, np.nan, 30.0]), TAU_STAR, RHO)
    assert np.all(np.isposinf(h[:4]))
    assert np.isnan(h[4]) and np.isfinite(h[5])


def test_critical_depth__broadcasts_tau_star_array() -> None:
    tau = np.array([[240.0], [480.0]])
    h = slab.critical_depth(np.array([30.0, 45.0, 60.0]), tau, RHO)
    assert h.shape == (2, 3)
    np.testing.assert_allclose(h[1], 2 * h[0], rtol=1e-14)


def test_slope_window__40cm_is_paper_27_3_to_62_7() -> None:
    lo, hi = slab.slope_window(0.40, TAU_STAR, RHO)
    assert float(lo) == pytest.approx(27.3, abs=0.05)
    assert float(hi) == pytest.approx(62.7, abs=0.05)


def test_slope_window__integer_degrees_28_to_62_inside() -> None:
    lo, hi = (float(v) for v in slab.slope_window(0.40, TAU_STAR, RHO))
    deg = np.arange(0, 91)
    inside = (deg >= lo) & (deg <= hi)
    np.testing.assert_array_equal(deg[inside], np.arange(28, 63))
    # the same set from eq. 13 directly
    np.testing.assert_array_equal(deg[_tau_eq13(0.40, deg) >= TAU_STAR], np.arange(28, 63))


def test_slope_window__edges_reach_tau_star() -> None:
    depth = np.array([0.33, 0.4, 1.0, 3.0])
    lo, hi = slab.slope_window(depth, TAU_STAR, RHO)
    np.testing.assert_allclose(_tau_eq13(depth, lo), TAU_STAR, rtol=1e-9)
    np.testing.assert_allclose(_tau_eq13(depth, hi), TAU_STAR, rtol=1e-9)
    np.testing.assert_allclose(lo + hi, 90.0, rtol=1e-14)
    assert np.all(np.diff(lo) < 0)  # deeper slabs release on a wider range


def test_slope_window__empty_below_critical_depth_and_for_bad_depth() -> None:
    lo, hi = slab.slope_window(np.array([0.30, 0.0, -1.0, np.nan]), TAU_STAR, RHO)
    assert np.isnan(lo).all() and np.isnan(hi).all()


def test_collapse_driving_force__eq12_slope_independent() -> None:
    w = 0.02
    f = slab.collapse_driving_force(RHO, 0.4, w)
    assert f == pytest.approx(RHO * 9.81 * 0.4 * w)
    for alpha in np.radians([0.0, 20.0, 45.0, 70.0]):
        h, w_vert = 0.4 * np.cos(alpha), w / np.cos(alpha)  # ρ g h w_∥ of eq. 12
        assert RHO * slab.G_M_S2 * h * w_vert == pytest.approx(float(f), rel=1e-12)
