"""Compiled strip kernels of :mod:`hazardmap.kernels.fused` (issue 13, session 5).

Each function is one pass over a strip of a few rows, with the float32 operations of the
numpy strips it replaces in the same order, so the same bits: + − × ÷ and a float64 square
root are IEEE-exact in numba as in numpy (no fast-math: no reassociation, no contraction into
fused multiply-adds). Constants are float32 globals (a Python literal would be float64 in
numba and promote the arithmetic). The transcendental functions (arctan, arctan2, sin, cos)
stay numpy's: its float32 loops and numba's libm calls differ in the last bits.

Comparisons against a threshold are done in float64 with the threshold numpy would compare
with: a Python float is cast to float32 first (NEP 50: it is "weak"), a numpy float64 is not
(:func:`compare_value`); a float32 compared with either is exact in float64.

``nogil=True``: the thread pool of ``fused.run_strips`` runs strips side by side;
``cache=True``: compiled once per install (``__pycache__``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit, types
from numba.extending import overload

F32 = npt.NDArray[np.float32]

_TWO = np.float32(2.0)
_MINUS4 = np.float32(-4.0)
_ZERO = np.float32(0.0)
_D360 = np.float32(360.0)
_NAN = np.float32(np.nan)
_INF = np.float32(np.inf)
_U255 = np.uint8(255)
_U0 = np.uint8(0)
_U1 = np.uint8(1)


def compare_value(x: Any) -> float:
    """The float64 value that ``f32_array OP x`` compares with in numpy (OP: < <= > >=)."""
    if isinstance(x, bool | int | float) and not isinstance(x, np.generic):
        return float(np.float32(x))  # a Python scalar is weak: cast to the array's float32
    return float(np.asarray(x))  # a numpy scalar keeps its dtype (float32 is exact in f64)


def _cell(x: Any, i: int, j: int) -> Any:
    """``x[i, j]`` of a per-cell array, or the scalar itself (compiled by the overload)."""
    return x if np.ndim(x) == 0 else x[i, j]


@overload(_cell)
def _cell_impl(x: Any, i: Any, j: Any) -> Any:
    def per_cell(x: Any, i: Any, j: Any) -> Any:
        return x[i, j]

    def scalar(x: Any, i: Any, j: Any) -> Any:
        return x

    return per_cell if isinstance(x, types.Array) else scalar


def _finite(x: Any, i: int, j: int) -> bool:
    """Whether a per-cell value is finite; a scalar (not checked per cell) always is."""
    return True if np.ndim(x) == 0 else bool(np.isfinite(x[i, j]))


@overload(_finite)
def _finite_impl(x: Any, i: Any, j: Any) -> Any:
    def per_cell(x: Any, i: Any, j: Any) -> Any:
        return np.isfinite(x[i, j])

    def scalar(x: Any, i: Any, j: Any) -> Any:
        return True

    return per_cell if isinstance(x, types.Array) else scalar


def _compare(x: Any, scalar: float, i: int, j: int) -> float:
    """The float64 threshold at a cell: the per-cell value, or the scalar's ``compare_value``."""
    return scalar if np.ndim(x) == 0 else float(x[i, j])


@overload(_compare)
def _compare_impl(x: Any, scalar: Any, i: Any, j: Any) -> Any:
    def per_cell(x: Any, scalar: Any, i: Any, j: Any) -> Any:
        return np.float64(x[i, j])

    def given(x: Any, scalar: Any, i: Any, j: Any) -> Any:
        return scalar

    return per_cell if isinstance(x, types.Array) else given


@njit(nogil=True, cache=True)
def neg_gradient(zp: F32, den_x: F32, den_y: F32, rt: F32, ngx: F32, ngy: F32) -> None:
    """−gx and −gy (Horn) of the rows of a padded strip ``zp`` (h + 2, nx + 2).

    ``den_x``: float32 2Δx per row of ``zp``; ``den_y``: float32 −8Δy per output row;
    ``rt``: scratch (h + 2, nx). As the numpy strip: rt = (z[c+1] − z[c−1]) / 2Δx per row,
    −gx = ((rt[r−1] + 2 rt[r]) + rt[r+1]) / −4, −gy = ((d[c−1] + 2 d[c]) + d[c+1]) / −8Δy with
    d = z[r−1] − z[r+1]; NaN where the centre is NaN.
    """
    h, nx = ngx.shape
    for r in range(h + 2):
        d = den_x[r]
        for j in range(nx):
            rt[r, j] = (zp[r, j + 2] - zp[r, j]) / d
    for i in range(h):
        dy = den_y[i]
        for j in range(nx):
            ngx[i, j] = ((rt[i, j] + rt[i + 1, j] * _TWO) + rt[i + 2, j]) / _MINUS4
            a = zp[i, j] - zp[i + 2, j]
            b = zp[i, j + 1] - zp[i + 2, j + 1]
            c = zp[i, j + 2] - zp[i + 2, j + 2]
            ngy[i, j] = ((a + b * _TWO) + c) / dy
        for j in range(nx):
            if np.isnan(zp[i + 1, j + 1]):
                ngx[i, j] = _NAN
                ngy[i, j] = _NAN


@njit(nogil=True, cache=True)
def hypot_flat(ngx: F32, ngy: F32, norm: F32, flat: npt.NDArray[np.bool_]) -> None:
    """|∇z| as glibc's ``hypotf`` (a float64 square root; infinite where a component is) and
    the flat cells (|∇z| = 0)."""
    h, nx = ngx.shape
    for i in range(h):
        for j in range(nx):
            a, b = ngx[i, j], ngy[i, j]
            if np.isinf(a) or np.isinf(b):
                v = _INF
            else:
                x, y = np.float64(a), np.float64(b)
                v = np.float32(math.sqrt(x * x + y * y))
            norm[i, j] = v
            flat[i, j] = v == _ZERO


@njit(nogil=True, cache=True)
def slope_aspect_degrees(
    slope: F32, aspect: F32, flat: npt.NDArray[np.bool_], degrees: np.float32
) -> None:
    """Radians to degrees in place; aspect into [0, 360), NaN where flat."""
    h, nx = slope.shape
    for i in range(h):
        for j in range(nx):
            slope[i, j] = slope[i, j] * degrees
            a = aspect[i, j] * degrees
            if a < _ZERO:
                a = a + _D360  # the numpy strip's a − (0 − 360): the same bits
            if a >= _D360:
                a = a - _D360
            if flat[i, j]:
                a = _NAN
            aspect[i, j] = a


@njit(nogil=True, cache=True)
def trig_arguments(slope: F32, radians: np.float32, two_alpha: F32, alpha: F32) -> None:
    """(2 · slope) · π/180 and slope · π/180 (float32), the arguments of sin 2α and cos α."""
    h, nx = slope.shape
    for i in range(h):
        for j in range(nx):
            s = slope[i, j]
            two_alpha[i, j] = (s * _TWO) * radians
            alpha[i, j] = s * radians


@njit(nogil=True, cache=True)
def scenario_cells(
    slope: F32,
    depth: Any,
    tau_star: Any,
    thresholds: tuple[float, float, float, np.float32],
    sin2a: F32,
    cos_a: F32,
    out: tuple[F32, F32, F32, F32, npt.NDArray[np.uint8], Any, Any],
) -> None:
    """Depth, h, τ, τ/τ*, T flag, W and F of a strip (``fused.scenario_into``'s cells).

    ``depth``: float32 scalar or per-cell array (cast to float32); ``tau_star``: float32
    scalar (τ* as float32) or per-cell array; ``thresholds``: (min depth, flat slope
    maximum, τ* of a scalar, as :func:`compare_value`s) and ρ g / 2 (float32).
    """
    min_depth, flat_max, tau_cmp, half_rho_g = thresholds
    depth_out, slab, shear, ratio, trig_out, domain, flat = out
    h, nx = slope.shape
    for i in range(h):
        for j in range(nx):
            s = slope[i, j]
            d = np.float32(_cell(depth, i, j))
            t = _cell(tau_star, i, j)
            valid = np.isfinite(s) and np.isfinite(d) and _finite(tau_star, i, j)
            if not valid:
                d = _NAN
            depth_out[i, j] = d
            tau = (d * half_rho_g) * sin2a[i, j]
            shear[i, j] = tau
            ratio[i, j] = tau / np.float32(t)
            slab[i, j] = d * cos_a[i, j]
            w = np.float64(d) >= min_depth
            trig = w and np.float64(tau) > _compare(tau_star, tau_cmp, i, j)
            domain[i, j] = w
            flat[i, j] = w and not trig and np.float64(s) < flat_max
            trig_out[i, j] = (_U255 if not valid else _U0) | (_U1 if trig else _U0)


@njit(nogil=True, cache=True)
def class_cells(
    flag: npt.NDArray[np.uint8],
    domain: Any,
    flat: Any,
    labels: Any,
    hit: npt.NDArray[np.bool_],
    remote: npt.NDArray[np.uint8],
    hazard: npt.NDArray[np.uint8],
) -> None:
    """Remote-trigger flag and hazard class of a strip (``fused.classes_into``'s cells):
    R = F ∧ hit[label], 255 where the T flag is; class = W + R + 2T | 255 where not valid."""
    h, nx = flag.shape
    for i in range(h):
        for j in range(nx):
            f = flag[i, j]
            bad = _U255 if f == _U255 else _U0
            rem = _U1 if flat[i, j] and hit[labels[i, j]] else _U0
            t = _U1 if f == _U1 else _U0
            w = _U1 if domain[i, j] else _U0
            remote[i, j] = bad | rem
            hazard[i, j] = np.uint8(w + rem + t + t) | bad


@njit(nogil=True, cache=True)
def mark_hits(
    labels: Any, flag: npt.NDArray[np.uint8], hit: npt.NDArray[np.bool_], marked: int
) -> int:
    """hit[label] = True for every cell whose T flag is 1; returns ``marked`` (labels 1..n
    already True in ``hit``) plus the labels it marks, and stops once all n are marked."""
    n = hit.shape[0] - 1
    h, nx = flag.shape
    for i in range(h):
        if marked >= n:
            return marked
        for j in range(nx):
            if flag[i, j] == _U1:
                lab = labels[i, j]
                if lab > 0 and not hit[lab]:
                    hit[lab] = True
                    marked += 1
    return marked


@njit(nogil=True, cache=True)
def finite_range(values: Any) -> tuple[int, float, float]:
    """Number, minimum and maximum of the finite values of a 2-D block (0, inf, −inf if none)."""
    n, lo, hi = 0, np.inf, -np.inf
    h, nx = values.shape
    for i in range(h):
        for j in range(nx):
            v = values[i, j]
            if np.isfinite(v):
                n += 1
                lo = min(lo, np.float64(v))
                hi = max(hi, np.float64(v))
    return n, lo, hi


@njit(nogil=True, cache=True)
def _remainder(x: Any, m: Any) -> Any:
    """numpy's ``x % m`` of floats (m > 0): ``x − m`` for x in [m, 2m), ``x`` in [0, m) (both
    exact, as fmod), else fmod with m added to a negative remainder (+0.0 for none)."""
    if x >= 0 and x < m + m:
        return x - m if x >= m else x
    r = np.fmod(x, m)
    if r != 0:
        if r < 0:
            r += m
    else:
        r = m - m  # +0.0 (numpy's copysign(0, m)), in m's type
    return r


@njit(nogil=True, cache=True)
def trigger_bins(
    trig: Any, aspect: Any, elev: Any, area: Any, consts: Any
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], int]:
    """Triggerable area (m²) per aspect octant and per elevation band of a block.

    As ``statistics.trigger_sums`` did it in numpy: octant ⌊((aspect + 22.5) mod 360) / 45⌋
    and band ⌊elev / band⌋ in the layers' float type (``consts``: 22.5, 360, 45 and the band
    width in that type), each bin summing its cells' ``area`` in row order (float64, as
    ``np.bincount`` with weights); cells without a finite octant or elevation are left out.
    Returns the 8 octant sums, the band sums (bins without cells are 0) and the first band
    (the bands span the block's finite elevations: ⌊e / band⌋ grows with e).
    """
    c225, c360, c45, band_m = consts
    h, nx = trig.shape
    found, lo, hi = False, elev[0, 0], elev[0, 0]  # lo, hi in the elevations' type
    for i in range(h):
        for j in range(nx):
            e = elev[i, j]
            if np.isfinite(e):
                if not found:
                    found, lo, hi = True, e, e
                lo, hi = min(lo, e), max(hi, e)
    first = np.int64(np.floor(lo / band_m)) if found else np.int64(0)
    last = np.int64(np.floor(hi / band_m)) if found else np.int64(-1)
    octants = np.zeros(8, np.float64)
    bands = np.zeros(last - first + 1, np.float64)
    for i in range(h):
        for j in range(nx):
            if not trig[i, j]:
                continue
            w = np.float64(area[i, j])
            k = np.floor(_remainder(aspect[i, j] + c225, c360) / c45)
            if k >= 0 and k < 8:  # False for NaN
                octants[int(k)] += w
            e = elev[i, j]
            if np.isfinite(e):
                bands[np.int64(np.floor(e / band_m)) - first] += w
    return octants, bands, int(first)


@njit(nogil=True, cache=True)
def shade_cells(ngx: F32, ngy: F32, sun: tuple[float, float, float, float], out: F32) -> None:
    """Hillshade of a strip from −gx, −gy (``fused_shade.hillshade_into``'s cells), with the
    numpy strip's operations and types: norm = √((1 + gx²) + gy²) in float32, then
    ((sin φ + (−gx) sin θ cos φ) + (−gy) cos θ cos φ) / norm in float64, clipped to [0, 1]
    as ``np.clip`` (NaN and −0 kept) and rounded to float32. ``sun``: sin φ, cos φ, sin θ,
    cos θ (float64)."""
    sin_alt, cos_alt, sin_az, cos_az = sun
    one = np.float32(1.0)
    h, nx = ngx.shape
    for i in range(h):
        for j in range(nx):
            a, b = ngx[i, j], ngy[i, j]
            norm = np.float32(math.sqrt((a * a + one) + b * b))
            s = sin_alt + (np.float64(a) * sin_az) * cos_alt
            s = (s + (np.float64(b) * cos_az) * cos_alt) / np.float64(norm)
            if s < 0.0:
                s = np.float64(0.0)
            if s > 1.0:
                s = np.float64(1.0)
            out[i, j] = np.float32(s)
