"""Weak-layer fluid–solid transition: the kinetics of §2 of Louchet's model paper.

Louchet, F., *Modeling a fluid to solid phase transition in snow weak-layers. Application to
slab avalanche release* (``paper/louchet-weak-layer-fluid-solid-transition.md``).

The collapsed weak layer is a slurry of solid clusters (concentration ``N_C``), free grains
(``N_L``) and cluster-interface grains (``N_i``). Bond failure by shear and bond
reconstruction by diffusion give the evolution equation (4) of ``N_C``; with Einstein's
viscosity (7) it becomes the imposed-stress equation (8), whose sign is that of the
dimensionless ψ of eq. (10), parametrised by the dimensionless stress Σ of eq. (11).

Every quantity is a plain-numpy, vectorised function: scalars and arrays broadcast, no
xarray, no I/O. Concentrations are dimensionless fractions of grains; the model is valid for
``0 ≤ N_C < N_P`` (solid percolation, §2.1); Einstein's factor diverges at ``N_C = 1/2``.

Useful identity (eq. 10 rearranged), used throughout::

    ψ(N_C; Σ) = (N_C^(2/3) / f) · (Σ_0(N_C) − Σ),
    Σ_0(N_C) = f² · [2 + (1 − N_C) / (2 N_C^(2/3))]          (see fixed_point_sigma)

so the fixed points of eq. (10) are the solutions of ``Σ_0(N_C) = Σ``: ``Σ_0`` decreases
from +∞ (``N_C → 0``) to its minimum ``Σ*`` at ``N_C*`` and increases again to +∞
(``N_C → 1/2``). The fold (ψ = 0 and ∂ψ/∂N_C = 0) is that minimum.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import brentq

from hazardmap.kernels.blocks import as_float

FloatArray = npt.NDArray[np.floating[Any]]


#: Solid percolation threshold of randomly packed spheres, the upper limit of validity of
#: the model (paper §2.1, "N_p around 0.3", refs. [2, 3]); dimensionless.
N_P = 0.3

#: Σ* as printed in the paper (§2.1, below eq. 11). For comparison only, never used in
#: computation: :func:`sigma_star` solves eq. (10) instead.
PAPER_SIGMA_STAR = 7.04

#: N_C* as printed in the paper (§2.1, "N_c* ≈ 0.07"). For comparison only.
PAPER_NC_STAR = 0.07

#: Boltzmann constant in eV/K (CODATA 2018, exact: 1.380649e-23 J/K / 1.602176634e-19 C),
#: for the Arrhenius law of eq. (5).
BOLTZMANN_EV_PER_K = 8.617333262e-5


# --------------------------------------------------------------------------------------
# Concentrations and viscosity (eqs. 1, 2, 7)
# --------------------------------------------------------------------------------------


def einstein_factor(n_c: npt.ArrayLike) -> FloatArray:
    """Einstein's relative viscosity of a suspension of spheres, eq. (7) without η0.

    ``f = (1 + N_C/2) / (1 − 2 N_C)``

    Args:
        n_c: cluster concentration N_C (dimensionless, ``0 ≤ N_C < 1/2``).

    Returns:
        f = η/η0 (dimensionless); diverges at N_C = 1/2.
    """
    n = as_float(n_c)
    return (1.0 + 0.5 * n) / (1.0 - 2.0 * n)


def einstein_viscosity(n_c: npt.ArrayLike, eta0_pa_s: npt.ArrayLike) -> FloatArray:
    """Viscosity of the fluid phase, eq. (7).

    ``η = η0 (1 + N_C/2) / (1 − 2 N_C)``

    Args:
        n_c: cluster concentration N_C (dimensionless, ``0 ≤ N_C < 1/2``).
        eta0_pa_s: residual viscosity η0 of the pure granular "liquid" (Pa·s).

    Returns:
        η (Pa·s).
    """
    return as_float(eta0_pa_s) * einstein_factor(n_c)


def interface_fraction(n_c: npt.ArrayLike) -> FloatArray:
    """Concentration of cluster-interface grains, eq. (2).

    ``N_i ≈ 4 N_C^(2/3)``

    Args:
        n_c: cluster concentration N_C (dimensionless, ≥ 0).

    Returns:
        N_i (dimensionless). Note that eq. (2) gives ``N_i + N_C > 1`` for ``N_C ≳ 0.104``,
        inside the model's stated domain ``N_C < N_P``; the paper does not comment on it.
    """
    n = as_float(n_c)
    return 4.0 * np.cbrt(n * n)


def liquid_fraction(n_c: npt.ArrayLike) -> FloatArray:
    """Concentration of free ("liquid") grains, eq. (1) with eq. (2).

    ``N_L = 1 − N_C − N_i = 1 − N_C − 4 N_C^(2/3)``

    Args:
        n_c: cluster concentration N_C (dimensionless, ≥ 0).

    Returns:
        N_L (dimensionless); negative for ``N_C ≳ 0.104`` (see :func:`interface_fraction`).
        The paper's "more than 93 % liquid" at N_C* counts interface grains as liquid
        (``1 − N_C*``); eq. (1) gives about 21 % free grains there.
    """
    n = as_float(n_c)
    return 1.0 - n - interface_fraction(n)


# --------------------------------------------------------------------------------------
# Kinetics (eqs. 4, 8, 9, 10, 11)
# --------------------------------------------------------------------------------------


def psi(n_c: npt.ArrayLike, sigma: npt.ArrayLike) -> FloatArray:
    """Dimensionless cluster growth rate ψ, eq. (10); sign(ψ) = sign(dN_C/dt).

    ``ψ = N_C^(2/3) [2f − Σ/f] + (1 − N_C)/2 · f``,  ``f = (1 + N_C/2)/(1 − 2N_C)``

    Args:
        n_c: cluster concentration N_C (dimensionless, ``0 ≤ N_C < 1/2``).
        sigma: dimensionless stress Σ of eq. (11).

    Returns:
        ψ (dimensionless), broadcast over the arguments.
    """
    n = as_float(n_c)
    s = as_float(sigma)
    f = einstein_factor(n)
    n23 = np.cbrt(n * n)
    return n23 * (2.0 * f - s / f) + 0.5 * (1.0 - n) * f


def dpsi_dnc(n_c: npt.ArrayLike, sigma: npt.ArrayLike) -> FloatArray:
    """Analytic derivative ∂ψ/∂N_C of eq. (10) at constant Σ.

    ``∂ψ/∂N_C = (2/3) N_C^(−1/3) (2f − Σ/f) + N_C^(2/3) f′ (2 + Σ/f²) + ((1 − N_C) f′ − f)/2``
    with ``f′ = df/dN_C = 5 / (2 (1 − 2N_C)²)``.

    Args:
        n_c: cluster concentration N_C (dimensionless, ``0 < N_C < 1/2``; infinite at 0).
        sigma: dimensionless stress Σ of eq. (11).

    Returns:
        ∂ψ/∂N_C (dimensionless).
    """
    n = as_float(n_c)
    s = as_float(sigma)
    f = einstein_factor(n)
    fp = 2.5 / (1.0 - 2.0 * n) ** 2
    n13 = as_float(np.cbrt(n))
    return (
        (2.0 / 3.0) / n13 * (2.0 * f - s / f)
        + n13 * n13 * fp * (2.0 + s / (f * f))
        + 0.5 * ((1.0 - n) * fp - f)
    )


def cluster_rate_strain(
    n_c: npt.ArrayLike,
    strain_rate_per_s: npt.ArrayLike,
    a: npt.ArrayLike,
    b_per_s2: npt.ArrayLike,
) -> FloatArray:
    """Evolution rate of the cluster concentration at imposed strain rate, eq. (4).

    ``dN_C/dt = −4 A γ̇ N_C^(2/3) + (B/γ̇) [(1 − N_C)/2 + 2 N_C^(2/3)]``

    Args:
        n_c: cluster concentration N_C (dimensionless).
        strain_rate_per_s: shear strain rate γ̇ (1/s, > 0).
        a: erosion constant A (dimensionless).
        b_per_s2: bond-reconstruction kinetics B(T) (1/s²), eq. (5).

    Returns:
        dN_C/dt (1/s).
    """
    n = as_float(n_c)
    g = as_float(strain_rate_per_s)
    n23 = np.cbrt(n * n)
    return -4.0 * as_float(a) * g * n23 + as_float(b_per_s2) / g * (0.5 * (1.0 - n) + 2.0 * n23)


def cluster_rate_stress(
    n_c: npt.ArrayLike,
    tau_pa: npt.ArrayLike,
    eta0_pa_s: npt.ArrayLike,
    a: npt.ArrayLike,
    b_per_s2: npt.ArrayLike,
) -> FloatArray:
    """Evolution rate of the cluster concentration at imposed shear stress, eq. (8).

    ``dN_C/dt = −4A (τ/η0) N_C^(2/3) / f + B (η0/τ) f [(1 − N_C)/2 + 2 N_C^(2/3)]
    = (B η0/τ) ψ(N_C; Σ(τ))``  (eq. 9)

    The paper's printed eq. (8) has ``2N_C`` in the bracket where eq. (4), from which it is
    derived by substituting γ̇ = τ/η (eqs. 6, 7), and eqs. (9)–(10) have ``2N_C^(2/3)``.
    This function implements the consistent form (``2N_C^(2/3)``), i.e. eq. (4) at
    γ̇ = τ/η(N_C), which equals ``(B η0/τ) ψ`` as eq. (9) states. (The second line of eq. 9
    similarly misprints ``Ṅ_C^(2/3)`` for ``N_C^(2/3)``.)

    Args:
        n_c: cluster concentration N_C (dimensionless, ``0 ≤ N_C < 1/2``).
        tau_pa: shear stress τ in the weak layer (Pa, > 0).
        eta0_pa_s: residual "liquid" viscosity η0 (Pa·s).
        a: erosion constant A (dimensionless).
        b_per_s2: bond-reconstruction kinetics B(T) (1/s²).

    Returns:
        dN_C/dt (1/s).
    """
    n = as_float(n_c)
    t_over_eta = as_float(tau_pa) / as_float(eta0_pa_s)
    f = einstein_factor(n)
    n23 = np.cbrt(n * n)
    erosion = -4.0 * as_float(a) * t_over_eta * n23 / f
    rebonding = as_float(b_per_s2) / t_over_eta * f * (0.5 * (1.0 - n) + 2.0 * n23)
    return erosion + rebonding


def sigma(
    tau_pa: npt.ArrayLike,
    eta0_pa_s: npt.ArrayLike,
    a: npt.ArrayLike,
    b_per_s2: npt.ArrayLike,
) -> FloatArray:
    """Dimensionless stress Σ, eq. (11).

    ``Σ = 4 (A/B) (τ/η0)²``

    Args:
        tau_pa: shear stress τ (Pa).
        eta0_pa_s: residual "liquid" viscosity η0 (Pa·s).
        a: erosion constant A (dimensionless).
        b_per_s2: bond-reconstruction kinetics B(T) (1/s²).

    Returns:
        Σ (dimensionless).
    """
    t_over_eta = as_float(tau_pa) / as_float(eta0_pa_s)
    return 4.0 * as_float(a) / as_float(b_per_s2) * t_over_eta * t_over_eta


def fixed_point_sigma(n_c: npt.ArrayLike) -> FloatArray:
    """Σ at which N_C is a fixed point of eq. (10) (ψ = 0), the inverse of the fixed points.

    ``Σ_0(N_C) = f² [2 + (1 − N_C) / (2 N_C^(2/3))]``, from ψ = 0 in eq. (10); then
    ``ψ(N_C; Σ) = (N_C^(2/3)/f) (Σ_0(N_C) − Σ)``.

    Args:
        n_c: cluster concentration N_C (dimensionless, ``0 < N_C < 1/2``).

    Returns:
        Σ_0 (dimensionless); +∞ at N_C = 0 and at N_C = 1/2, minimum Σ* at N_C*.
    """
    n = as_float(n_c)
    f = einstein_factor(n)
    return f * f * (2.0 + 0.5 * (1.0 - n) / np.cbrt(n * n))


def _fixed_point_sigma_derivative(n: float) -> float:
    """dΣ_0/dN_C (dimensionless), analytic: 2 f f′ g + f² g′ with g = 2 + (1−N)/(2N^(2/3))."""
    f = (1.0 + 0.5 * n) / (1.0 - 2.0 * n)
    fp = 2.5 / (1.0 - 2.0 * n) ** 2
    n23 = n ** (2.0 / 3.0)
    g = 2.0 + 0.5 * (1.0 - n) / n23
    gp = -0.5 / n23 - (1.0 - n) / (3.0 * n23 * n)
    return float(2.0 * f * fp * g + f * f * gp)


@dataclass(frozen=True)
class Fold:
    """Fold (saddle-node) of eq. (10): where the attractor A and repulsor R merge.

    Attributes:
        sigma_star: Σ* (dimensionless).
        nc_star: N_C* (dimensionless).
    """

    sigma_star: float
    nc_star: float


@functools.cache
def sigma_star() -> Fold:
    """Fold of eq. (10): ψ(N_C*; Σ*) = 0 and ∂ψ/∂N_C(N_C*; Σ*) = 0 (paper §2.1, Fig. 1).

    Solved numerically: with ``ψ = (N_C^(2/3)/f)(Σ_0(N_C) − Σ)`` the two conditions reduce
    to ``dΣ_0/dN_C = 0`` (root by Brent's method on the analytic derivative) and
    ``Σ* = Σ_0(N_C*)``. Cached.

    Comparison with the paper: eq. (10) gives Σ* = 6.85408 at N_C* = 0.07467, i.e. Σ* is
    2.64 % below the printed Σ* = 7.04, while N_C* agrees with the printed "≈ 0.07". The
    printed eq. (8) bracket (``2N_C``) would give Σ* = 5.12, farther still, and we found no
    reading of eqs. (4)–(10) that gives 7.04; eq. (10) is taken as authoritative (the
    paper's 7.04 is kept as :data:`PAPER_SIGMA_STAR` for comparison only). At Σ = 15 (the
    bottom curve of Fig. 1) eq. (10) gives N_A = 0.00799 and N_R = 0.2508.

    Returns:
        :class:`Fold` with Σ* and N_C* (dimensionless).
    """
    nc = brentq(_fixed_point_sigma_derivative, 1e-3, N_P, xtol=1e-15, rtol=1e-15, maxiter=200)
    return Fold(sigma_star=float(fixed_point_sigma(nc)), nc_star=float(nc))


# --------------------------------------------------------------------------------------
# Fixed points: tabulated inverse of Σ_0 on both branches
# --------------------------------------------------------------------------------------

#: Table of the fixed points in x = ln(Σ − Σ*): range and size. Below X_MIN the clamped
#: value is within ~1e-9 of the root (Σ − Σ* = 1e-16 is below one ulp of Σ*); above X_MAX
#: (Σ − Σ* > 1e30) N_A < 4e-46 and 1/2 − N_R < 1e-15, so clamping is exact to 1e-15.
_X_MIN = float(np.log(1e-16))
_X_MAX = float(np.log(1e30))
_TABLE_SIZE = 2**17 + 1
_BLOCK = 2**13  # elements per block: temporaries stay small (cache, no mmap per call)


@dataclass(frozen=True)
class _FixedPointTable:
    sigma_star: float
    x0: float
    inv_dx: float
    last: int
    rows: npt.NDArray[np.float64]  # (n, 4): N_A, ΔN_A, N_R, ΔN_R per grid step


def _bisect_branch(
    target: npt.NDArray[np.float64], lo: float, hi: float, log: bool
) -> npt.NDArray[np.float64]:
    """Vectorised bisection for Σ_0(N) = target on a monotone branch of Σ_0.

    ``log=True``: branch A, variable ln N on [lo, hi], Σ_0 decreasing.
    ``log=False``: branch R, variable N on [lo, hi], Σ_0 increasing.
    """
    lo_v = np.full_like(target, lo)
    hi_v = np.full_like(target, hi)
    for _ in range(64):
        mid = 0.5 * (lo_v + hi_v)
        s0 = fixed_point_sigma(np.exp(mid) if log else mid)
        above = s0 > target
        # Branch A (decreasing): Σ_0(mid) > target → root is right of mid.
        move_lo = above if log else ~above
        lo_v = np.where(move_lo, mid, lo_v)
        hi_v = np.where(move_lo, hi_v, mid)
    mid = 0.5 * (lo_v + hi_v)
    return np.exp(mid) if log else mid


@functools.cache
def _fixed_point_table() -> _FixedPointTable:
    """Build the N_A, N_R table on a uniform grid in x = ln(Σ − Σ*) (cached)."""
    fold = sigma_star()
    x = np.linspace(_X_MIN, _X_MAX, _TABLE_SIZE)
    target = fold.sigma_star + np.exp(x)
    n_a = _bisect_branch(target, np.log(1e-60), np.log(fold.nc_star), log=True)
    n_r = _bisect_branch(target, fold.nc_star, float(np.nextafter(0.5, 0.0)), log=False)
    rows = np.zeros((_TABLE_SIZE, 4))
    rows[:, 0] = n_a
    rows[:-1, 1] = np.diff(n_a)
    rows[:, 2] = n_r
    rows[:-1, 3] = np.diff(n_r)
    dx = (_X_MAX - _X_MIN) / (_TABLE_SIZE - 1)
    return _FixedPointTable(fold.sigma_star, _X_MIN, 1.0 / dx, _TABLE_SIZE - 1, rows)


def _fixed_points_block(
    s: npt.NDArray[np.float64], tab: _FixedPointTable
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Interpolate both branches for one flat float64 block."""
    d = s - tab.sigma_star
    invalid = ~(d > 0.0)  # NaN and Σ ≤ Σ*
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.log(d)
    t -= tab.x0
    t *= tab.inv_dx
    np.clip(t, 0.0, float(tab.last), out=t)
    np.copyto(t, 0.0, where=invalid)
    i = t.astype(np.intp)
    t -= i  # interpolation weight in [0, 1)
    r = np.take(tab.rows, i, axis=0)
    n_a = r[:, 1] * t
    n_a += r[:, 0]
    n_r = r[:, 3] * t
    n_r += r[:, 2]
    np.copyto(n_a, np.nan, where=invalid)
    np.copyto(n_r, np.nan, where=invalid)
    return n_a, n_r


def fixed_points(sigma: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Attractor N_A and repulsor N_R of eq. (10): the roots of ψ(N_C; Σ) = 0 (paper §2.1).

    ``ψ(N_A; Σ) = ψ(N_R; Σ) = 0``,  ``0 < N_A < N_C* < N_R < 1/2``  for Σ > Σ*.

    N_A (stable fluid) decreases and N_R increases with Σ. NaN where Σ ≤ Σ* (no fixed point:
    the fluid clots) and where Σ is NaN. N_R is the root of eq. (10) below 1/2 even when it
    lies beyond the validity limit N_P (Σ > Σ_0(N_P) ≈ 22.99): there every fluid state
    ``N_C < N_P`` is in the attractor basin, which :func:`trigger_sensitivity` expresses by
    clipping N_R/N_P to 1.

    Computation: linear interpolation in a cached table of both branches on a uniform grid
    of ``x = ln(Σ − Σ*)`` (2¹⁷ steps for 1e-16 < Σ − Σ* < 1e30, built once by bisection
    to machine precision); near the fold N ≈ N_C* ± c·e^(x/2) and far out N_A ∝ e^(−3x/2),
    so the error is a few 1e-9 absolute everywhere (near the fold that is the conditioning
    of the root itself) and at most ~2e-7 relative for N_A. Works on cache-sized blocks:
    about 5·10⁷ cells/s on one core (``benchmarks/bench_fixed_points.py``).

    Args:
        sigma: dimensionless stress Σ of eq. (11), any shape.

    Returns:
        (n_a, n_r), each the shape of ``sigma``; float32 if ``sigma`` is float32, float64
        otherwise (dimensionless).
    """
    s = as_float(sigma)
    out_dtype = np.float32 if s.dtype == np.float32 else np.float64
    flat = s.astype(np.float64, copy=False).ravel()
    tab = _fixed_point_table()
    n_a = np.empty(flat.shape, dtype=out_dtype)
    n_r = np.empty(flat.shape, dtype=out_dtype)
    for start in range(0, flat.size, _BLOCK):
        stop = start + _BLOCK
        n_a[start:stop], n_r[start:stop] = _fixed_points_block(flat[start:stop], tab)
    return n_a.reshape(s.shape), n_r.reshape(s.shape)


def sigma_from_stress_ratio(ratio: npt.ArrayLike) -> FloatArray:
    """Dimensionless stress from the stress ratio τ/τ*, from eq. (11) and τ* (§3.3).

    ``Σ = Σ* (τ/τ*)²``  (since Σ ∝ τ² and Σ(τ*) = Σ*)

    Args:
        ratio: τ/τ* (dimensionless).

    Returns:
        Σ (dimensionless), with the computed Σ* of :func:`sigma_star`.
    """
    r = as_float(ratio)
    return sigma_star().sigma_star * (r * r)


def trigger_sensitivity(n_r: npt.ArrayLike) -> FloatArray:
    """Trigger sensitivity: the fraction of the fluid window a shock must reach (§2.2).

    ``S = clip(N_R / N_P, 0, 1)``

    A shock that fluidises the layer brings N_C below N_P; it releases the layer only if it
    brings N_C below the repulsor N_R (into the attractor basin of A, where it keeps
    gliding). S = 1 means any shock that fluidises the layer releases it (N_R ≥ N_P:
    "for very large Σ even a tiny shock may destabilise the system"); small S means only a
    strong shock, dropping N_C below a small N_R, releases it. NaN where N_R is NaN
    (Σ ≤ Σ*: the layer always clots back).

    Args:
        n_r: repulsor N_R from :func:`fixed_points` (dimensionless).

    Returns:
        S in [0, 1] (dimensionless), NaN where ``n_r`` is NaN.
    """
    r = as_float(n_r)
    return as_float(np.clip(r / N_P, 0.0, 1.0))


def critical_stress(
    eta0_pa_s: npt.ArrayLike, a: npt.ArrayLike, b_per_s2: npt.ArrayLike
) -> FloatArray:
    """Critical shear stress τ* of the fluid–solid transition (§3.3, from eq. 11 at Σ*).

    ``τ* = η0 √(B Σ* / (4A))``

    Args:
        eta0_pa_s: residual "liquid" viscosity η0 (Pa·s).
        a: erosion constant A (dimensionless).
        b_per_s2: bond-reconstruction kinetics B(T) (1/s²).

    Returns:
        τ* (Pa), with the computed Σ* of :func:`sigma_star`.
    """
    s_star = sigma_star().sigma_star
    return as_float(eta0_pa_s) * np.sqrt(as_float(b_per_s2) * s_star / (4.0 * as_float(a)))


def kinetic_rate(
    b_ref_per_s2: npt.ArrayLike,
    q_ev: npt.ArrayLike,
    t_ref_k: npt.ArrayLike,
    t_k: npt.ArrayLike,
) -> FloatArray:
    """Bond-reconstruction kinetics B(T), Arrhenius law of eq. (5) about a reference.

    ``B(T) = B_ref exp(−(Q/k) (1/T − 1/T_ref))``  (eq. 5: B ∝ exp(−Q/kT))

    Args:
        b_ref_per_s2: B at the reference temperature (1/s²).
        q_ev: activation energy Q of water-molecule diffusion (eV).
        t_ref_k: reference temperature T_ref (K).
        t_k: temperature T (K), any shape.

    Returns:
        B(T) (1/s²).
    """
    inv = 1.0 / as_float(t_k) - 1.0 / as_float(t_ref_k)
    return as_float(b_ref_per_s2) * as_float(np.exp(-as_float(q_ev) / BOLTZMANN_EV_PER_K * inv))


def critical_stress_at_temperature(
    tau_star_ref_pa: npt.ArrayLike,
    q_ev: npt.ArrayLike,
    t_ref_k: npt.ArrayLike,
    t_k: npt.ArrayLike,
) -> FloatArray:
    """Critical stress τ*(T) from a reference value, eqs. (5) and (11).

    ``τ*(T) = τ*_ref exp(−(Q/2k) (1/T − 1/T_ref))``  (τ* ∝ √B(T))

    Colder snow (slower bond reconstruction) has a smaller τ*.

    Args:
        tau_star_ref_pa: τ* at the reference temperature (Pa).
        q_ev: activation energy Q (eV).
        t_ref_k: reference temperature T_ref (K).
        t_k: temperature T (K), any shape.

    Returns:
        τ*(T) (Pa).
    """
    inv = 1.0 / as_float(t_k) - 1.0 / as_float(t_ref_k)
    factor = as_float(np.exp(-0.5 * as_float(q_ev) / BOLTZMANN_EV_PER_K * inv))
    return as_float(tau_star_ref_pa) * factor
