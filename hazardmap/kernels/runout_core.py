"""Compiled core of the Flow-Py runout model (D'Amboise et al. 2022, GMD 15, 2423–2439).

One numba function per step of com4FlowPy's ``flowClass.Cell.calc_distribution`` and
``flowCore.calculation`` (AvaFrame 2.1), reproduced step by step so that the results equal
the reference up to floating-point rounding. The public, typed entry point is
:func:`hazardmap.kernels.runout.runout`; nothing here is meant to be called directly.

Neighbourhoods are the 3×3 window around a cell, flattened row-major (k = 3·(di+1) + dj+1,
di = row offset, dj = column offset), the order in which com4FlowPy's ``np.where`` lists
child cells. Every length is horizontal, in metres; every height in metres.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt
from numba import njit

from hazardmap.kernels.borrow import borrowed

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

# Ring of the 8 neighbours, clockwise from the north-west corner (flat 3×3 index).
_RING = np.array([0, 1, 2, 5, 8, 7, 6, 3], dtype=np.int64)
_RING_POS = np.array([0, 1, 2, 7, -1, 3, 6, 5, 4], dtype=np.int64)
#: The steps of one visit are inlined into ``route_release_cell`` in numba's IR (not only by
#: LLVM), so that the array views passed between them need no reference counting: 1.6×
#: faster, same bits.
INLINE: Literal["always"] = "always"
PERSISTENCE_SIDE_WEIGHT = 0.707  # com4FlowPy's weight of the two directions beside straight on


@njit(cache=True)
def neighbour_distances(dx_m: float, dy_m: float, centre: float) -> F64:
    """Horizontal distance (m) from a cell to each of its 8 neighbours; ``centre`` at k = 4.

    With square cells (dx = dy = c) this is com4FlowPy's ``[[√2,1,√2],[1,0,1],[√2,1,√2]]·c``.
    """
    out = np.empty(9)
    for k in range(9):
        di = k // 3 - 1
        dj = k % 3 - 1
        out[k] = math.sqrt((dj * dx_m) ** 2 + (di * dy_m) ** 2)
    out[4] = centre
    return out


@njit(cache=True)
def neighbour_spacing(dx: F64, dy: F64) -> F64:
    """Per row, the neighbour distances (m) with centre 0 (energy line) and 1 (Holmgren)."""
    out = np.empty((dx.shape[0], 2, 9))
    for r in range(dx.shape[0]):
        out[r, 0] = neighbour_distances(dx[r], dy[r], 0.0)
        out[r, 1] = neighbour_distances(dx[r], dy[r], 1.0)
    return out


@njit(cache=True, inline=INLINE)
def energy_line_heights(
    z_delta: float, z_nb: F64, nbd: F64, r: int, tan_alpha: float, max_z_delta: float, out: F64
) -> None:
    """Energy-line height (m) passed to each neighbour, Flow-Py eq. (6)–(7).

    z_δ,i = clip(z_δ + (z_0 − z_i) − Δs_i · tan α, 0, z_δ,max): the kinetic-energy height
    at the cell plus the drop to neighbour i minus the friction loss along the energy line of
    travel angle α over the horizontal step Δs_i (``Cell.calc_z_delta``; Δs_i from row ``r`` of
    ``neighbour_spacing``, centre 0). Written into ``out``.
    """
    for k in range(9):
        v = z_delta + (z_nb[4] - z_nb[k]) - nbd[r, 0, k] * tan_alpha
        out[k] = min(max(v, 0.0), max_z_delta)


@njit(cache=True, inline=INLINE)
def add_persistence(pers: F64, no_flow: F64, di: int, dj: int, weight: float) -> None:
    """Add one parent's direction memory (Flow-Py eq. 5, ``Cell.calc_persistence``).

    The parent lies at offset (di, dj); the straight-on neighbour (−di, −dj) gets the parent's
    z_δ as weight, its two ring neighbours 0.707·z_δ; the parent's own direction gets no flow.
    """
    q = _RING_POS[(1 - di) * 3 + (1 - dj)]
    pers[_RING[q]] += weight
    pers[_RING[(q + 1) % 8]] += PERSISTENCE_SIDE_WEIGHT * weight
    pers[_RING[(q + 7) % 8]] += PERSISTENCE_SIDE_WEIGHT * weight
    no_flow[(1 + di) * 3 + (1 + dj)] = 0.0


@njit(cache=True, inline=INLINE)
def half_angle_tan(s: float) -> float:
    """tan(β/2) for β = atan(s) + 90°, in closed form: tan(θ/2 + 45°) = sec θ + tan θ with
    tan θ = s, i.e. s + √(1 + s²) (written as 1/(√(1 + s²) − s) for s < 0, no cancellation).
    Equals com4FlowPy's ``np.tan((np.arctan(s) + π/2)/2)`` to rounding, without atan/tan."""
    root = math.sqrt(1.0 + s * s)
    return s + root if s >= 0.0 else 1.0 / (root - s)


@njit(cache=True, inline=INLINE)
def holmgren_weights(
    z_nb: F64, nbd: F64, r: int, zd_nb: F64, pers: F64, exponent: int, tb: F64, r_t: F64
) -> None:
    """Terrain routing weights r_t,i of Holmgren (1994), Flow-Py eq. (3)–(4).

    tan(β_i/2)^x / Σ tan(β_j/2)^x with β_i = atan((z_0 − z_i)/Δs_i) + 90°, over the
    neighbours with z_δ,i > 0 and persistence > 0 (``Cell.calc_tanbeta``); all zero when no
    neighbour is eligible. Δs_i from row ``r`` of ``neighbour_spacing`` with 1 at the centre, as
    in com4FlowPy. ``tb`` is scratch; the weights are written into ``r_t``.
    """
    total = 0.0
    for k in range(9):
        tb[k] = 0.0
        if k != 4 and zd_nb[k] > 0.0 and pers[k] > 0.0:
            tb[k] = half_angle_tan((z_nb[4] - z_nb[k]) / nbd[r, 1, k])
            total += tb[k]
    for k in range(9):
        r_t[k] = 0.0
    if abs(total) > 0.0:
        powsum = 0.0
        for k in range(9):
            r_t[k] = tb[k] ** exponent if tb[k] != 0.0 else 0.0  # pow(0, x ≥ 1) = 0
            powsum += r_t[k]
        for k in range(9):
            r_t[k] = r_t[k] / powsum


@njit(cache=True, inline=INLINE)
def split_flux(pers: F64, r_t: F64, flux: float, dist: F64) -> None:
    """Flux sent to each neighbour, Flow-Py eq. (2): flux · p_i r_t,i / Σ p_j r_t,j (into dist)."""
    s_rt = 0.0
    s_pr = 0.0
    for k in range(9):
        dist[k] = 0.0
        s_rt += r_t[k]
        s_pr += pers[k] * r_t[k]
    if s_rt > 0.0:
        for k in range(9):
            dist[k] = (pers[k] * r_t[k]) / s_pr * flux


@njit(cache=True, inline=INLINE)
def apply_flux_threshold(dist: F64, flux: float, threshold: float) -> float:
    """Cut off flux below ``flux_threshold`` and share it among the rest (in place).

    As ``Cell.calc_distribution`` (fixed version, ``fluxDistOldVersion = False``): the flux of
    neighbours below the threshold is added evenly to those at or above it, then rounding is
    corrected so the sum equals the cell's flux. Returns the deposited flux (all of it when no
    neighbour reaches the threshold, else 0).
    """
    count = 0
    below = 0.0
    for k in range(9):
        if dist[k] >= threshold:
            count += 1
        else:
            below += dist[k]
    if count == 0:
        return flux
    if below > 0.0:
        for k in range(9):
            dist[k] = dist[k] + below / count if dist[k] >= threshold else 0.0
    total = 0.0
    for k in range(9):
        total += dist[k]
    if total != flux:
        for k in range(9):
            if dist[k] >= threshold:
                dist[k] += (flux - total) / count
    return 0.0


@njit(cache=True, inline=INLINE)
def sort_children(zd: F64, fl: F64, rows: I64, cols: I64, n: int) -> None:
    """Sort the n children ascending by (z_δ, flux, row, col), as com4FlowPy does (in place)."""
    for i in range(1, n):
        j = i
        while j > 0 and (zd[j], fl[j], rows[j], cols[j]) < (
            zd[j - 1],
            fl[j - 1],
            rows[j - 1],
            cols[j - 1],
        ):
            zd[j], zd[j - 1] = zd[j - 1], zd[j]
            fl[j], fl[j - 1] = fl[j - 1], fl[j]
            rows[j], rows[j - 1] = rows[j - 1], rows[j]
            cols[j], cols[j - 1] = cols[j - 1], cols[j]
            j -= 1


# Entry table of one release cell's path (com4FlowPy's ``cell_list``), one row per visit:
# ent_i = (row, col, first parent entry or -1, head of its parent links, 1 if first visit)
# ent_f = (flux, z_delta m, shortest path length from the release cell m, deposited flux,
#          tangents of the flow-path and straight-line travel angles (NaN: none)); the last
#          three are set when the visit is processed

# links = (parent entry, next link or -1)
E_ROW, E_COL, E_PARENT, E_HEAD, E_FIRST = 0, 1, 2, 3, 4
E_FLUX, E_ZD, E_DIST, E_DEP, E_FP, E_SL = 0, 1, 2, 3, 4, 5
N_ENT_F = 6
#: A path's visit tables (ent_i, ent_f, links) and its visits' scratch (float, int).
Store = tuple[I64, F64, I64, F64, I64]
# Fields of the accumulated output stack (``route_all``'s return value).
# O_ROUTED: 1 on a release cell that was routed (not skipped as dominated). O_FP, O_SL
# hold tangents until ``angles_from_tangents``.
O_ZD, O_FLUX, O_ROUT, O_DEP, O_FP, O_SL, O_LEN, O_COUNT, O_ZONE, O_ZONE_ZD, O_ROUTED = range(11)
N_OUT = 11


@njit(cache=True, inline=INLINE)
def shortest_path_length(idx: int, ent_i: I64, ent_f: F64, links: I64, nbd: F64) -> float:
    """Shortest horizontal path length (m) from the release cell, over all parents.

    ``Cell.calcDistMin``: min over parents of (step from parent + parent's path length); the
    step is the neighbour distance of the cell's row (``nbd``, from ``neighbour_spacing``;
    com4FlowPy: one square cell size).
    """
    r = ent_i[idx, E_ROW]
    c = ent_i[idx, E_COL]
    best = np.inf
    link = ent_i[idx, E_HEAD]
    while link >= 0:
        p = links[link, 0]
        k = 3 * (ent_i[p, E_ROW] - r + 1) + ent_i[p, E_COL] - c + 1
        best = min(best, nbd[r, 0, k] + ent_f[p, E_DIST])
        link = links[link, 1]
    return best


@njit(cache=True, inline=INLINE)
def persistence_field(
    idx: int, ent_i: I64, ent_f: F64, links: I64, pers: F64, no_flow: F64
) -> None:
    """Persistence p_i of each neighbour (``Cell.calc_persistence`` times ``no_flow``).

    1 everywhere for the release cell and its direct children; else the sum over parents of
    their direction memory weighted by the parent's z_δ, 0 towards any parent. Written into
    ``pers`` (``no_flow`` is scratch).
    """
    first = idx == 0 or ent_i[idx, E_PARENT] == 0
    for k in range(9):
        pers[k] = 1.0 if first else 0.0
        no_flow[k] = 1.0
    if first:
        return
    r = ent_i[idx, E_ROW]
    c = ent_i[idx, E_COL]
    link = ent_i[idx, E_HEAD]
    while link >= 0:
        p = links[link, 0]
        di = ent_i[p, E_ROW] - r
        dj = ent_i[p, E_COL] - c
        add_persistence(pers, no_flow, di, dj, ent_f[p, E_ZD])
        link = links[link, 1]
    for k in range(9):
        pers[k] *= no_flow[k]


@njit(cache=True, inline=INLINE)
def neighbourhood(dem: F64, r: int, c: int, z: F64) -> None:
    """The 3×3 elevations around (r, c), flattened row-major (into z)."""
    for k in range(9):
        z[k] = dem[r + k // 3 - 1, c + k % 3 - 1]


#: Scratch of one path's visits (``path_scratch``): 3×3 elevations, z_δ passed on,
#: persistence, no-flow mask, tan(β/2), Holmgren weights, flux passed on, then the children's
#: z_δ and flux (all float, 9 each) and rows and columns (int, 9 each).
Scratch = tuple[F64, F64, F64, F64, F64, F64, F64, F64, F64, I64, I64]


@njit(cache=True)
def path_scratch(f: F64, i: I64) -> Scratch:
    """The rows of the visit tables' scratch ``f`` (9, 9) and ``i`` (2, 9) as borrowed views
    (:func:`~hazardmap.kernels.borrow.borrowed`: a visit counts no references)."""
    b = borrowed
    return (b(f[0]), b(f[1]), b(f[2]), b(f[3]), b(f[4]), b(f[5]), b(f[6]), b(f[7]), b(f[8]),
            b(i[0]), b(i[1]))  # fmt: skip


@njit(cache=True, inline=INLINE)
def cell_distribution(
    idx: int, ent_i: I64, ent_f: F64, links: I64, dem: F64, nbd: F64, par: F64,
    scr: Scratch,
) -> float:  # fmt: skip
    """One cell's step (``Cell.calc_distribution``): flux and z_δ sent to each neighbour.

    ``nbd``: neighbour distances per row (ny, 2, 9), centre 0 and 1 (``neighbour_spacing``);
    ``par`` = (tan α, flux threshold, z_δ,max, exponent). The z_δ of each neighbour goes to
    ``scr[1]``, the flux sent to each to ``scr[6]``; a child is a neighbour whose flux ≥
    threshold. Sets the visit's shortest path length and returns the deposited flux.
    """
    z_nb, zd_nb, pers, no_flow, tb, r_t = scr[0], scr[1], scr[2], scr[3], scr[4], scr[5]
    dist = scr[6]
    r = ent_i[idx, E_ROW]
    c = ent_i[idx, E_COL]
    if idx > 0:
        ent_f[idx, E_DIST] = shortest_path_length(idx, ent_i, ent_f, links, nbd)
    neighbourhood(dem, r, c, z_nb)
    energy_line_heights(ent_f[idx, E_ZD], z_nb, nbd, r, par[0], par[2], zd_nb)
    persistence_field(idx, ent_i, ent_f, links, pers, no_flow)
    holmgren_weights(z_nb, nbd, r, zd_nb, pers, int(par[3]), tb, r_t)
    split_flux(pers, r_t, ent_f[idx, E_FLUX], dist)
    return apply_flux_threshold(dist, ent_f[idx, E_FLUX], par[1])


@njit(cache=True, inline=INLINE)
def record_visit(idx: int, zone: int, ent_i: I64, ent_f: F64, out: F64) -> None:
    """Fold one processed visit into the per-cell maxima and sums (``flowCore.calculation``).

    The zone id kept is that of the path with the largest z_δ in the cell (ties: the
    smallest id).
    """
    r = ent_i[idx, E_ROW]
    c = ent_i[idx, E_COL]
    zd = ent_f[idx, E_ZD]
    out[r, c, O_ZD] = max(out[r, c, O_ZD], zd)
    out[r, c, O_FLUX] = max(out[r, c, O_FLUX], ent_f[idx, E_FLUX])
    out[r, c, O_ROUT] += ent_f[idx, E_FLUX]
    out[r, c, O_DEP] += ent_f[idx, E_DEP]
    out[r, c, O_FP] = max(out[r, c, O_FP], ent_f[idx, E_FP])
    if not math.isnan(ent_f[idx, E_SL]):
        out[r, c, O_SL] = max(out[r, c, O_SL], ent_f[idx, E_SL])
    out[r, c, O_LEN] = max(out[r, c, O_LEN], ent_f[idx, E_DIST])
    if ent_i[idx, E_FIRST] == 1:
        out[r, c, O_COUNT] += 1.0
    if zd > out[r, c, O_ZONE_ZD] or (zd == out[r, c, O_ZONE_ZD] and zone < out[r, c, O_ZONE]):
        out[r, c, O_ZONE_ZD] = zd
        out[r, c, O_ZONE] = zone


@njit(cache=True)
def fold_path(n: int, zone: int, ent_i: I64, ent_f: F64, out: F64) -> None:
    """Fold a routed path's ``n`` visits, in order, into the output stack."""
    ent_i, ent_f, out = borrowed(ent_i), borrowed(ent_f), borrowed(out)
    for idx in range(n):
        record_visit(idx, zone, ent_i, ent_f, out)


@njit(cache=True, inline=INLINE)
def travel_tangents(
    idx: int, ent_i: I64, dem: F64, dx: F64, dy: F64, path_m: float
) -> tuple[float, float]:
    """Tangents of the travel angles from the release cell (entry 0) to entry ``idx``.

    Flow path (``Cell.calc_fp_travelangle``): Δz / shortest path length. Straight line
    (``calc_sl_travelangle``): Δz / straight horizontal distance, NaN on the release cell
    itself (com4FlowPy: 0/0, ignored); its spacings are the mean of the two rows'. Both 0 on
    the release cell's first visit. Returns (flow path, straight line). The paths keep the
    largest tangent per cell and :func:`angles_from_tangents` takes the angle once at the
    end: atan and the degree factor are monotonic, so max(angle) = angle(max tangent).
    """
    if idx == 0:
        return 0.0, 0.0
    r0, c0 = ent_i[0, E_ROW], ent_i[0, E_COL]
    r, c = ent_i[idx, E_ROW], ent_i[idx, E_COL]
    dh = dem[r0, c0] - dem[r, c]
    sx = abs(c - c0) * 0.5 * (dx[r0] + dx[r])
    sy = abs(r - r0) * 0.5 * (dy[r0] + dy[r])
    ds = math.sqrt(sx * sx + sy * sy)
    return dh / path_m, dh / ds if ds > 0.0 else np.nan


@njit(cache=True)
def angles_from_tangents(out: F64) -> None:
    """The stack's travel-angle fields from tangents to degrees, atan(t) (in place; −inf,
    i.e. not reached, stays −inf)."""
    for r in range(out.shape[0]):
        for c in range(out.shape[1]):
            for f in (O_FP, O_SL):
                if out[r, c, f] > -np.inf:
                    out[r, c, f] = math.degrees(math.atan(out[r, c, f]))


@njit(cache=True, inline=INLINE)
def add_child(
    idx: int, rr: int, cc: int, fl: float, zd: float, n: int, nl: int,
    ent_i: I64, ent_f: F64, links: I64, pending: I64,
) -> tuple[int, int]:  # fmt: skip
    """Merge a child into its pending visit or append a new visit (``flowCore.calculation``).

    A visit of (rr, cc) not yet processed (index ≥ idx) gets the flux added, the larger z_δ
    and idx as a further parent; otherwise a new visit is appended with idx as its first
    parent. Returns the new (number of visits, number of links). Capacity is ensured by the
    caller.
    """
    p = pending[rr, cc]
    if p < idx:
        p = n
        ent_i[p, E_ROW], ent_i[p, E_COL], ent_i[p, E_PARENT] = rr, cc, idx
        ent_i[p, E_HEAD] = -1
        ent_i[p, E_FIRST] = 1 if pending[rr, cc] < 0 else 0
        ent_f[p, E_FLUX], ent_f[p, E_ZD], ent_f[p, E_DIST] = fl, zd, 0.0
        pending[rr, cc] = p
        n += 1
    else:
        ent_f[p, E_FLUX] += fl
        ent_f[p, E_ZD] = max(ent_f[p, E_ZD], zd)
    links[nl, 0] = idx
    links[nl, 1] = ent_i[p, E_HEAD]
    ent_i[p, E_HEAD] = nl
    return n, nl + 1


@njit(cache=True, inline=INLINE)
def children_of(
    dist: F64, zd_nb: F64, r: int, c: int, threshold: float, zd: F64, fl: F64, rows: I64,
    cols: I64,
) -> int:  # fmt: skip
    """The neighbours with flux ≥ threshold, sorted by (z_δ, flux, row, col), into (zd, fl,
    rows, cols); returns how many."""
    n = 0
    for k in range(9):
        if dist[k] >= threshold:
            zd[n], fl[n] = zd_nb[k], dist[k]
            rows[n], cols[n] = r + k // 3 - 1, c + k % 3 - 1
            n += 1
    sort_children(zd, fl, rows, cols, n)
    return n


@njit(cache=True)
def visit_tables(cap: int) -> Store:
    """Empty visit tables of one path for ``cap`` visits (``route_release_cell``'s store):
    integer and float entries, parent links, and the visits' float and integer scratch."""
    return (
        np.empty((cap, 5), np.int64),
        np.empty((cap, N_ENT_F)),
        np.empty((cap, 2), np.int64),
        np.empty((9, 9)),
        np.empty((2, 9), np.int64),
    )


@njit(cache=True)
def route_path(
    r0: int, c0: int, dem: F64, valid: npt.NDArray[np.bool_], sp: tuple[F64, F64, F64],
    par: F64, pending: I64, store: Store,
) -> tuple[Store, int]:  # fmt: skip
    """:func:`route_release_cell` into ``store``, or into tables twice as large until the
    path fits: (the tables used, for reuse, and the number of visits)."""
    n = route_release_cell(r0, c0, dem, valid, sp, par, pending, store)
    while n < 0:
        store = visit_tables(2 * store[0].shape[0])
        n = route_release_cell(r0, c0, dem, valid, sp, par, pending, store)
    return store, n


@njit(cache=True)
def route_release_cell(
    r0: int, c0: int, dem: F64, valid: npt.NDArray[np.bool_], sp: tuple[F64, F64, F64],
    par: F64, pending: I64, store: Store,
) -> int:  # fmt: skip
    """Route one release cell's avalanche to its end (one iteration of com4FlowPy's loop).

    Visits are processed in the order they were created (breadth first, children of a cell
    in ascending z_δ); a cell reached again after its visit was processed is visited anew.
    Fills the visit tables ``store`` (:func:`visit_tables`) and returns the number of visits,
    or −1 if the tables were too small (route again with larger ones: tables never grow
    inside the loop, which keeps numba's reference counting out of it). The path is folded
    into the results by :func:`fold_path`.
    """
    ent_i, ent_f, links = borrowed(store[0]), borrowed(store[1]), borrowed(store[2])
    dem, valid, par, pending = borrowed(dem), borrowed(valid), borrowed(par), borrowed(pending)
    dx, dy, nbd = borrowed(sp[0]), borrowed(sp[1]), borrowed(sp[2])
    ent_i[0, E_ROW], ent_i[0, E_COL], ent_i[0, E_PARENT] = r0, c0, -1
    ent_i[0, E_HEAD], ent_i[0, E_FIRST] = -1, 1
    ent_f[0, E_FLUX], ent_f[0, E_ZD], ent_f[0, E_DIST] = 1.0, 0.0, 0.0
    pending[r0, c0] = 0
    scr = path_scratch(store[3], store[4])
    zd, fl, rows, cols = scr[7], scr[8], scr[9], scr[10]
    n, nl, idx = 1, 0, 0
    overflow = False
    while idx < n:
        dep = cell_distribution(idx, ent_i, ent_f, links, dem, nbd, par, scr)
        r, c = ent_i[idx, E_ROW], ent_i[idx, E_COL]
        fp, sl = travel_tangents(idx, ent_i, dem, dx, dy, ent_f[idx, E_DIST])
        ent_f[idx, E_DEP], ent_f[idx, E_FP], ent_f[idx, E_SL] = dep, fp, sl
        m = children_of(scr[6], scr[1], r, c, par[1], zd, fl, rows, cols)
        if n + m > ent_i.shape[0] or nl + m > links.shape[0]:
            overflow = True
            break
        for j in range(m):
            if valid[rows[j], cols[j]]:
                n, nl = add_child(
                    idx, rows[j], cols[j], fl[j], zd[j], n, nl, ent_i, ent_f, links, pending
                )
        idx += 1
    for i in range(n):
        pending[ent_i[i, E_ROW], ent_i[i, E_COL]] = -1
    return -1 if overflow else n
