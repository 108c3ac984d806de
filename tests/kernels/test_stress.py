"""Eq. 13 shear stress and the paper's Fig. 3 numbers (ρ 300 kg/m³, τ* 480 Pa)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hazardmap.constants import G_M_S2
from hazardmap.kernels import stress


def test_shear_stress__closed_form_of_eq_13() -> None:
    slope = np.array([0.0, 10.0, 33.0, 45.0, 60.0, 89.0])
    tau = stress.shear_stress(0.4, slope, 300.0)
    expected = 300.0 * G_M_S2 * 0.4 * np.sin(np.radians(slope)) * np.cos(np.radians(slope))
    np.testing.assert_allclose(tau, expected, rtol=1e-6, atol=1e-4)
    # eq. 13 written with the slope-normal thickness h = h_par cos(alpha): tau = rho g h sin(alpha)
    h = stress.slab_thickness(0.4, slope)
    np.testing.assert_allclose(tau, 300.0 * G_M_S2 * h * np.sin(np.radians(slope)), rtol=1e-5)


def test_shear_stress__paper_calibration_gives_about_480_pa() -> None:
    # Section 3.3: alpha ≈ 33°, slab h ≈ 30 cm (slope-normal), rho 300 → tau* ≈ 480 Pa.
    tau = 300.0 * G_M_S2 * 0.30 * np.sin(np.radians(33.0))
    assert abs(tau - 480.0) < 2.0


def test_fig3__critical_vertical_depth_is_0_326_m() -> None:
    # Maximum of tau over slopes is at 45°: rho g h / 2 = tau* → h = 2 tau*/(rho g).
    depths = np.arange(0.30, 0.35, 1e-4)
    triggers = stress.shear_stress(depths, 45.0, 300.0) > 480.0
    h_crit = depths[np.argmax(triggers)]
    assert abs(h_crit - 0.326) < 5e-4
    assert not (stress.shear_stress(0.30, np.arange(0, 90, 0.1), 300.0) > 480).any()


def test_fig3__40_cm_triggers_from_27_3_to_62_7_degrees() -> None:
    slopes = np.arange(0.0, 90.0, 0.01)
    above = slopes[stress.shear_stress(0.40, slopes, 300.0) > 480.0]
    assert abs(above.min() - 27.3) < 0.05 and abs(above.max() - 62.7) < 0.05
    integer = np.arange(0, 90)
    trig = integer[stress.shear_stress(0.40, integer.astype(float), 300.0) > 480.0]
    np.testing.assert_array_equal(trig, np.arange(28, 63))


def test_stress_ratio__is_tau_over_tau_star() -> None:
    np.testing.assert_allclose(stress.stress_ratio(np.array([240.0, 960.0]), 480.0), [0.5, 2.0])


@given(d1=st.floats(0, 5), d2=st.floats(0, 5), slope=st.floats(0, 89.9))
def test_shear_stress__increases_with_depth(d1: float, d2: float, slope: float) -> None:
    lo, hi = sorted((d1, d2))
    assert stress.shear_stress(lo, slope, 300.0) <= stress.shear_stress(hi, slope, 300.0)
