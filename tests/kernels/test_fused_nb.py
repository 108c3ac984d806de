"""Compiled strip kernels (issue 13, session 5): numpy's comparison rules, the DEM range."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hazardmap.io.band import ValueStats
from hazardmap.kernels import fused
from hazardmap.kernels import fused_nb as nb


def _around(x: float) -> np.ndarray:
    """float32 values at and beside float32(x) and beside x itself."""
    c = np.float32(x)
    up, down = np.nextafter(c, np.float32(np.inf)), np.nextafter(c, np.float32(-np.inf))
    return np.array([down, c, up, np.nextafter(up, np.float32(np.inf))], np.float32)


@pytest.mark.parametrize(
    "x", [0.05, np.float64(0.05), np.float32(0.05), 20, np.float64(480.1), 480.1, np.int64(3)]
)
def test_compare_value__as_numpy_compares_float32_with_it(x: float) -> None:
    """A Python float is cast to float32 first (NEP 50), a numpy float64 is not."""
    a = _around(float(x))
    v = nb.compare_value(x)
    for op in (np.greater, np.greater_equal, np.less):
        np.testing.assert_array_equal(op(a.astype(np.float64), v), op(a, x), strict=True)


def test_compare_value__python_and_numpy_floats_differ_where_numpy_does() -> None:
    """The case the rule exists for: float32(0.7) < 0.7, so the two thresholds differ."""
    a = np.array([np.float32(0.7)])
    assert np.greater_equal(a, 0.7)[0] and not np.greater_equal(a, np.float64(0.7))[0]
    assert nb.compare_value(0.7) != nb.compare_value(np.float64(0.7))


def _threshold_case(p: fused.ScenarioParams) -> fused.ScenarioArrays:
    """Rows: depths at float32(0.7); columns: slopes at float32(20.3) (both round down)."""
    slope = np.repeat(_around(20.3)[None, :], 4, axis=0)
    depth = np.repeat(_around(0.7)[:, None], 4, axis=1)
    out = fused.allocate_scenario(slope.shape)
    fused.scenario_into(slope, depth, p, out, threads=1)
    return out


def test_scenario_into__thresholds_compare_as_numpy() -> None:
    """Depths, slopes and stresses right at the thresholds: W, F and T as numpy's float32
    comparisons with a Python float (weak: cast to float32) or a numpy float64 give them."""
    slope = np.repeat(_around(20.3)[None, :], 4, axis=0)
    tau = _threshold_case(fused.ScenarioParams(300.0, 480.0, 0.7, 20.3)).shear_stress[1, 1]
    below = float(tau) - float(np.spacing(tau)) / 4  # float32(below) is tau
    results = []
    for conv in (float, np.float64):
        p = fused.ScenarioParams(300.0, conv(below), conv(0.7), conv(20.3))
        out = _threshold_case(p)
        domain = np.greater_equal(out.snow_depth, p.min_depth_m)
        trig = domain & np.greater(out.shear_stress, p.tau_star_pa)
        flat = domain & ~trig & np.less(slope, p.flat_slope_max_deg)
        np.testing.assert_array_equal(out.domain, domain, strict=True)
        np.testing.assert_array_equal(out.triggerable == 1, trig, strict=True)
        np.testing.assert_array_equal(out.flat, flat, strict=True)
        ratio = out.shear_stress / np.float32(p.tau_star_pa)
        np.testing.assert_array_equal(out.stress_ratio.view(np.uint32), ratio.view(np.uint32))
        results.append((domain, trig, flat))
    for weak, strong in zip(*results, strict=True):  # each threshold's two rules differ
        assert not np.array_equal(weak, strong)


def _copied_range(values: np.ndarray) -> ValueStats:
    """Count and range of the finite values as numpy gives them from a copy of those values."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return ValueStats.empty()
    return replace(
        ValueStats.empty(), n_valid=int(finite.size), lo=float(finite.min()), hi=float(finite.max())
    )


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_finite_range__as_value_stats(dtype: type[np.floating]) -> None:
    rng = np.random.default_rng(2)
    z = (rng.normal(1500.0, 400.0, (301, 207))).astype(dtype)
    z[rng.random(z.shape) < 0.1] = np.nan
    z[5, 5], z[9, 100] = np.inf, -np.inf
    ref = _copied_range(z)
    assert fused.finite_range(z, threads=2) == (ref.n_valid, ref.lo, ref.hi)
    nan = np.full((40, 30), np.nan, dtype)
    empty = _copied_range(nan)
    assert fused.finite_range(nan) == (empty.n_valid, empty.lo, empty.hi)


def test_scenario_into__any_array_dtype_as_native_float32() -> None:
    """Big-endian, float64, float16 and row-broadcast inputs (numba takes only native floats):
    the numbers of the same values given as native float32 depths and float64 τ*."""
    rng = np.random.default_rng(6)
    slope = rng.uniform(0.0, 60.0, (30, 17)).astype(np.float32)
    depth = rng.uniform(0.0, 0.9, slope.shape)
    depth[3, 3] = np.nan
    tau = rng.uniform(300.0, 700.0, slope.shape).astype(np.float16)

    def run(d: object, t: object) -> fused.ScenarioArrays:
        out = fused.allocate_scenario(slope.shape)
        fused.scenario_into(slope, d, fused.ScenarioParams(300.0, t), out, threads=2)  # type: ignore[arg-type]
        return out

    want = run(depth.astype(np.float32), tau.astype(np.float64))
    for d, t in ((depth.astype(">f8"), tau), (depth.astype(">f4"), tau.astype(">f8"))):
        got = run(d, t)
        for name in ("snow_depth", "slab_thickness", "shear_stress", "stress_ratio"):
            a, b = getattr(got, name), getattr(want, name)
            np.testing.assert_array_equal(a.view(np.uint32), b.view(np.uint32), err_msg=name)
        for name in ("triggerable", "domain", "flat"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    row = run(depth[0].astype(np.float32), 480.0)  # one row of depths for every row
    full = run(np.repeat(depth[:1].astype(np.float32), slope.shape[0], axis=0), 480.0)
    np.testing.assert_array_equal(
        row.shear_stress.view(np.uint32), full.shear_stress.view(np.uint32)
    )


def test_finite_range__clean_strips_and_strips_with_nodata() -> None:
    """Strips without nodata take the vectorised path, the others the compiled loop: the
    same count and range as the copied values, whatever the mix."""
    rng = np.random.default_rng(3)
    z = rng.normal(1500.0, 400.0, (1200, 300)).astype(np.float32)
    assert 1200 > 2 * (fused.STRIP_CELLS // 300)  # three strips
    clean = _copied_range(z)
    assert fused.finite_range(z, threads=2) == (clean.n_valid, clean.lo, clean.hi)
    z[3, 7], z[1100, 0], z[1150, 299] = np.nan, np.inf, -np.inf  # the middle strip clean
    z[20, 20], z[600, 5] = -5000.0, 9000.0  # the minimum with nodata, the maximum without
    ref = _copied_range(z)
    assert fused.finite_range(z, threads=2) == (ref.n_valid, ref.lo, ref.hi)
    assert fused.finite_range(np.empty((4, 0), np.float32)) == (0, np.inf, -np.inf)


def test_finite_range__integer_and_big_endian_grids() -> None:
    z = np.arange(600, dtype=np.int16).reshape(20, 30)
    assert fused.finite_range(z) == (600, 0.0, 599.0)
    zb = (z.astype(np.float64) - 7.5).astype(">f8")
    zb[0, 0] = np.nan
    ref = _copied_range(zb)
    assert fused.finite_range(zb) == (ref.n_valid, ref.lo, ref.hi)
