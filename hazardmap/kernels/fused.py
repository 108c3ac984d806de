"""Fused block kernels: terrain, eq. 13 stress, flags and classes in one pass per row strip.

Bit-identical to the one-quantity kernels (``kernels.terrain``, ``kernels.stress``,
``kernels.connectivity``, ``kernels.classification``, as ``fields.hazard`` chains them):
each strip of a few rows runs the same float32 operations in the same order — numpy ufuncs
with ``out=`` into the caller's preallocated arrays or per-thread scratch buffers, or
cheaper operations proven to give the same bits (``degrees`` is one multiplication by
float32 180/π; glibc's ``hypotf`` is a float64 sqrt; ``where`` is exact arithmetic). No
full-grid temporaries, no ``astype`` copies; strips run in a thread pool (numpy releases the
GIL). The terrain is computed once; each scenario reruns :func:`scenario_into`, the labels
of W (:func:`label_components`, scipy) and :func:`classes_into`. Only NaN's sign bit may
differ (NaN is nodata either way). numpy, not numba: numpy's float32 trigonometry runs
AVX-512 loops (~0.5 ns a value), numba scalar libm (~13 ns, other last bits). A block may
carry a one-cell halo on any side (:class:`Halo`); a side without one is the grid's edge,
extrapolated as ``gdaldem -compute_edges`` (``terrain.horn_gradient_padded``).
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import product
from typing import Any

import numpy as np
import numpy.typing as npt

from hazardmap.constants import G_M_S2
from hazardmap.kernels.blocks import per_row_spacing

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
U8 = npt.NDArray[np.uint8]
Bool = npt.NDArray[np.bool_]
Spacing = float | npt.NDArray[np.floating]
Param = float | npt.NDArray[np.floating]

#: Cells per strip: large enough that numpy's per-call cost (~1 µs) is small, small enough
#: that a strip's scratch arrays (~6 MB) stay in cache.
STRIP_CELLS = 131072

#: Value of the uint8 flag layers where the cell is not valid (``FLAG_NODATA``).
NODATA_U8 = 255

_ROW_WEIGHTS = np.array([1.0, 2.0, 1.0])
_NAN32 = np.float32(np.nan)
_DEG360 = np.float32(360.0)
#: ``np.degrees``/``np.radians`` of float32 are one multiplication by these float32 constants
#: (numpy's ``x * (180.0f / NPY_PIf)``); multiplying is ten times faster than the ufuncs.
DEGREES = np.float32(180.0) / np.float32(np.pi)
RADIANS = np.float32(np.pi) / np.float32(180.0)


@dataclass(frozen=True)
class Halo:
    """Sides of a block that carry a one-cell halo of real cells (else: the grid's edge)."""

    top: bool = False
    bottom: bool = False
    left: bool = False
    right: bool = False


NO_HALO = Halo()


def usable_threads() -> int:
    """Cores this process may run on."""
    has_affinity = hasattr(os, "sched_getaffinity")  # Linux
    return len(os.sched_getaffinity(0)) if has_affinity else os.cpu_count() or 1


def run_strips(
    fn: Callable[[int, int], None], nrows: int, ncols: int, threads: int | None = None
) -> None:
    """Call ``fn(r0, r1)`` on row strips of :data:`STRIP_CELLS` cells, in a thread pool."""
    step = max(1, STRIP_CELLS // max(ncols, 1))
    strips = [(r0, min(nrows, r0 + step)) for r0 in range(0, nrows, step)]
    workers = min(threads or usable_threads(), len(strips))
    if workers <= 1:
        for r0, r1 in strips:
            fn(r0, r1)
        return
    with ThreadPoolExecutor(workers) as pool:
        list(pool.map(lambda s: fn(*s), strips))


_local = threading.local()


def _scratch(name: str, shape: tuple[int, ...], dtype: type[np.generic]) -> npt.NDArray[Any]:
    """A per-thread work array (reused between strips: no fresh pages per strip)."""
    bufs: dict[tuple[str, str], npt.NDArray[Any]] = _local.__dict__.setdefault("bufs", {})
    key = (name, np.dtype(dtype).str)
    size = math.prod(shape)
    buf = bufs.get(key)
    if buf is None or buf.size < size:
        buf = bufs[key] = np.empty(size, dtype)
    return buf[:size].reshape(shape)


@dataclass(frozen=True)
class _Block:
    """Geometry of a block with halo: output cell (r, c) is ``z[oy + r, ox + c]``."""

    z: npt.NDArray[np.floating]
    dx: F64  #: cell width (m) per row of z
    dy: F64  #: cell height (m) per row of z
    halo: Halo
    oy: int
    ox: int
    ny: int
    nx: int
    uniform_dx: bool  #: one cell width for every row
    uniform_dy: bool


def _block(z: npt.NDArray[np.floating], dx_m: Spacing, dy_m: Spacing, halo: Halo) -> _Block:
    if z.ndim != 2:
        raise ValueError(f"z must be 2-D, got shape {z.shape}")
    oy, ox = int(halo.top), int(halo.left)
    ny, nx = z.shape[0] - oy - int(halo.bottom), z.shape[1] - ox - int(halo.right)
    if ny < 2 or nx < 2:
        raise ValueError(f"a block needs at least 2×2 cells besides its halo, got {z.shape}")
    dx, dy = (per_row_spacing(d, z.shape[0], n) for d, n in ((dx_m, "dx_m"), (dy_m, "dy_m")))
    same_dx, same_dy = bool(np.all(dx == dx[0])), bool(np.all(dy == dy[0]))
    return _Block(z, dx, dy, halo, oy, ox, ny, nx, same_dx, same_dy)


def _padded_strip(b: _Block, r0: int, r1: int) -> F32:
    """Output rows r0..r1−1 with one row/column around, missing ones extrapolated (float32).

    As ``np.pad(..., mode="reflect", reflect_type="odd")`` on the whole grid: first the
    missing rows over the columns present, then the missing columns over every row.
    """
    h, (nrow_z, ncol_z) = r1 - r0, b.z.shape
    zp = _scratch("zp", (h + 2, b.nx + 2), np.float32)
    zr0, zc0 = b.oy + r0 - 1, b.ox - 1  # z index of zp[0, 0]
    lo_r, hi_r = max(zr0, 0), min(zr0 + h + 2, nrow_z)
    lo_c, hi_c = max(zc0, 0), min(zc0 + b.nx + 2, ncol_z)
    zp[lo_r - zr0 : hi_r - zr0, lo_c - zc0 : hi_c - zc0] = b.z[lo_r:hi_r, lo_c:hi_c]
    cols = slice(lo_c - zc0, hi_c - zc0)
    if zr0 < 0:
        zp[0, cols] = np.float32(2.0) * zp[1, cols] - zp[2, cols]
    if zr0 + h + 2 > nrow_z:
        zp[-1, cols] = np.float32(2.0) * zp[-2, cols] - zp[-3, cols]
    if zc0 < 0:
        zp[:, 0] = np.float32(2.0) * zp[:, 1] - zp[:, 2]
    if zc0 + b.nx + 2 > ncol_z:
        zp[:, -1] = np.float32(2.0) * zp[:, -2] - zp[:, -3]
    return zp


def _corner_gradient(zp: F32, dx3: F64, dy: float, left: bool) -> tuple[float, float]:
    """Gradient at a grid corner from its 3×3 padded window, as ``gdaldem -compute_edges``."""
    w = np.array(zp, dtype=np.float64)
    w[:, 0 if left else 2] = w[:, 1]  # the outside column replicates the edge column
    per_row = (w[:, 2] - w[:, 0]) / (2.0 * dx3)
    return float((per_row @ _ROW_WEIGHTS) / 4.0), float(((w[0] - w[2]) @ _ROW_WEIGHTS) / (8.0 * dy))


def _fix_corners(b: _Block, zp: F32, r0: int, r1: int, ngx: F32, ngy: F32) -> None:
    """Overwrite the (negated) gradient at the grid's corners in strip r0..r1−1."""
    h = b.halo
    rows = [r for r, halo in ((0, h.top), (b.ny - 1, h.bottom)) if not halo and r0 <= r < r1]
    cols = [(c, c == 0) for c, halo in ((0, h.left), (b.nx - 1, h.right)) if not halo]
    for row, (col, left) in product(rows, cols):
        k = row - r0
        zrows = np.clip(np.arange(b.oy + row - 1, b.oy + row + 2), 0, b.z.shape[0] - 1)
        window, dy = zp[k : k + 3, col : col + 3], float(b.dy[b.oy + row])
        cx, cy = _corner_gradient(window, b.dx[zrows], dy, left)
        ngx[k, col], ngy[k, col] = -cx, -cy


def _neg_gradient_strip(b: _Block, r0: int, r1: int) -> tuple[F32, F32]:
    """Minus the Horn gradient (−gx, −gy; m/m) of output rows r0..r1−1 (scratch arrays).

    Aspect needs atan2(−gx, −gy), slope does not mind the sign; dividing by −4 (−8Δy) gives
    exactly −gx (−gy): IEEE rounding is symmetric in sign.
    """
    h = r1 - r0
    zp = _padded_strip(b, r0, r1)
    zrows = np.clip(np.arange(b.oy + r0 - 1, b.oy + r1 + 1), 0, b.z.shape[0] - 1)
    den_x = (2.0 * b.dx[zrows].reshape(-1, 1)).astype(np.float32)
    den_y = -(8.0 * b.dy[b.oy + r0 : b.oy + r1].reshape(-1, 1)).astype(np.float32)
    rt = _scratch("rt", (h + 2, b.nx), np.float32)
    np.subtract(zp[:, 2:], zp[:, :-2], out=rt)
    # one divisor per row: a scalar divide is 4× faster than a broadcast one, same numbers
    np.divide(rt, den_x[0, 0] if b.uniform_dx else den_x, out=rt)
    gx = _scratch("gx", (h, b.nx), np.float32)
    np.multiply(rt[1:-1], 2.0, out=gx)
    np.add(rt[:-2], gx, out=gx)
    np.add(gx, rt[2:], out=gx)
    np.divide(gx, np.float32(-4.0), out=gx)
    dzy = _scratch("dzy", (h, b.nx + 2), np.float32)
    np.subtract(zp[:-2], zp[2:], out=dzy)
    gy = _scratch("gy", (h, b.nx), np.float32)
    np.multiply(dzy[:, 1:-1], 2.0, out=gy)
    np.add(dzy[:, :-2], gy, out=gy)
    np.add(gy, dzy[:, 2:], out=gy)
    np.divide(gy, den_y[0, 0] if b.uniform_dy else den_y, out=gy)
    centre = zp[1:-1, 1:-1]
    if np.isnan(np.add.reduce(centre, axis=None)):  # a NaN centre (rare): one sum tells
        centre_nan = _scratch("mask", (h, b.nx), np.bool_)
        np.isnan(centre, out=centre_nan)
        np.copyto(gx, _NAN32, where=centre_nan)
        np.copyto(gy, _NAN32, where=centre_nan)
    _fix_corners(b, zp, r0, r1, gx, gy)
    return gx, gy


def _hypot(gx: F32, gy: F32, out: F32) -> None:
    """``np.hypot`` of float32 as glibc's ``hypotf``: ``(float) sqrt((double) x² + (double) y²)``.

    Half the cost of numpy's scalar loop, same bits (tests); an infinite component (where
    ``hypot(inf, nan) = inf``) falls back to ``np.hypot``.
    """
    x = _scratch("x64", gx.shape, np.float64)
    y = _scratch("y64", gx.shape, np.float64)
    np.copyto(x, gx)
    np.copyto(y, gy)
    np.multiply(x, x, out=x)
    np.multiply(y, y, out=y)
    np.add(x, y, out=x)
    total = np.add.reduce(x, axis=None)
    if not np.isfinite(total) and (np.isinf(total) or np.isinf(gx).any() or np.isinf(gy).any()):
        np.hypot(gx, gy, out=out)  # an infinite component (or an overflowing sum)
        return
    np.sqrt(x, out=x)
    np.copyto(out, x, casting="same_kind")


def _slope_aspect_strip(ngx: F32, ngy: F32, slope: F32, aspect: F32) -> None:
    """Slope (degrees) and aspect (degrees from north, NaN where flat) from −∇z of a strip."""
    flat = _scratch("flat", ngx.shape, np.bool_)
    _hypot(ngx, ngy, slope)
    np.equal(slope, 0, out=flat)  # |∇z| = 0 exactly where gx = gy = 0 (no underflow in f64)
    np.arctan(slope, out=slope)
    np.multiply(slope, DEGREES, out=slope)
    np.arctan2(ngx, ngy, out=aspect)
    np.multiply(aspect, DEGREES, out=aspect)
    # where(az < 0, az + 360, az), then where(az >= 360, az − 360, az) without a masked
    # loop: az − (0 − 360·m) and az − 360·m, since x − (+0) is x bit for bit (also −0).
    mask = _scratch("mask", ngx.shape, np.bool_)
    shift = _scratch("shift", ngx.shape, np.float32)
    np.less(aspect, 0, out=mask)
    np.multiply(mask, _DEG360, out=shift)
    np.subtract(np.float32(0.0), shift, out=shift)
    np.subtract(aspect, shift, out=aspect)
    np.greater_equal(aspect, 360.0, out=mask)
    np.multiply(mask, _DEG360, out=shift)
    np.subtract(aspect, shift, out=aspect)
    if flat.any():
        np.copyto(aspect, _NAN32, where=flat)


def terrain_into(
    z: npt.NDArray[np.floating],
    dx_m: Spacing,
    dy_m: Spacing,
    slope_out: F32,
    aspect_out: F32,
    halo: Halo = NO_HALO,
    threads: int | None = None,
) -> None:
    """Slope and aspect (degrees, float32) of a block, into ``slope_out``/``aspect_out``.

    As ``slope_from_gradient``/``aspect_from_gradient`` of ``terrain.horn_gradient``
    (``edges="extrapolate"``) on a whole grid, or of ``horn_gradient_padded`` on a dask
    block with the same halo. ``z``: elevation (m; NaN nodata; other floats than float32 are
    cast per strip) with a halo on the sides ``halo`` names; ``dx_m``/``dy_m``: cell sizes
    (m), a float or one per row of ``z``; outputs: float32, ``z``'s shape without the halo
    (aspect clockwise from north, NaN where flat); ``threads``: default the usable cores.
    """
    b = _block(z, dx_m, dy_m, halo)
    for name, arr in (("slope_out", slope_out), ("aspect_out", aspect_out)):
        if arr.shape != (b.ny, b.nx) or arr.dtype != np.float32:
            raise ValueError(f"{name} must be float32 of shape {(b.ny, b.nx)}, got {arr.shape}")

    def strip(r0: int, r1: int) -> None:
        ngx, ngy = _neg_gradient_strip(b, r0, r1)
        _slope_aspect_strip(ngx, ngy, slope_out[r0:r1], aspect_out[r0:r1])

    run_strips(strip, b.ny, b.nx, threads)


@dataclass(frozen=True)
class ScenarioArrays:
    """Per-scenario outputs of :func:`scenario_into` (all of one shape)."""

    snow_depth: F32  #: vertical depth h_∥ (m), NaN where not valid
    slab_thickness: F32  #: slope-normal thickness h = h_∥ cos α (m)
    shear_stress: F32  #: eq. 13 τ (Pa)
    stress_ratio: F32  #: τ/τ*
    triggerable: U8  #: 1 where τ > τ* in W, 0 elsewhere, 255 where not valid
    domain: Bool  #: collapse domain W (depth ≥ min depth), the mask to label
    flat: Bool  #: flat collapse zones F = W ∧ ¬T ∧ slope < flat maximum


def allocate_scenario(shape: tuple[int, int]) -> ScenarioArrays:
    """Uninitialised output arrays for :func:`scenario_into`."""

    a, b, c, d = (np.empty(shape, np.float32) for _ in range(4))
    return ScenarioArrays(
        a, b, c, d, np.empty(shape, np.uint8), np.empty(shape, bool), np.empty(shape, bool)
    )


@dataclass(frozen=True)
class ScenarioParams:
    """Physical parameters of one scenario (SI units)."""

    density_kg_m3: float
    tau_star_pa: Param  #: critical stress τ* (Pa): a float or one value per cell
    min_depth_m: float = 0.05  #: continuous weak layer from this vertical depth (m)
    flat_slope_max_deg: float = 20.0  #: flat collapse zones below this slope (degrees)


def _rows(x: Param, r0: int, r1: int) -> Param:
    return x[r0:r1] if isinstance(x, np.ndarray) and x.ndim == 2 else x


def _valid_strip(slope: F32, depth: Param, tau_star: Param) -> Bool:
    """Valid cells: finite slope, depth and (per-cell) τ*, as ``fields.hazard.scenario_masks``."""
    valid, tmp = _scratch("valid", slope.shape, np.bool_), _scratch("tmp", slope.shape, np.bool_)
    np.isfinite(slope, out=valid)
    for x in (depth, tau_star) if np.ndim(tau_star) else (depth,):
        np.isfinite(x, out=tmp)
        np.logical_and(valid, tmp, out=valid)
    return valid


def _stress_strip(
    slope: F32, depth: F32, p: ScenarioParams, tau_star: Param, out: ScenarioArrays, rows: slice
) -> None:
    """Eq. 13 τ, τ/τ* and h of one strip, as ``kernels.stress`` computes them."""
    half_rho_g = np.float32(0.5) * np.float32(p.density_kg_m3) * np.float32(G_M_S2)
    sin2a = cos_a = _scratch("trig_fn", slope.shape, np.float32)
    np.multiply(slope, np.float32(2.0), out=sin2a)
    np.multiply(sin2a, RADIANS, out=sin2a)
    np.sin(sin2a, out=sin2a)
    tau = out.shear_stress[rows]
    np.multiply(depth, half_rho_g, out=tau)
    np.multiply(tau, sin2a, out=tau)
    star = np.asarray(tau_star, np.float32)
    np.divide(tau, star, out=out.stress_ratio[rows])
    np.multiply(slope, RADIANS, out=cos_a)
    np.cos(cos_a, out=cos_a)
    np.multiply(depth, cos_a, out=out.slab_thickness[rows])


def _flags_strip(
    slope: F32, invalid: Bool, p: ScenarioParams, tau_star: Param, out: ScenarioArrays, rows: slice
) -> None:
    """W, T (uint8 flag, 255 where not valid) and F of one strip, as ``kernels.connectivity``."""
    domain, flat, trig = out.domain[rows], out.flat[rows], _scratch("trig", slope.shape, np.bool_)
    with np.errstate(invalid="ignore"):
        np.greater_equal(out.snow_depth[rows], p.min_depth_m, out=domain)
        np.greater(out.shear_stress[rows], tau_star, out=trig)
        np.less(slope, p.flat_slope_max_deg, out=flat)
    np.logical_and(domain, trig, out=trig)
    np.logical_and(flat, domain, out=flat)
    np.greater(flat, trig, out=flat)  # F ∧ ¬T
    _flag(trig, invalid, out.triggerable[rows])


def _flag(mask: Bool, invalid: Bool, out: U8) -> None:
    """``out`` = 1 where ``mask``, 0 elsewhere, 255 where ``invalid`` (``mask`` ⊆ valid)."""
    np.multiply(invalid.view(np.uint8), np.uint8(NODATA_U8), out=out)
    np.bitwise_or(out, mask.view(np.uint8), out=out)


def scenario_into(
    slope_deg: F32,
    depth_m: Param,
    params: ScenarioParams,
    out: ScenarioArrays,
    threads: int | None = None,
) -> None:
    """One scenario's stress, ratio, thickness and flags of a block, into ``out``.

    As ``fields.hazard.scenario_arrays`` (``stress.shear_stress``, ``slab_thickness``,
    ``stress_ratio``, ``connectivity.collapse_domain``, ``triggerable``,
    ``flat_collapse_zone``). ``slope_deg``: float32 from :func:`terrain_into`; ``depth_m``:
    vertical depth h_∥ (m), a float or per cell; ``out``: from :func:`allocate_scenario`.
    """
    ny, nx = slope_deg.shape
    tau_star_all = params.tau_star_pa

    def strip(r0: int, r1: int) -> None:
        rows = slice(r0, r1)
        slope = slope_deg[rows]
        tau_star = _rows(tau_star_all, r0, r1)
        depth_in = np.asarray(_rows(depth_m, r0, r1), np.float32)
        invalid = _valid_strip(slope, depth_in, tau_star)
        np.logical_not(invalid, out=invalid)
        depth = out.snow_depth[rows]
        np.copyto(depth, depth_in)
        if invalid.any():
            np.copyto(depth, _NAN32, where=invalid)
        _stress_strip(slope, depth, params, tau_star, out, rows)
        _flags_strip(slope, invalid, params, tau_star, out, rows)

    run_strips(strip, ny, nx, threads)


def classes_into(
    s: ScenarioArrays,
    connected: Bool | tuple[npt.NDArray[np.integer], Bool],
    remote_out: U8,
    hazard_out: U8,
    threads: int | None = None,
) -> None:
    """Remote-trigger flag and hazard class (uint8, 255 where not valid) of a scenario.

    ``remote = F ∧ connected`` as ``kernels.connectivity.remote_trigger``, classes as
    ``kernels.classification.hazard_class``: 0 no collapse domain, 1 stable, 2 remote
    trigger, 3 triggerable, 255 nodata (as W ⊆ valid, R ⊆ F ⊆ W ∖ T: class = W + R + 2T).

    ``connected``: the cells whose component of W holds a T cell (already limited to the
    propagation distance if there is one), or ``(labels, hit)`` of :func:`label_components`
    (looked up strip by strip: no full-grid mask).
    """
    ny, nx = s.triggerable.shape

    def strip(r0: int, r1: int) -> None:
        rows = slice(r0, r1)
        flag, hazard = s.triggerable[rows], hazard_out[rows]
        rem = _scratch("remote", flag.shape, np.bool_)
        if isinstance(connected, tuple):
            np.take(connected[1], connected[0][rows], out=rem)
        else:
            np.copyto(rem, connected[rows])
        np.logical_and(s.flat[rows], rem, out=rem)
        invalid = _scratch("invalid", flag.shape, np.bool_)
        np.equal(flag, NODATA_U8, out=invalid)
        _flag(rem, invalid, remote_out[rows])
        trig = _scratch("trig", flag.shape, np.bool_)
        np.equal(flag, 1, out=trig)
        np.add(s.domain[rows].view(np.uint8), rem.view(np.uint8), out=hazard)
        np.add(hazard, trig.view(np.uint8), out=hazard)
        np.add(hazard, trig.view(np.uint8), out=hazard)
        np.multiply(invalid.view(np.uint8), np.uint8(NODATA_U8), out=rem.view(np.uint8))
        np.bitwise_or(hazard, rem.view(np.uint8), out=hazard)

    run_strips(strip, ny, nx, threads)


@dataclass(frozen=True)
class Components:
    """Connected components of a collapse domain W; a scenario with the same W reuses them."""

    domain: Bool  #: a copy of W
    connectivity: int  #: 4 or 8
    labels: npt.NDArray[np.int32]  #: 1..n in W, 0 outside
    n: int  #: number of components

    def hits(self, s: ScenarioArrays) -> Bool:
        """Per label: does the component hold a triggerable cell of ``s``? (label 0: False)."""
        hit = np.zeros(self.n + 1, dtype=bool)

        def strip(r0: int, r1: int) -> None:
            hit[self.labels[r0:r1][s.triggerable[r0:r1] == 1]] = True

        ny, nx = self.labels.shape
        run_strips(strip, ny, nx, threads=1)
        hit[0] = False
        return hit


def label_components(
    s: ScenarioArrays,
    connectivity: int = 8,
    previous: Components | None = None,
    *,
    copy_domain: bool = True,
) -> tuple[Components, Bool]:
    """Components of W (``scipy.ndimage.label``) and which of them hold a T cell.

    As ``kernels.connectivity.components_with_trigger``, as ``(components, hit)`` for
    :func:`classes_into` to look up strip by strip (no full-grid int64 copy of the labels).
    ``previous`` (another scenario's) is reused when its W is this W (uniform depths above
    the minimum all give W = the valid cells; labelling is most of a scenario's cost).
    ``copy_domain=False``: they keep ``s.domain``, not a copy (1 B/cell)."""
    from scipy import ndimage  # lazy: scipy costs ~0.2 s to import

    from hazardmap.kernels.connectivity import structure

    same = previous is not None and previous.connectivity == connectivity
    if previous is not None and same and np.array_equal(previous.domain, s.domain):
        return previous, previous.hits(s)
    labels = np.empty(s.domain.shape, np.int32)
    st = structure(8 if connectivity == 8 else 4)
    n = int(ndimage.label(s.domain, structure=st, output=labels))
    comp = Components(s.domain.copy() if copy_domain else s.domain, connectivity, labels, n)
    return comp, comp.hits(s)
