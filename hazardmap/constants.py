"""Physical constants and the paper's calibration values.

Source of the calibration: Louchet, "Modeling a fluid to solid phase transition in snow
weak-layers. Application to slab avalanche release" (``shared/paper``), section 3.3.
"""

from __future__ import annotations

#: Gravitational acceleration (m s⁻²). The paper's numbers (τ* ≈ 480 Pa from a 30 cm slab on
#: 33°, critical depth ≈ 33 cm) are reproduced with g = 9.81.
G_M_S2 = 9.81

#: Slab density of the paper's worked example (kg m⁻³), section 3.3 / Fig. 3.
PAPER_DENSITY_KG_M3 = 300.0

#: Critical weak-layer shear stress of the paper's calibration (Pa), section 3.3:
#: τ* ≈ ρ g h sin α with ρ = 300 kg m⁻³, h ≈ 0.30 m, α ≈ 33°.
PAPER_TAU_STAR_PA = 480.0
