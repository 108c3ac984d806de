"""Avalanche runout by the Flow-Py model (D'Amboise et al. 2022, GMD 15, 2423–2439).

A faithful, compiled reproduction of AvaFrame's com4FlowPy (``flowCore.calculation`` and
``flowClass.Cell``, AvaFrame 2.1, without forest, infrastructure or variable parameters):

- every release cell is routed separately (com4FlowPy does the same; release zones only label
  the cells), starting with flux 1 and energy-line height z_δ = 0; its path is a list of
  visits processed in creation order (breadth first), a cell reached again after its visit
  was processed is visited anew;
- routing: Holmgren's (1994) multiple flow direction with an exponent, weighted by
  persistence (the parents' directions of flow, weighted by their z_δ);
- the energy line of travel angle α limits the reach: z_δ,i = clip(z_δ + Δz_i − Δs_i tan α,
  0, max_z_delta); only neighbours with z_δ,i > 0 receive flux;
- flux below ``flux_threshold`` is shared among the other children, or deposited when no
  child reaches it.

The per-cell results are the maxima (or sums) over all release cells' paths, as com4FlowPy
writes them. Cells are ``(y, x)`` with row 0 to the north; NaN is nodata: no calculation in
a cell whose 3×3 window touches NaN or the grid border (com4FlowPy's rule), so flow stops
there. com4FlowPy assumes square cells of one size; here each row has its own dx and dy
(geographic grids), which reduces to com4FlowPy exactly when dx = dy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from hazardmap.kernels.runout_core import (
    O_COUNT,
    O_DEP,
    O_FLUX,
    O_FP,
    O_LEN,
    O_ROUT,
    O_ROUTED,
    O_SL,
    O_ZD,
    O_ZONE,
    angles_from_tangents,
)
from hazardmap.kernels.runout_loop import route_all
from hazardmap.kernels.runout_parallel import chunk_ids, route_parallel
from hazardmap.kernels.runout_preview import route_preview

#: com4FlowPy's defaults (``com4FlowPyCfg.ini``, [GENERAL]).
ALPHA_DEG = 25.0  # alpha: travel angle of the energy line (°)
EXPONENT = 8  # exp: Holmgren exponent (1 = wide spreading, large = steepest descent)
FLUX_THRESHOLD = 3.0e-4  # flux_threshold: smallest routed flux (fraction of a release cell's 1)
MAX_Z_DELTA_M = 8848.0  # max_z: largest energy-line height (m), i.e. velocity limit

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


@dataclass(frozen=True)
class RunoutResult:
    """Per-cell Flow-Py results (arrays shaped like the DEM; NaN / 0 where not reached).

    reach: reached by at least one release cell's path (com4FlowPy ``cellCounts > 0``).
    z_delta_m: largest energy-line height z_δ (m), kinetic energy height v²/2g (``zDelta``).
    travel_angle_deg: largest flow-path travel angle (°), atan(Δz / shortest path length)
        from the release cell (``fpTravelAngleMax``).
    sl_travel_angle_deg: largest straight-line travel angle (°), atan(Δz / straight horizontal
        distance) (``slTravelAngle``).
    travel_length_m: largest shortest-path length from a release cell (``travelLengthMax``).
    cell_count: number of release cells whose path reaches the cell (``cellCounts``).
    flux: largest routing flux (``flux``); routing_flux_sum / deposited_flux_sum: sums over
        all visits (``routFluxSum``, ``depFluxSum``).
    release_zone: label of the zone whose path brings the largest z_δ into the cell (ties:
        smallest label), 0 where not reached.
    routed: release cells that were routed (all valid ones unless ``dominance_flux`` > 0).
    """

    reach: npt.NDArray[np.bool_]
    z_delta_m: F64
    travel_angle_deg: F64
    sl_travel_angle_deg: F64
    travel_length_m: F64
    cell_count: npt.NDArray[np.int32]
    flux: F64
    routing_flux_sum: F64
    deposited_flux_sum: F64
    release_zone: npt.NDArray[np.int32]
    routed: npt.NDArray[np.bool_]


def cell_spacing(n_rows: int, dx_m: float | F64, dy_m: float | F64 | None) -> tuple[F64, F64]:
    """Per-row cell sizes (m): scalars are broadcast, ``dy_m=None`` means square cells."""
    dx = np.broadcast_to(np.asarray(dx_m, dtype=np.float64), (n_rows,)).copy()
    dy = (
        dx.copy()
        if dy_m is None
        else np.broadcast_to(np.asarray(dy_m, np.float64), (n_rows,)).copy()
    )
    if not (
        np.all(np.isfinite(dx)) and np.all(dx > 0) and np.all(np.isfinite(dy)) and np.all(dy > 0)
    ):
        raise ValueError("cell sizes dx_m and dy_m must be finite and > 0")
    return dx, dy


def release_order(dem: F64, zones: npt.NDArray[np.integer]) -> tuple[npt.NDArray[np.int64], ...]:
    """Release cells (label > 0) from the highest down, as com4FlowPy's ``get_start_idx``.

    Ties in elevation go by descending row, then column (com4FlowPy sorts (z, row, col)
    tuples in reverse). The order only affects rounding of the flux sums.
    """
    rows, cols = np.nonzero(zones > 0)
    order = np.lexsort((-cols, -rows, -dem[rows, cols]))
    r = rows[order].astype(np.int64)
    c = cols[order].astype(np.int64)
    return r, c, zones[r, c].astype(np.int64)


def valid_cells(dem: F64) -> npt.NDArray[np.bool_]:
    """Cells whose whole 3×3 window lies inside the grid and holds no NaN (com4FlowPy: no
    calculation where nodata is in the neighbourhood or the window is cut by the border)."""
    ok = np.zeros(dem.shape, dtype=bool)
    bad = np.isnan(dem)
    ny, nx = dem.shape
    if ny < 3 or nx < 3:
        return ok
    inner = np.zeros((ny - 2, nx - 2), dtype=bool)
    for di in range(3):
        for dj in range(3):
            inner |= bad[di : ny - 2 + di, dj : nx - 2 + dj]
    ok[1:-1, 1:-1] = ~inner
    return ok


def check_parameters(
    alpha_deg: float, exponent: int, flux_threshold: float, max_z_delta_m: float
) -> None:
    """Refuse parameters outside com4FlowPy's meaningful ranges with a clear message."""
    if not 0.0 < alpha_deg < 90.0:
        raise ValueError(f"alpha_deg must be in (0, 90), got {alpha_deg}")
    if int(exponent) != exponent or exponent < 1:
        raise ValueError(
            f"exponent must be a positive integer (com4FlowPy uses int(exp)), got {exponent}"
        )
    if not 0.0 < flux_threshold <= 1.0:
        raise ValueError(f"flux_threshold must be in (0, 1], got {flux_threshold}")
    if not max_z_delta_m > 0.0:
        raise ValueError(f"max_z_delta_m must be > 0, got {max_z_delta_m}")


def available_threads() -> int:
    """The number of threads numba may use (``NUMBA_NUM_THREADS``, by default the cores)."""
    return max(1, int(getattr(numba.config, "NUMBA_NUM_THREADS", 1)))


def runout(
    dem: npt.ArrayLike,
    release_zones: npt.ArrayLike,
    dx_m: float | F64,
    dy_m: float | F64 | None = None,
    *,
    alpha_deg: float = ALPHA_DEG,
    exponent: int = EXPONENT,
    flux_threshold: float = FLUX_THRESHOLD,
    max_z_delta_m: float = MAX_Z_DELTA_M,
    n_threads: int = 1,
    dominance_flux: float = 0.0,
    preview: bool = False,
) -> RunoutResult:
    """Flow-Py runout from every release cell (D'Amboise et al. 2022, Sect. 2).

    dem: elevation (m), (y, x), NaN = nodata. release_zones: integer labels, 0 = no release;
    every labelled cell is a release cell. dx_m, dy_m: cell size (m) along x and y, scalars or
    one value per row; ``dy_m=None`` means square cells (com4FlowPy). alpha_deg: travel angle
    α of the energy line (°, default 25). exponent: Holmgren exponent (default 8).
    flux_threshold: smallest flux routed on (default 3e-4). max_z_delta_m: cap of the
    energy-line height (m, default 8848, i.e. no cap). n_threads: threads routing release
    cells in parallel (default 1; each thread holds one 88 B/cell output stack). The release
    cells are independent, so their order, grouping into zones and the thread count change
    nothing but the rounding of the two flux sums (all other results are bit-identical for
    any n_threads). dominance_flux: 0 (default) routes every release cell, like com4FlowPy;
    f in (0, 1] skips a release cell that a higher release cell of the same zone reached
    with flux ≥ f (and z_δ > 0): an approximation, measured in benchmarks/results/runout.md;
    the skipped set does not depend on n_threads either (zones are not split across threads).
    preview: com4FlowPy's preview mode (``previewMode = True``): a release cell that an
    earlier path reached with z_δ > 0 is not routed. Each choice depends on every earlier
    path, so with n_threads > 1 the next n_threads candidates are routed side by side and
    taken in the serial order (``runout_preview.route_preview``): bit-identical results.
    """
    check_parameters(alpha_deg, exponent, flux_threshold, max_z_delta_m)
    z = np.ascontiguousarray(dem, dtype=np.float64)
    labels = np.asarray(release_zones)
    if z.ndim != 2 or labels.shape != z.shape:
        raise ValueError(
            f"dem and release_zones must be 2-D of one shape, got {z.shape} and {labels.shape}"
        )
    if not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(f"release_zones must be an integer label array, got dtype {labels.dtype}")
    dx, dy = cell_spacing(z.shape[0], dx_m, dy_m)
    rows, cols, ids = release_order(z, labels)
    par = np.array([np.tan(np.deg2rad(alpha_deg)), flux_threshold, max_z_delta_m, float(exponent)])
    if n_threads < 1:
        raise ValueError(f"n_threads must be >= 1, got {n_threads}")
    if not 0.0 <= dominance_flux <= 1.0:
        raise ValueError(f"dominance_flux must be in [0, 1] (0 = off), got {dominance_flux}")
    cells = (rows, cols, ids)
    return result_from_stack(route(z, cells, (dx, dy), par, n_threads, dominance_flux, preview))


def route(
    z: F64,
    cells: tuple[I64, I64, I64],
    spacing: tuple[F64, F64],
    par: F64,
    n_threads: int,
    dominance_flux: float,
    preview: bool,
) -> F64:
    """The compiled core's output stack, serial or on ``n_threads`` threads (same result)."""
    rows, cols, ids = cells
    if n_threads == 1:
        dx, dy = spacing
        return route_all(z, valid_cells(z), rows, cols, ids, dx, dy, par, dominance_flux, preview)
    numba.set_num_threads(min(n_threads, available_threads()))
    if preview:
        return route_preview(z, valid_cells(z), cells, spacing, par, dominance_flux, n_threads)
    chunks = chunk_ids(ids, n_threads, by_zone=dominance_flux > 0.0)
    return route_parallel(z, valid_cells(z), cells, chunks, spacing, par, dominance_flux)


def result_from_stack(out: F64) -> RunoutResult:
    """Typed result from the compiled core's output stack (NaN where not reached)."""
    angles_from_tangents(out)
    reach = out[:, :, O_COUNT] > 0

    def masked(field: int) -> F64:
        return np.where(reach, out[:, :, field], np.nan)

    return RunoutResult(
        reach=reach,
        z_delta_m=masked(O_ZD),
        travel_angle_deg=masked(O_FP),
        sl_travel_angle_deg=masked(O_SL),
        travel_length_m=masked(O_LEN),
        cell_count=out[:, :, O_COUNT].astype(np.int32),
        flux=masked(O_FLUX),
        routing_flux_sum=out[:, :, O_ROUT].copy(),
        deposited_flux_sum=out[:, :, O_DEP].copy(),
        release_zone=np.where(reach, out[:, :, O_ZONE], 0).astype(np.int32),
        routed=out[:, :, O_ROUTED] > 0,
    )
