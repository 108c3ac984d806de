"""Critical stress τ* of the weak layer (eqs. 5, 11 at Σ*) and the model's public face.

Louchet, F., *Modeling a fluid to solid phase transition in snow weak-layers. Application to
slab avalanche release* (``paper/louchet-weak-layer-fluid-solid-transition.md``).

The model's kernels live by quantity: concentrations, viscosity, ψ and Σ (eqs. 1–11) in
:mod:`hazardmap.kernels.slurry`; the fold Σ*, N_C* and the fixed points N_A, N_R in
:mod:`hazardmap.kernels.fold`; here τ* and its temperature dependence. This module
re-exports the other two for existing callers.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hazardmap.kernels.blocks import as_float
from hazardmap.kernels.fold import sigma_star
from hazardmap.kernels.slurry import FloatArray

#: Boltzmann constant in eV/K (CODATA 2018, exact: 1.380649e-23 J/K / 1.602176634e-19 C),
#: for the Arrhenius law of eq. (5).
BOLTZMANN_EV_PER_K = 8.617333262e-5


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
    out: FloatArray = as_float(eta0_pa_s) * np.sqrt(
        as_float(b_per_s2) * s_star / (4.0 * as_float(a))
    )
    return out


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
