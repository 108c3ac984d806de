"""Tests for the weak-layer kinetics of paper §2 (eqs. 1–11) and the fold / fixed points."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from hazardmap.kernels import weak_layer as wl

# A kinetic parameter set (η0 Pa·s, A, B 1/s²) used where the absolute scale is irrelevant.
ETA0, A, B = 10.0, 0.3, 2.0e3


def _sigma_zero_from_psi(n: np.ndarray) -> np.ndarray:
    """Σ with ψ(N; Σ) = 0 using only ψ (ψ is affine in Σ), independent of fixed_point_sigma."""
    p0 = wl.psi(n, 0.0)
    return p0 / (p0 - wl.psi(n, 1.0))


def _brent_roots(s: float) -> tuple[float, float]:
    nc = wl.sigma_star().nc_star
    n_a = brentq(wl.psi, 1e-300, nc, args=(s,), xtol=1e-300, rtol=1e-14)
    n_r = brentq(wl.psi, nc, 0.5 - 1e-15, args=(s,), xtol=1e-15, rtol=1e-14)
    return n_a, n_r


# --- eqs. 1, 2, 7 --------------------------------------------------------------------------


def test_einstein_factor__dilute_limit_and_closed_form() -> None:
    assert wl.einstein_factor(0.0) == 1.0
    n = np.array([0.05, 0.1, 0.3])
    np.testing.assert_allclose(wl.einstein_factor(n), (1 + n / 2) / (1 - 2 * n), rtol=1e-15)
    np.testing.assert_allclose(wl.einstein_viscosity(n, 12.5), 12.5 * wl.einstein_factor(n))
    # Dilute Einstein slope: f ≈ 1 + 2.5 N_C.
    assert wl.einstein_factor(1e-6) == pytest.approx(1 + 2.5e-6, rel=1e-10)


def test_interface_and_liquid_fractions__sum_to_one_eq1() -> None:
    n = np.linspace(0.0, 0.1, 11)
    ni = wl.interface_fraction(n)
    np.testing.assert_allclose(ni, 4 * n ** (2 / 3), rtol=1e-14, atol=1e-300)
    np.testing.assert_allclose(wl.liquid_fraction(n) + n + ni, 1.0, rtol=1e-14)
    # eq. 2 exhausts the grains near N_C ≈ 0.104 (documented inconsistency of the paper).
    assert wl.liquid_fraction(0.10) > 0 > wl.liquid_fraction(0.11)


# --- eq. 10 and its derivative --------------------------------------------------------------


def test_psi__matches_eq10_written_out() -> None:
    n, s = 0.12, 9.0
    f = (1 + n / 2) / (1 - 2 * n)
    expected = n ** (2 / 3) * (2 * f - s / f) + (1 - n) / 2 * f
    assert wl.psi(n, s) == pytest.approx(expected, rel=1e-14)


def test_psi__factorises_with_fixed_point_sigma() -> None:
    n = np.linspace(0.01, 0.45, 50)[:, None]
    s = np.array([0.5, 7.0, 40.0])[None, :]
    factor = n ** (2 / 3) / wl.einstein_factor(n)
    np.testing.assert_allclose(
        wl.psi(n, s), factor * (wl.fixed_point_sigma(n) - s), rtol=1e-12, atol=1e-13
    )


def test_dpsi_dnc__matches_central_difference() -> None:
    n = np.linspace(0.005, 0.45, 40)
    h = 1e-6
    for s in (1.0, 6.85, 15.0, 300.0):
        fd = (wl.psi(n + h, s) - wl.psi(n - h, s)) / (2 * h)
        np.testing.assert_allclose(wl.dpsi_dnc(n, s), fd, rtol=1e-6, atol=1e-6)


def test_psi__positive_everywhere_below_sigma_star() -> None:
    n = np.linspace(1e-6, wl.N_P, 20001)
    fold = wl.sigma_star()
    assert np.all(wl.psi(n, 1.0) > 0)
    assert np.all(wl.psi(n, fold.sigma_star * (1 - 1e-6)) > 0)
    assert np.min(wl.psi(n, 15.0)) < 0


# --- eqs. 4, 8, 9, 11 ------------------------------------------------------------------------


def test_cluster_rate_stress__equals_eq9_scaling_of_psi() -> None:
    n = np.linspace(0.0, 0.3, 31)
    tau = np.array([50.0, 480.0, 2000.0])[:, None]
    rate = wl.cluster_rate_stress(n, tau, ETA0, A, B)
    expected = B * ETA0 / tau * wl.psi(n, wl.sigma(tau, ETA0, A, B))
    np.testing.assert_allclose(rate, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


def test_cluster_rate_strain__at_gamma_dot_tau_over_eta_equals_eq8() -> None:
    n = np.linspace(0.0, 0.3, 31)
    tau = 700.0
    gamma_dot = tau / wl.einstein_viscosity(n, ETA0)  # eqs. 6–7
    np.testing.assert_allclose(
        wl.cluster_rate_strain(n, gamma_dot, A, B),
        wl.cluster_rate_stress(n, tau, ETA0, A, B),
        rtol=1e-12,
    )


def test_cluster_rate_stress__differs_from_printed_eq8_bracket() -> None:
    """The consistent form (2N_C^(2/3)) is implemented, not the misprinted 2N_C."""
    n, tau = 0.1, 480.0
    f = wl.einstein_factor(n)
    printed = -4 * A * tau / ETA0 * n ** (2 / 3) / f + B * ETA0 / tau * f * ((1 - n) / 2 + 2 * n)
    assert abs(wl.cluster_rate_stress(n, tau, ETA0, A, B) - printed) > 1e-3 * abs(printed)


def test_sigma__eq11() -> None:
    assert wl.sigma(3.0, 2.0, 0.5, 4.0) == pytest.approx(4 * (0.5 / 4.0) * (3.0 / 2.0) ** 2)


# --- fold ------------------------------------------------------------------------------------


def test_sigma_star__satisfies_fold_conditions() -> None:
    fold = wl.sigma_star()
    assert abs(wl.psi(fold.nc_star, fold.sigma_star)) < 1e-6
    assert abs(wl.dpsi_dnc(fold.nc_star, fold.sigma_star)) < 1e-6
    assert 0 < fold.nc_star < wl.N_P


def test_sigma_star__matches_dense_grid_minimum_refined() -> None:
    grid = np.linspace(1e-3, wl.N_P, 200_001)
    s0 = _sigma_zero_from_psi(grid)
    k = int(np.argmin(s0))
    res = minimize_scalar(
        lambda x: float(_sigma_zero_from_psi(np.array(x))),
        bounds=(grid[k - 1], grid[k + 1]),
        method="bounded",
        options={"xatol": 1e-12},
    )
    fold = wl.sigma_star()
    assert abs(fold.sigma_star - res.fun) < 1e-6
    assert abs(fold.nc_star - res.x) < 1e-6


def test_sigma_star__compared_with_paper_7_04() -> None:
    """Eq. 10 gives Σ* ≈ 6.854, 2.64 % below the printed 7.04; N_C* ≈ 0.0747 ≈ 0.07."""
    fold = wl.sigma_star()
    rel = fold.sigma_star / wl.PAPER_SIGMA_STAR - 1
    assert -0.027 < rel < -0.026
    assert round(fold.nc_star, 2) == wl.PAPER_NC_STAR
    assert wl.sigma_star() is fold  # cached


# --- fixed points ----------------------------------------------------------------------------


def test_fixed_points__sigma_15_matches_printed_digits() -> None:
    n_a, n_r = wl.fixed_points(15.0)
    assert round(float(n_a), 4) == 0.0080
    assert round(float(n_r), 4) == 0.2508


def test_fixed_points__match_brentq_from_fold_to_1e4() -> None:
    s_star = wl.sigma_star().sigma_star
    sig = np.concatenate(
        [
            s_star * (1 + np.logspace(-14, -2, 40)),
            np.linspace(s_star + 0.01, 40.0, 60),
            np.logspace(np.log10(40.0), 4, 60),
            [1e6, 1e12],
        ]
    )
    n_a, n_r = wl.fixed_points(sig)
    ref = np.array([_brent_roots(s) for s in sig])
    np.testing.assert_allclose(n_a, ref[:, 0], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(n_r, ref[:, 1], rtol=0, atol=1e-8)
    assert np.max(np.abs(n_a - ref[:, 0])) < 1e-6
    assert np.max(np.abs(n_r - ref[:, 1])) < 1e-6


def test_fixed_points__are_roots_of_psi_with_attractor_and_repulsor_signs() -> None:
    sig = np.array([7.5, 15.0, 60.0, 500.0])
    n_a, n_r = wl.fixed_points(sig)
    # psi > 0 below A, < 0 between A and R, > 0 above R: A attracts, R repels.
    assert np.all(wl.psi(0.5 * n_a, sig) > 0)
    assert np.all(wl.psi(0.5 * (n_a + n_r), sig) < 0)
    assert np.all(wl.psi(n_r + 0.5 * (0.5 - n_r), sig) > 0)
    assert np.all(wl.dpsi_dnc(n_a, sig) < 0) and np.all(wl.dpsi_dnc(n_r, sig) > 0)


def test_fixed_points__ordered_around_fold_and_monotone_in_sigma() -> None:
    fold = wl.sigma_star()
    sig = fold.sigma_star + np.logspace(-10, 6, 2000)
    n_a, n_r = wl.fixed_points(sig)
    assert np.all(n_a < fold.nc_star) and np.all(n_r > fold.nc_star)
    assert np.all(n_r < 0.5) and np.all(n_a > 0)
    assert np.all(np.diff(n_a) < 0)
    assert np.all(np.diff(n_r) > 0)


def test_fixed_points__nan_at_and_below_sigma_star_and_for_nan() -> None:
    s_star = wl.sigma_star().sigma_star
    n_a, n_r = wl.fixed_points(np.array([-1.0, 0.0, 1.0, s_star, np.nan, 15.0]))
    assert np.isnan(n_a[:5]).all() and np.isnan(n_r[:5]).all()
    assert np.isfinite(n_a[5]) and np.isfinite(n_r[5])


def test_fixed_points__keep_shape_and_float32_dtype() -> None:
    sig32 = np.full((3, 4, 5), 15.0, dtype=np.float32)
    n_a, n_r = wl.fixed_points(sig32)
    assert n_a.shape == n_r.shape == (3, 4, 5)
    assert n_a.dtype == n_r.dtype == np.float32
    n_a64, _ = wl.fixed_points(np.full((2, 3), 15.0))
    assert n_a64.dtype == np.float64 and n_a64.shape == (2, 3)
    n_a_int, _ = wl.fixed_points(np.array([15, 20]))
    assert n_a_int.dtype == np.float64
    np.testing.assert_allclose(n_a, float(wl.fixed_points(15.0)[0]), rtol=1e-6)


def test_fixed_points__large_array_spanning_blocks_matches_scalar_calls() -> None:
    rng = np.random.default_rng(42)
    sig = rng.uniform(0.0, 100.0, 50_000)
    n_a, n_r = wl.fixed_points(sig)
    for k in (0, 8191, 8192, 49_999):
        a, r = wl.fixed_points(sig[k])
        np.testing.assert_equal([n_a[k], n_r[k]], [float(a), float(r)])


def test_fixed_points__repulsor_beyond_validity_limit_is_returned() -> None:
    s_np = float(wl.fixed_point_sigma(wl.N_P))
    _, n_r = wl.fixed_points(np.array([0.99 * s_np, 1.01 * s_np]))
    assert n_r[0] < wl.N_P < n_r[1] < 0.5


# --- stress ratio, trigger sensitivity, critical stress, temperature --------------------------


def test_critical_stress__inverts_eq11_exactly() -> None:
    tau_star = wl.critical_stress(ETA0, A, B)
    assert wl.sigma(tau_star, ETA0, A, B) == pytest.approx(wl.sigma_star().sigma_star, rel=1e-14)


def test_sigma_from_stress_ratio__consistent_with_eq11() -> None:
    tau_star = wl.critical_stress(ETA0, A, B)
    tau = np.array([100.0, 480.0, 3000.0])
    np.testing.assert_allclose(
        wl.sigma_from_stress_ratio(tau / tau_star), wl.sigma(tau, ETA0, A, B), rtol=1e-13
    )
    assert wl.sigma_from_stress_ratio(1.0) == wl.sigma_star().sigma_star


def test_trigger_sensitivity__clipped_ratio_and_nan_passthrough() -> None:
    s = wl.trigger_sensitivity(np.array([np.nan, 0.0, 0.15, 0.3, 0.45]))
    assert np.isnan(s[0])
    np.testing.assert_allclose(s[1:], [0.0, 0.5, 1.0, 1.0])
    _, n_r = wl.fixed_points(np.array([7.0, 15.0, 100.0]))
    sens = wl.trigger_sensitivity(n_r)
    assert 0 < sens[0] < sens[1] < 1 and sens[2] == 1.0


def test_kinetic_rate__arrhenius_eq5() -> None:
    assert wl.kinetic_rate(5.0, 0.6, 263.0, 263.0) == 5.0
    t = np.array([253.0, 263.0, 273.0])
    b = wl.kinetic_rate(5.0, 0.6, 263.0, t)
    assert np.all(np.diff(b) > 0)  # warmer → faster bond reconstruction
    ratio = b[2] / b[0]
    expected = np.exp(-0.6 / wl.BOLTZMANN_EV_PER_K * (1 / 273.0 - 1 / 253.0))
    assert ratio == pytest.approx(expected, rel=1e-12)


def test_critical_stress_at_temperature__reference_colder_and_consistency() -> None:
    q, t_ref = 0.5, 268.15
    assert wl.critical_stress_at_temperature(480.0, q, t_ref, t_ref) == 480.0
    t = np.linspace(248.15, 273.15, 6)
    tau_t = wl.critical_stress_at_temperature(480.0, q, t_ref, t)
    assert tau_t.shape == t.shape and np.all(np.diff(tau_t) > 0)  # colder → smaller τ*
    tau_ref = wl.critical_stress(ETA0, A, B)
    direct = wl.critical_stress(ETA0, A, wl.kinetic_rate(B, q, t_ref, t))
    np.testing.assert_allclose(
        wl.critical_stress_at_temperature(tau_ref, q, t_ref, t), direct, rtol=1e-13
    )
