"""The fold of eq. (10) and its fixed points: Σ*, N_C*, attractor N_A and repulsor N_R.

Louchet's model paper (``paper/louchet-weak-layer-fluid-solid-transition.md``), §2.1–2.2.
With ``ψ(N_C; Σ) = (N_C^(2/3) / f) · (Σ_0(N_C) − Σ)`` (:mod:`hazardmap.kernels.slurry`), the
fixed points of eq. (10) solve ``Σ_0(N_C) = Σ``; ``Σ_0`` has one minimum Σ* at N_C*, the
fold where attractor and repulsor merge. Σ* is computed, never hard-coded: the paper's
rounded figures are kept for comparison only. Plain numpy, vectorised (the bisection that
builds the fixed points' table compiled: :mod:`hazardmap.kernels.fold_nb`), no I/O.
"""

from __future__ import annotations

import functools
import threading
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hazardmap.kernels.blocks import as_float
from hazardmap.kernels.fold_nb import bisect_branch
from hazardmap.kernels.slurry import N_P, FloatArray, einstein_factor

#: Σ* as printed in the paper (§2.1, below eq. 11). For comparison only, never used in
#: computation: :func:`sigma_star` solves eq. (10) instead.
PAPER_SIGMA_STAR = 7.04

#: N_C* as printed in the paper (§2.1, "N_c* ≈ 0.07"). For comparison only.
PAPER_NC_STAR = 0.07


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
    to ``dΣ_0/dN_C = 0`` (root of the analytic derivative by bisection to adjacent floats,
    :func:`_fold_concentration`) and ``Σ* = Σ_0(N_C*)``. Cached.

    Comparison with the paper: eq. (10) gives Σ* = 6.85408 at N_C* = 0.07467, i.e. Σ* is
    2.64 % below the printed Σ* = 7.04, while N_C* agrees with the printed "≈ 0.07". The
    printed eq. (8) bracket (``2N_C``) would give Σ* = 5.12, farther still, and we found no
    reading of eqs. (4)–(10) that gives 7.04; eq. (10) is taken as authoritative (the
    paper's 7.04 is kept as :data:`PAPER_SIGMA_STAR` for comparison only). At Σ = 15 (the
    bottom curve of Fig. 1) eq. (10) gives N_A = 0.00799 and N_R = 0.2508.

    Returns:
        :class:`Fold` with Σ* and N_C* (dimensionless).
    """
    nc = _fold_concentration()
    return Fold(sigma_star=float(fixed_point_sigma(nc)), nc_star=nc)


def _fold_concentration(lo: float = 1e-3, hi: float = N_P) -> float:
    """N_C* (dimensionless): the root of dΣ_0/dN_C in [lo, hi] (Σ_0 falls, then rises), by
    bisection until the bracket holds two adjacent floats; of the two, the lower Σ_0.

    Issue 13 (session 14): scipy's ``brentq`` (xtol 1e-15) gave the same root to 1 ulp, but
    ``scipy.optimize`` was the only reason to import it: 0.15-0.36 s of every run's start.
    54 steps; Σ* is the smaller value of Σ_0 at the bracket (1 ulp below Brent's).
    """
    while (mid := 0.5 * (lo + hi)) != lo and mid != hi:
        if _fixed_point_sigma_derivative(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return min(lo, hi, key=lambda n: float(fixed_point_sigma(n)))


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
    """Bisection for Σ_0(N) = target on a monotone branch of Σ_0, to machine precision
    (:func:`hazardmap.kernels.fold_nb.bisect_branch`, compiled, without the GIL).

    ``log=True``: branch A, variable ln N on [lo, hi], Σ_0 decreasing.
    ``log=False``: branch R, variable N on [lo, hi], Σ_0 increasing.
    """
    out = np.empty_like(target, dtype=np.float64)
    bisect_branch(np.ascontiguousarray(target, dtype=np.float64), lo, hi, log, out)
    return out


_TABLE_LOCK = threading.Lock()
_START_LOCK = threading.Lock()
_BUILDER: list[threading.Thread] = []  # the thread started to build the table, if any


def _fixed_point_table() -> _FixedPointTable:
    """The table of :func:`_build_fixed_point_table`, built once by the first thread to ask."""
    with _TABLE_LOCK:
        return _build_fixed_point_table()


def prepare_fixed_points() -> None:
    """Issue 13: build the fixed-point table in a daemon thread while the caller goes on
    (once per process: a compiled bisection without the GIL, ~0.2-0.6 s of one core; the
    run command starts it before it imports the rest of the stack); the first
    :func:`fixed_points` waits for it. A second call, or one once it is built, does
    nothing."""
    if _build_fixed_point_table.cache_info().currsize:
        return
    with _START_LOCK:
        if any(t.is_alive() for t in _BUILDER):
            return
        _BUILDER[:] = [
            threading.Thread(target=_fixed_point_table, name="fixed-points", daemon=True)
        ]
        _BUILDER[0].start()


@functools.cache
def _build_fixed_point_table() -> _FixedPointTable:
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
