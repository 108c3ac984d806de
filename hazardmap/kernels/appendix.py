"""Stability of a clotted weak-layer disk inside a fluid ring (paper Appendix, eqs. A1–A6).

Louchet, F., *Modeling a fluid to solid phase transition in snow weak-layers*, Appendix.

Below τ* the collapsed zone of radius ``Λ = V t`` (V the speed of the collapse wave) clots
from its centre after a delay Δt: a clotted disk of radius ``r`` is surrounded by a ring of
still-fluid weak layer of width ``Λ − r``, mechanically a shear crack. The ring is embedded
in a torus of major radius ``(Λ + r)/2`` and section radius ``(Λ − r)/2`` in which the
elastic energy ``τ²/2E`` per unit volume is stored. A Griffith-like balance between that
energy and the crack opening energy ``γ`` gives a critical radius ``r* ≥ Λ``; since
``r < Λ`` the ring-shaped crack is never unstable and the slope whumpfs without releasing.

Symbols and units: ``Λ`` radius of the collapsed zone (m), ``r`` radius of the clotted disk
(m, ``0 ≤ r ≤ Λ``), ``τ`` shear stress (Pa), ``E`` elastic modulus of the snow (Pa; the
paper writes ``τ²/2E``), ``γ`` free surface energy (J/m²).

Reading of the appendix (documented where it is not literal):

- A2 is written as printed, ``(π²/4)(3r² − 2Λr − Λ²)``, and evaluated in the equal factored
  form ``−(π²/4)(Λ − r)(Λ + 3r)``, which keeps its sign exact near ``r = Λ``.
- A3/A4: ``dW/dr = (τ²/2E) dΩ/dr − 2πγ r`` exactly as printed (``W_1`` elastic, ``W_2``
  crack opening). A4 is A3 set to zero, so the two share one function.
- A5 is the positive root of A4; with the Griffith length ``K = 8Eγ/(πτ²)`` A4 reads
  ``3r² − 2(Λ + K) r − Λ² = 0``, whose roots are ``(Λ + K ± √(4Λ² + 2ΛK + K²))/3``, so
  A5 is consistent with A4. It is evaluated as ``Λ + (K + K(K + 2Λ)/(S + 2Λ))/3`` with
  ``S = √((Λ + K)² + 3Λ²)``, algebraically identical and free of cancellation, so that
  ``r* ≥ Λ`` holds exactly in floating point too.
- The closing remark (elastic energy stored mainly in the lower half of the torus when its
  section is large compared with the slab depth) turns ``8Eγ`` into ``16Eγ``: it halves the
  elastic term of A3–A4. It is the ``storage="lower_half"`` option.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from hazardmap.kernels.blocks import as_float

FloatArray = npt.NDArray[np.floating[Any]]


BoolArray = npt.NDArray[np.bool_]

#: Where the elastic energy of the ring is stored (Appendix, last paragraph): the whole
#: torus (eq. A3 as printed, ``8Eγ`` in A5) or mainly its lower half in the older snow when
#: the torus section is large compared with the slab depth (``16Eγ`` in A5).
EnergyStorage = Literal["full_torus", "lower_half"]

_STORAGE_FACTOR: dict[str, float] = {"full_torus": 1.0, "lower_half": 0.5}


def _storage_factor(storage: EnergyStorage) -> float:
    try:
        return _STORAGE_FACTOR[storage]
    except KeyError:
        raise ValueError(
            f"storage must be one of {sorted(_STORAGE_FACTOR)}, got {storage!r}"
        ) from None


def torus_volume(lambda_m: npt.ArrayLike, r_m: npt.ArrayLike) -> FloatArray:
    """Volume of the torus embedding the fluid ring, eq. (A1).

    ``Ω = 2π² ((Λ − r)/2)² ((Λ + r)/2) = (π²/4)(Λ − r)²(Λ + r)``

    Args:
        lambda_m: radius Λ of the collapsed zone (m).
        r_m: radius r of the clotted disk (m), ``0 ≤ r ≤ Λ``.

    Returns:
        Ω (m³).
    """
    lam = as_float(lambda_m)
    r = as_float(r_m)
    out: FloatArray = 0.25 * np.pi**2 * (lam - r) ** 2 * (lam + r)
    return out


def torus_volume_derivative(lambda_m: npt.ArrayLike, r_m: npt.ArrayLike) -> FloatArray:
    """Change of the torus volume with the clotted radius at fixed Λ, eq. (A2).

    ``dΩ/dr = (π²/4)(3r² − 2Λr − Λ²) = −(π²/4)(Λ − r)(Λ + 3r)``  (≤ 0 for 0 ≤ r ≤ Λ)

    Args:
        lambda_m: radius Λ of the collapsed zone (m).
        r_m: radius r of the clotted disk (m).

    Returns:
        dΩ/dr (m²).
    """
    lam = as_float(lambda_m)
    r = as_float(r_m)
    out: FloatArray = -0.25 * np.pi**2 * (lam - r) * (lam + 3.0 * r)
    return out


def energy_derivative(
    r_m: npt.ArrayLike,
    lambda_m: npt.ArrayLike,
    tau_pa: npt.ArrayLike,
    e_pa: npt.ArrayLike,
    gamma_j_m2: npt.ArrayLike,
    storage: EnergyStorage = "full_torus",
) -> FloatArray:
    """Energy balance of a fluctuation dr of the clotted radius, eqs. (A3)–(A4).

    ``dW/dr = d(W_1 + W_2)/dr = (τ²/2E) dΩ/dr − 2πγ r
    = (π²τ²/8E)(3r² − 2Λr − Λ²) − 2πγ r``;  A4 is ``dW/dr = 0``.

    Args:
        r_m: radius r of the clotted disk (m).
        lambda_m: radius Λ of the collapsed zone (m).
        tau_pa: shear stress τ (Pa).
        e_pa: elastic modulus E (Pa).
        gamma_j_m2: free surface energy γ (J/m²).
        storage: ``"full_torus"`` (as printed) or ``"lower_half"`` (elastic term halved).

    Returns:
        dW/dr (J/m); negative for every ``0 ≤ r < Λ``.
    """
    k = _storage_factor(storage)
    tau = as_float(tau_pa)
    elastic = k * tau * tau / (2.0 * as_float(e_pa)) * torus_volume_derivative(lambda_m, r_m)
    surface: FloatArray = 2.0 * np.pi * as_float(gamma_j_m2) * as_float(r_m)
    return as_float(elastic - surface)


def griffith_length(
    tau_pa: npt.ArrayLike,
    e_pa: npt.ArrayLike,
    gamma_j_m2: npt.ArrayLike,
    storage: EnergyStorage = "full_torus",
) -> FloatArray:
    """Griffith length appearing in eq. (A5).

    ``K = 8Eγ / (πτ²)``  (``16Eγ/(πτ²)`` with ``storage="lower_half"``)

    Args:
        tau_pa: shear stress τ (Pa).
        e_pa: elastic modulus E (Pa).
        gamma_j_m2: free surface energy γ (J/m²).
        storage: ``"full_torus"`` or ``"lower_half"``.

    Returns:
        K (m).
    """
    tau = as_float(tau_pa)
    k = _storage_factor(storage)
    out: FloatArray = 8.0 * as_float(e_pa) * as_float(gamma_j_m2) / (k * np.pi * tau * tau)
    return out


def critical_radius(
    lambda_m: npt.ArrayLike,
    tau_pa: npt.ArrayLike,
    e_pa: npt.ArrayLike,
    gamma_j_m2: npt.ArrayLike,
    storage: EnergyStorage = "full_torus",
) -> FloatArray:
    """Critical "Griffith" radius r*, the positive root of eq. (A4), eq. (A5).

    ``r* = (1/3)(Λ + K + √(4Λ² + 2ΛK + K²))``,  ``K = 8Eγ/(πτ²)``

    Evaluated as ``Λ + (K + K(K + 2Λ)/(S + 2Λ))/3``, ``S = √((Λ + K)² + 3Λ²)``, the same
    number without cancellation (see module docstring).

    Args:
        lambda_m: radius Λ of the collapsed zone (m).
        tau_pa: shear stress τ (Pa).
        e_pa: elastic modulus E (Pa).
        gamma_j_m2: free surface energy γ (J/m²).
        storage: ``"full_torus"`` or ``"lower_half"``.

    Returns:
        r* (m), ``≥ Λ``.
    """
    lam = as_float(lambda_m)
    k = griffith_length(tau_pa, e_pa, gamma_j_m2, storage)
    s = as_float(np.hypot(lam + k, np.sqrt(3.0) * lam))
    out: FloatArray = lam + (k + k * (k + 2.0 * lam) / (s + 2.0 * lam)) / 3.0
    return out


def critical_radius_lower_bound(lambda_m: npt.ArrayLike) -> FloatArray:
    """Lower bound of r* over all E, γ, τ (K → 0), eq. (A6).

    ``r0* = (1/3)(Λ + √(4Λ²)) = Λ``

    Args:
        lambda_m: radius Λ of the collapsed zone (m, ≥ 0).

    Returns:
        r0* (m), equal to Λ.
    """
    lam = as_float(lambda_m)
    out: FloatArray = (lam + np.sqrt(4.0 * lam * lam)) / 3.0
    return out


def ring_is_stable(
    r_m: npt.ArrayLike,
    lambda_m: npt.ArrayLike,
    tau_pa: npt.ArrayLike,
    e_pa: npt.ArrayLike,
    gamma_j_m2: npt.ArrayLike,
    storage: EnergyStorage = "full_torus",
) -> BoolArray:
    """Whether the ring-shaped crack around a clotted disk is stable, Appendix (A5)–(A6).

    ``stable ⇔ r ≤ r*``; the ring is unstable only for ``r > r*`` (positive r² coefficient
    of A4). With ``r ≤ Λ ≤ r*`` (A6) it is stable for every physical ring.

    Args:
        r_m: radius r of the clotted disk (m).
        lambda_m: radius Λ of the collapsed zone (m).
        tau_pa: shear stress τ (Pa).
        e_pa: elastic modulus E (Pa).
        gamma_j_m2: free surface energy γ (J/m²).
        storage: ``"full_torus"`` or ``"lower_half"``.

    Returns:
        Boolean array, True where stable.
    """
    r_star = critical_radius(lambda_m, tau_pa, e_pa, gamma_j_m2, storage)
    stable: BoolArray = np.asarray(as_float(r_m) <= r_star)
    return stable
