"""Weak-layer slurry: concentrations, viscosity, ψ and Σ of §2 of Louchet's model paper.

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
    Σ_0(N_C) = f² · [2 + (1 − N_C) / (2 N_C^(2/3))]     (see fold.fixed_point_sigma)

so the fixed points of eq. (10) are the solutions of ``Σ_0(N_C) = Σ``: ``Σ_0`` decreases
from +∞ (``N_C → 0``) to its minimum ``Σ*`` at ``N_C*`` and increases again to +∞
(``N_C → 1/2``). The fold (ψ = 0 and ∂ψ/∂N_C = 0) is that minimum
(:mod:`hazardmap.kernels.fold`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from hazardmap.kernels.blocks import as_float

FloatArray = npt.NDArray[np.floating[Any]]


#: Solid percolation threshold of randomly packed spheres, the upper limit of validity of
#: the model (paper §2.1, "N_p around 0.3", refs. [2, 3]); dimensionless.
N_P = 0.3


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
    out: FloatArray = n23 * (2.0 * f - s / f) + 0.5 * (1.0 - n) * f
    return out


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
    d_psi: FloatArray = (
        (2.0 / 3.0) / n13 * (2.0 * f - s / f)
        + n13 * n13 * fp * (2.0 + s / (f * f))
        + 0.5 * ((1.0 - n) * fp - f)
    )
    return d_psi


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
    out: FloatArray = -4.0 * as_float(a) * g * n23 + as_float(b_per_s2) / g * (
        0.5 * (1.0 - n) + 2.0 * n23
    )
    return out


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
    out: FloatArray = erosion + rebonding
    return out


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
    out: FloatArray = 4.0 * as_float(a) / as_float(b_per_s2) * t_over_eta * t_over_eta
    return out
