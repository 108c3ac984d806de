"""Fused block kernels: terrain, eq. 13 stress, flags and classes in one pass per row strip.

Bit-identical to the one-quantity kernels (``kernels.terrain``, ``kernels.stress``,
``kernels.connectivity``, ``kernels.classification``, as ``fields.hazard`` chains them):
each strip of a few rows runs the same float32 operations in the same order, written into
the caller's preallocated arrays or per-thread scratch buffers. The arithmetic of a strip is
one compiled pass (:mod:`hazardmap.kernels.fused_nb`, numba, no fast-math: + − × ÷ and the
float64 square root of glibc's ``hypotf`` give numpy's bits); the transcendental functions
stay numpy's float32 ufuncs (arctan, arctan2, sin, cos: AVX-512 loops, ~0.5 ns a value,
where numba's libm calls cost ~13 ns and differ in the last bits). No full-grid
temporaries, no ``astype`` copies; strips run in a thread pool (numpy and the compiled
kernels release the GIL). The terrain is computed once; each scenario reruns
:func:`scenario_into`, the labels of W (:mod:`hazardmap.kernels.components`, scipy) and
:func:`classes_into`. Only NaN's sign bit may differ (NaN is nodata either way). A block may
carry a one-cell halo on any side (:class:`Halo`); a side without one is the grid's edge,
extrapolated as ``gdaldem -compute_edges`` (``terrain.horn_gradient_padded``).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import product
from typing import Any

import numpy as np
import numpy.typing as npt

from hazardmap.constants import G_M_S2
from hazardmap.kernels import fused_nb as nb
from hazardmap.kernels.blocks import per_row_spacing
from hazardmap.kernels.cores import usable_threads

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
#: ``hit`` of a boolean ``connected`` mask viewed as uint8 labels 0/1 (:func:`classes_into`).
_MASK_HIT = np.array([False, True])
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


def finite_range(
    values: npt.NDArray[np.floating], threads: int | None = None
) -> tuple[int, float, float]:
    """Count, minimum and maximum of the finite values of a grid (``0, inf, −inf`` if none):
    ``io.band.ValueStats.of_values`` without its compressed copy of the values.

    A strip without NaN or ±inf (its numpy minimum and maximum are finite: both propagate
    NaN) is counted whole from those two vectorised reductions, ~5× faster than the
    compiled loop that strips with nodata take."""
    parts: list[tuple[int, float, float]] = []
    values = compilable(values, np.float64)

    def strip(r0: int, r1: int) -> None:
        part = values[r0:r1]
        lo, hi = (float(part.min()), float(part.max())) if part.size else (math.nan,) * 2
        if math.isfinite(lo) and math.isfinite(hi):
            parts.append((part.size, lo, hi))
        else:
            parts.append(nb.finite_range(part))

    run_strips(strip, values.shape[0], values.shape[1], threads)
    return sum(p[0] for p in parts), min(p[1] for p in parts), max(p[2] for p in parts)


_local = threading.local()


def thread_scratch(name: str, shape: tuple[int, ...], dtype: type[np.generic]) -> npt.NDArray[Any]:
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
    zp = thread_scratch("zp", (h + 2, b.nx + 2), np.float32)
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
    den_x = (2.0 * b.dx[zrows]).astype(np.float32)
    den_y = -(8.0 * b.dy[b.oy + r0 : b.oy + r1]).astype(np.float32)
    rt = thread_scratch("rt", (h + 2, b.nx), np.float32)
    gx, gy = (
        thread_scratch("gx", (h, b.nx), np.float32),
        thread_scratch("gy", (h, b.nx), np.float32),
    )
    nb.neg_gradient(zp, den_x, den_y, rt, gx, gy)
    _fix_corners(b, zp, r0, r1, gx, gy)
    return gx, gy


def _slope_aspect_strip(ngx: F32, ngy: F32, slope: F32, aspect: F32) -> None:
    """Slope (degrees) and aspect (degrees from north, NaN where flat) from −∇z of a strip.

    |∇z| as glibc's ``hypotf`` (``np.hypot``'s float32 loop), numpy's float32 arctan and
    arctan2, then degrees and [0, 360) as ``kernels.terrain`` (``fused_nb``)."""
    flat = thread_scratch("flat", ngx.shape, np.bool_)
    nb.hypot_flat(ngx, ngy, slope, flat)
    np.arctan(slope, out=slope)
    np.arctan2(ngx, ngy, out=aspect)
    nb.slope_aspect_degrees(slope, aspect, flat, DEGREES)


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


def compilable(x: npt.NDArray[Any], dtype: type[np.floating]) -> npt.NDArray[Any]:
    """``x`` if the compiled kernels take its dtype (native float32/float64), else cast to
    ``dtype`` (big-endian, float16, integers: what the numpy strips cast them to)."""
    ok = x.dtype in (np.float32, np.float64) and x.dtype.isnative
    return x if ok else np.asarray(x, dtype)


def _cells(x: Param, shape: tuple[int, int], dtype: type[np.floating]) -> Any:
    """A per-cell parameter of a strip as the compiled kernel takes it (2-D, broadcast)."""
    return compilable(np.broadcast_to(x, shape), dtype)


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
    tau_all = params.tau_star_pa
    half_rho_g = np.float32(0.5) * np.float32(params.density_kg_m3) * np.float32(G_M_S2)
    scalar_tau = np.ndim(tau_all) == 0
    tau_cmp = nb.compare_value(tau_all) if scalar_tau else math.nan
    limits = (nb.compare_value(params.min_depth_m), nb.compare_value(params.flat_slope_max_deg))
    thresholds = (*limits, tau_cmp, half_rho_g)
    scalar_depth = np.float32(depth_m) if np.ndim(depth_m) == 0 else None

    def strip(r0: int, r1: int) -> None:
        rows = slice(r0, r1)
        slope = slope_deg[rows]
        shape = (r1 - r0, nx)
        depth = scalar_depth
        if depth is None:
            depth = _cells(_rows(depth_m, r0, r1), shape, np.float32)
        tau = (
            np.float32(tau_all) if scalar_tau else _cells(_rows(tau_all, r0, r1), shape, np.float64)
        )
        sin2a = thread_scratch("sin2a", slope.shape, np.float32)
        cos_a = thread_scratch("cos_a", slope.shape, np.float32)
        nb.trig_arguments(slope, RADIANS, sin2a, cos_a)
        np.sin(sin2a, out=sin2a)
        np.cos(cos_a, out=cos_a)
        arrays = (out.snow_depth, out.slab_thickness, out.shear_stress, out.stress_ratio)
        flags = (out.triggerable, out.domain, out.flat)
        outs: Any = tuple(x[rows] for x in (*arrays, *flags))
        nb.scenario_cells(slope, depth, tau, thresholds, sin2a, cos_a, outs)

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
    propagation distance if there is one), or ``(labels, hit)`` of ``components.label_components``
    (looked up strip by strip: no full-grid mask).
    """
    ny, nx = s.triggerable.shape

    labels, hit = connected if isinstance(connected, tuple) else (connected, _MASK_HIT)
    if isinstance(connected, tuple) and hit.size > 1 and (hit[1:].all() or not hit[1:].any()):
        # every component of W holds a T cell, or none does: R = F (F ⊆ W) or no cell, and
        # the 1 B/cell W mask is looked up, not the 4 B/cell labels (issue 13, session 9)
        labels, hit = s.domain, np.array([False, bool(hit[1])])

    def strip(r0: int, r1: int) -> None:
        rows = slice(r0, r1)
        lab = labels[rows]
        lab = lab.view(np.uint8) if lab.dtype == np.bool_ else lab
        flag = s.triggerable[rows]
        nb.class_cells(
            flag, s.domain[rows], s.flat[rows], lab, hit, remote_out[rows], hazard_out[rows]
        )

    run_strips(strip, ny, nx, threads)
