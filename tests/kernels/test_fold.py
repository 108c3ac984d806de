"""Tests of the fold of eq. (10) (Σ*, N_C*) and its fixed points N_A, N_R."""

from __future__ import annotations

import threading

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from hazardmap.kernels import fold as fo
from hazardmap.kernels import slurry as sl
from hazardmap.kernels import weak_layer as wl

# A kinetic parameter set (η0 Pa·s, A, B 1/s²) used where the absolute scale is irrelevant.
ETA0, A, B = 10.0, 0.3, 2.0e3


def _sigma_zero_from_psi(n: np.ndarray) -> np.ndarray:
    """Σ with ψ(N; Σ) = 0 using only ψ (ψ is affine in Σ), independent of fixed_point_sigma."""
    p0 = sl.psi(n, 0.0)
    return p0 / (p0 - sl.psi(n, 1.0))


def _brent_roots(s: float) -> tuple[float, float]:
    nc = fo.sigma_star().nc_star
    n_a = brentq(sl.psi, 1e-300, nc, args=(s,), xtol=1e-300, rtol=1e-14)
    n_r = brentq(sl.psi, nc, 0.5 - 1e-15, args=(s,), xtol=1e-15, rtol=1e-14)
    return n_a, n_r


def test_psi__factorises_with_fixed_point_sigma() -> None:
    n = np.linspace(0.01, 0.45, 50)[:, None]
    s = np.array([0.5, 7.0, 40.0])[None, :]
    factor = n ** (2 / 3) / sl.einstein_factor(n)
    np.testing.assert_allclose(
        sl.psi(n, s), factor * (fo.fixed_point_sigma(n) - s), rtol=1e-12, atol=1e-13
    )


def test_psi__positive_everywhere_below_sigma_star() -> None:
    n = np.linspace(1e-6, sl.N_P, 20001)
    fold = fo.sigma_star()
    assert np.all(sl.psi(n, 1.0) > 0)
    assert np.all(sl.psi(n, fold.sigma_star * (1 - 1e-6)) > 0)
    assert np.min(sl.psi(n, 15.0)) < 0


# --- fold ------------------------------------------------------------------------------------


def test_sigma_star__satisfies_fold_conditions() -> None:
    fold = fo.sigma_star()
    assert abs(sl.psi(fold.nc_star, fold.sigma_star)) < 1e-6
    assert abs(sl.dpsi_dnc(fold.nc_star, fold.sigma_star)) < 1e-6
    assert 0 < fold.nc_star < sl.N_P


def test_sigma_star__matches_dense_grid_minimum_refined() -> None:
    grid = np.linspace(1e-3, sl.N_P, 200_001)
    s0 = _sigma_zero_from_psi(grid)
    k = int(np.argmin(s0))
    res = minimize_scalar(
        lambda x: float(_sigma_zero_from_psi(np.array(x))),
        bounds=(grid[k - 1], grid[k + 1]),
        method="bounded",
        options={"xatol": 1e-12},
    )
    fold = fo.sigma_star()
    assert abs(fold.sigma_star - res.fun) < 1e-6
    assert abs(fold.nc_star - res.x) < 1e-6


def test_sigma_star__bisection_agrees_with_brent() -> None:
    """Session 14: N_C* by bisection to adjacent floats, not scipy's brentq: the same root
    to a few ulp, and Σ* no higher than Σ_0 at Brent's root (it is the minimum)."""
    nc = brentq(fo._fixed_point_sigma_derivative, 1e-3, sl.N_P, xtol=1e-15, rtol=1e-15)
    fold = fo.sigma_star()
    assert abs(fold.nc_star - nc) <= 4 * np.spacing(nc)
    assert fold.sigma_star <= float(fo.fixed_point_sigma(nc))
    assert fo._fixed_point_sigma_derivative(np.nextafter(fold.nc_star, 0.0)) < 0.0
    assert fo._fixed_point_sigma_derivative(np.nextafter(fold.nc_star, 1.0)) > 0.0


def test_sigma_star__compared_with_paper_7_04() -> None:
    """Eq. 10 gives Σ* ≈ 6.854, 2.64 % below the printed 7.04; N_C* ≈ 0.0747 ≈ 0.07."""
    fold = fo.sigma_star()
    rel = fold.sigma_star / fo.PAPER_SIGMA_STAR - 1
    assert -0.027 < rel < -0.026
    assert round(fold.nc_star, 2) == fo.PAPER_NC_STAR
    assert fo.sigma_star() is fold  # cached


# --- fixed points ----------------------------------------------------------------------------


def test_fixed_points__sigma_15_matches_printed_digits() -> None:
    n_a, n_r = fo.fixed_points(15.0)
    assert round(float(n_a), 4) == 0.0080
    assert round(float(n_r), 4) == 0.2508


def test_fixed_points__match_brentq_from_fold_to_1e4() -> None:
    s_star = fo.sigma_star().sigma_star
    sig = np.concatenate(
        [
            s_star * (1 + np.logspace(-14, -2, 40)),
            np.linspace(s_star + 0.01, 40.0, 60),
            np.logspace(np.log10(40.0), 4, 60),
            [1e6, 1e12],
        ]
    )
    n_a, n_r = fo.fixed_points(sig)
    ref = np.array([_brent_roots(s) for s in sig])
    np.testing.assert_allclose(n_a, ref[:, 0], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(n_r, ref[:, 1], rtol=0, atol=1e-8)
    assert np.max(np.abs(n_a - ref[:, 0])) < 1e-6
    assert np.max(np.abs(n_r - ref[:, 1])) < 1e-6


def test_fixed_points__are_roots_of_psi_with_attractor_and_repulsor_signs() -> None:
    sig = np.array([7.5, 15.0, 60.0, 500.0])
    n_a, n_r = fo.fixed_points(sig)
    # psi > 0 below A, < 0 between A and R, > 0 above R: A attracts, R repels.
    assert np.all(sl.psi(0.5 * n_a, sig) > 0)
    assert np.all(sl.psi(0.5 * (n_a + n_r), sig) < 0)
    assert np.all(sl.psi(n_r + 0.5 * (0.5 - n_r), sig) > 0)
    assert np.all(sl.dpsi_dnc(n_a, sig) < 0) and np.all(sl.dpsi_dnc(n_r, sig) > 0)


def test_fixed_points__ordered_around_fold_and_monotone_in_sigma() -> None:
    fold = fo.sigma_star()
    sig = fold.sigma_star + np.logspace(-10, 6, 2000)
    n_a, n_r = fo.fixed_points(sig)
    assert np.all(n_a < fold.nc_star) and np.all(n_r > fold.nc_star)
    assert np.all(n_r < 0.5) and np.all(n_a > 0)
    assert np.all(np.diff(n_a) < 0)
    assert np.all(np.diff(n_r) > 0)


def test_fixed_points__nan_at_and_below_sigma_star_and_for_nan() -> None:
    s_star = fo.sigma_star().sigma_star
    n_a, n_r = fo.fixed_points(np.array([-1.0, 0.0, 1.0, s_star, np.nan, 15.0]))
    assert np.isnan(n_a[:5]).all() and np.isnan(n_r[:5]).all()
    assert np.isfinite(n_a[5]) and np.isfinite(n_r[5])


def test_fixed_points__keep_shape_and_float32_dtype() -> None:
    sig32 = np.full((3, 4, 5), 15.0, dtype=np.float32)
    n_a, n_r = fo.fixed_points(sig32)
    assert n_a.shape == n_r.shape == (3, 4, 5)
    assert n_a.dtype == n_r.dtype == np.float32
    n_a64, _ = fo.fixed_points(np.full((2, 3), 15.0))
    assert n_a64.dtype == np.float64 and n_a64.shape == (2, 3)
    n_a_int, _ = fo.fixed_points(np.array([15, 20]))
    assert n_a_int.dtype == np.float64
    np.testing.assert_allclose(n_a, float(fo.fixed_points(15.0)[0]), rtol=1e-6)


def test_fixed_points__large_array_spanning_blocks_matches_scalar_calls() -> None:
    rng = np.random.default_rng(42)
    sig = rng.uniform(0.0, 100.0, 50_000)
    n_a, n_r = fo.fixed_points(sig)
    for k in (0, 8191, 8192, 49_999):
        a, r = fo.fixed_points(sig[k])
        np.testing.assert_equal([n_a[k], n_r[k]], [float(a), float(r)])


def test_fixed_points__repulsor_beyond_validity_limit_is_returned() -> None:
    s_np = float(fo.fixed_point_sigma(sl.N_P))
    _, n_r = fo.fixed_points(np.array([0.99 * s_np, 1.01 * s_np]))
    assert n_r[0] < sl.N_P < n_r[1] < 0.5


def test_sigma_from_stress_ratio__consistent_with_eq11() -> None:
    tau_star = wl.critical_stress(ETA0, A, B)
    tau = np.array([100.0, 480.0, 3000.0])
    np.testing.assert_allclose(
        fo.sigma_from_stress_ratio(tau / tau_star), sl.sigma(tau, ETA0, A, B), rtol=1e-13
    )
    assert fo.sigma_from_stress_ratio(1.0) == fo.sigma_star().sigma_star


def test_trigger_sensitivity__clipped_ratio_and_nan_passthrough() -> None:
    s = fo.trigger_sensitivity(np.array([np.nan, 0.0, 0.15, 0.3, 0.45]))
    assert np.isnan(s[0])
    np.testing.assert_allclose(s[1:], [0.0, 0.5, 1.0, 1.0])
    _, n_r = fo.fixed_points(np.array([7.0, 15.0, 100.0]))
    sens = fo.trigger_sensitivity(n_r)
    assert 0 < sens[0] < sens[1] < 1 and sens[2] == 1.0


def _bisect_64_steps(target: np.ndarray, lo: float, hi: float, log: bool) -> np.ndarray:
    """The table's bisection as it was: always 64 steps."""
    lo_v, hi_v = np.full_like(target, lo), np.full_like(target, hi)
    for _ in range(64):
        mid = 0.5 * (lo_v + hi_v)
        above = fo.fixed_point_sigma(np.exp(mid) if log else mid) > target
        move_lo = above if log else ~above
        lo_v, hi_v = np.where(move_lo, mid, lo_v), np.where(move_lo, hi_v, mid)
    mid = 0.5 * (lo_v + hi_v)
    return np.exp(mid) if log else mid


def test_bisect_branch__the_64_numpy_steps_roots_to_their_last_bits() -> None:
    """Issue 13: the compiled bisection (stopping when no bound moves) gives the 64 numpy
    steps' roots: the same floats where numpy's exp is the C library's (a few ulps of ln N
    apart where numpy has its own SIMD exp), roots of Σ_0 = target to the last bits.

    Within 1e-3 of Σ* the root is ill-conditioned (dΣ_0/dN → 0 at the fold: one ulp of Σ_0
    moves N by ~√ulp). There numpy's AVX-512 exp, a few ulps from the C library's, moved the
    64 steps' roots by up to 5e-9 relative (session 15, an AVX-512 host) with the same
    residual: the roots are compared by their residuals there, to 8 ulps of the target."""
    fold = fo.sigma_star()
    target = fold.sigma_star + np.exp(np.linspace(fo._X_MIN, fo._X_MAX, 4097))
    far = target - fold.sigma_star > 1e-3
    ulp = np.spacing(target)
    for lo, hi, log in (
        (np.log(1e-60), np.log(fold.nc_star), True),
        (fold.nc_star, float(np.nextafter(0.5, 0.0)), False),
    ):
        got = fo._bisect_branch(target, lo, hi, log)
        ref = _bisect_64_steps(target, lo, hi, log)
        np.testing.assert_allclose(got[far], ref[far], rtol=1e-13, atol=0)
        residual_got = np.abs(fo.fixed_point_sigma(got) - target)
        residual_ref = np.abs(fo.fixed_point_sigma(ref) - target)
        assert np.all(residual_got[~far] <= residual_ref[~far] + 8 * ulp[~far])
        moderate = (target > fold.sigma_star + 1e-3) & (target < 1e6)
        np.testing.assert_allclose(fo.fixed_point_sigma(got[moderate]), target[moderate], 1e-12)


def test_bisect_branch__compiled_on_a_non_contiguous_float32_target() -> None:
    target = np.linspace(8.0, 40.0, 64, dtype=np.float32)[::2]
    got = fo._bisect_branch(target, fo.sigma_star().nc_star, 0.4999, False)
    assert got.dtype == np.float64 and got.shape == (32,)
    np.testing.assert_allclose(fo.fixed_point_sigma(got), target, rtol=1e-12)


def test_prepare_fixed_points__the_table_built_in_a_thread_the_same_values() -> None:
    sigma = np.linspace(fo.sigma_star().sigma_star + 1e-3, 40.0, 1000)
    before = fo.fixed_points(sigma)
    fo._build_fixed_point_table.cache_clear()
    fo.prepare_fixed_points()
    builder = [t for t in threading.enumerate() if t.name == "fixed-points"]
    assert builder  # building while this thread goes on
    after = fo.fixed_points(sigma)  # waits for the table
    assert fo._build_fixed_point_table.cache_info().currsize == 1
    for a, b in zip(before, after, strict=True):
        assert a.tobytes() == b.tobytes()
    fo.prepare_fixed_points()  # built: no second thread
    builder[0].join()
    assert not [t for t in threading.enumerate() if t.name == "fixed-points"]


def test_prepare_fixed_points__a_second_call_while_building_starts_no_second_thread() -> None:
    fo._build_fixed_point_table.cache_clear()
    fo.prepare_fixed_points()
    fo.prepare_fixed_points()
    builders = [t for t in threading.enumerate() if t.name == "fixed-points"]
    assert len(builders) <= 1  # (none left if the first already finished)
    for t in builders:
        t.join()
    assert not [t for t in threading.enumerate() if t.name == "fixed-points"]
