"""Tests for the Appendix (eqs. A1–A6): a clotted disk inside a fluid ring is stable."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hazardmap.kernels import appendix as ap


def _log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(np.log10(lo), np.log10(hi)).map(lambda e: float(10.0**e))


def _a5_literal(lam: float, tau: float, e: float, gamma: float) -> float:
    k = 8 * e * gamma / (np.pi * tau**2)
    return float((lam + k + np.sqrt(4 * lam**2 + 2 * lam * k + k**2)) / 3)


def test_torus_volume__a1_is_torus_of_ring() -> None:
    lam, r = 3.0, 1.0
    major, minor = (lam + r) / 2, (lam - r) / 2
    assert ap.torus_volume(lam, r) == pytest.approx(2 * np.pi**2 * major * minor**2)
    assert ap.torus_volume(lam, lam) == 0.0


def test_torus_volume_derivative__a2_matches_printed_form_and_finite_difference() -> None:
    lam = 2.5
    r = np.linspace(0.0, 3.0, 31)
    printed = np.pi**2 / 4 * (3 * r**2 - 2 * lam * r - lam**2)
    np.testing.assert_allclose(ap.torus_volume_derivative(lam, r), printed, rtol=1e-13, atol=1e-13)
    h = 1e-6
    fd = (ap.torus_volume(lam, r + h) - ap.torus_volume(lam, r - h)) / (2 * h)
    np.testing.assert_allclose(ap.torus_volume_derivative(lam, r), fd, rtol=1e-7, atol=1e-7)


def test_critical_radius__a5_is_root_of_a4_and_literal_formula() -> None:
    lam, tau, e, gamma = 4.0, 800.0, 1e6, 0.05
    r_star = ap.critical_radius(lam, tau, e, gamma)
    assert r_star == pytest.approx(_a5_literal(lam, tau, e, gamma), rel=1e-13)
    elastic_scale = np.pi**2 * tau**2 / (8 * e) * lam**2
    assert abs(ap.energy_derivative(r_star, lam, tau, e, gamma)) < 1e-12 * elastic_scale
    # A4 written out as printed
    a4 = np.pi**2 * tau**2 / (8 * e) * (3 * r_star**2 - 2 * lam * r_star - lam**2)
    assert a4 - 2 * np.pi * gamma * r_star == pytest.approx(0.0, abs=1e-12 * elastic_scale)


def test_critical_radius__other_root_of_a4_is_negative() -> None:
    lam, tau, e, gamma = 1.0, 500.0, 5e5, 0.1
    k = float(ap.griffith_length(tau, e, gamma))
    roots = np.roots([3.0, -2 * (lam + k), -(lam**2)])
    assert roots.min() < 0 < roots.max()
    assert roots.max() == pytest.approx(float(ap.critical_radius(lam, tau, e, gamma)), rel=1e-12)


def test_critical_radius_lower_bound__a6_equals_lambda() -> None:
    lam = np.array([0.0, 0.5, 7.0, 1e4])
    np.testing.assert_allclose(ap.critical_radius_lower_bound(lam), lam, rtol=1e-15)
    # K → 0 (γ = 0) reaches the bound
    assert ap.critical_radius(3.0, 100.0, 1e6, 0.0) == pytest.approx(3.0, rel=1e-15)


def test_lower_half_storage__doubles_griffith_length_and_raises_r_star() -> None:
    args = (2.0, 300.0, 2e6, 0.02)
    k_full = ap.griffith_length(*args[1:])
    k_half = ap.griffith_length(*args[1:], storage="lower_half")
    assert k_half == pytest.approx(2 * k_full)
    assert ap.critical_radius(*args, storage="lower_half") > ap.critical_radius(*args)
    with pytest.raises(ValueError, match="storage must be one of"):
        ap.griffith_length(*args[1:], storage="upper_half")  # type: ignore[arg-type]


def test_ring_is_stable__false_beyond_r_star() -> None:
    lam, tau, e, gamma = 1.0, 1e3, 1e6, 0.01
    r_star = float(ap.critical_radius(lam, tau, e, gamma))
    stable = ap.ring_is_stable(np.array([0.0, lam, r_star, 1.01 * r_star]), lam, tau, e, gamma)
    np.testing.assert_array_equal(stable, [True, True, True, False])


@settings(max_examples=300, deadline=None)
@given(
    lam=_log_uniform(1e-3, 1e4),  # collapsed-zone radius Λ (m)
    e=_log_uniform(1e3, 1e10),  # elastic modulus E (Pa)
    gamma=_log_uniform(1e-6, 1e3),  # surface energy γ (J/m²)
    tau=_log_uniform(1e-1, 1e6),  # shear stress τ (Pa)
    u=st.floats(0.0, 1.0),  # r/Λ
    storage=st.sampled_from(["full_torus", "lower_half"]),
)
def test_ring_never_unstable_inside_collapsed_zone(
    lam: float, e: float, gamma: float, tau: float, u: float, storage: ap.EnergyStorage
) -> None:
    r_star = ap.critical_radius(lam, tau, e, gamma, storage)
    assert r_star >= lam
    assert r_star >= ap.critical_radius_lower_bound(lam) * (1 - 1e-15)
    r = min(u * lam, lam)
    assert ap.ring_is_stable(r, lam, tau, e, gamma, storage)
    if r < lam:
        assert ap.energy_derivative(r, lam, tau, e, gamma, storage) < 0
