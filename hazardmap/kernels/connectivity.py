"""Collapse-domain connectivity: remote triggering (paper §4 and DESIGN §2).

A collapse started on flat terrain propagates through the continuous weak layer to the
slopes connected to it; where those carry τ > τ* the slab releases. On one block:

- collapse domain W: valid cells with snow depth ≥ ``min_depth_m``;
- triggerable T = W ∧ τ > τ*;
- flat collapse zones F = W ∧ ¬T ∧ slope < ``flat_slope_max_deg``;
- remote trigger R = F cells whose connected component of W contains a T cell, optionally
  only those within a geodesic distance (through W) of T.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy import ndimage, sparse
from scipy.sparse import csgraph

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.floating]
Connectivity = Literal[4, 8]


def structure(connectivity: Connectivity) -> npt.NDArray[np.bool_]:
    """3×3 structuring element of 4- or 8-connectivity."""
    if connectivity == 8:
        return np.ones((3, 3), dtype=bool)
    if connectivity == 4:
        return ndimage.generate_binary_structure(2, 1)
    raise ValueError(f"connectivity must be 4 or 8, got {connectivity!r}")


def collapse_domain(depth_m: FloatArray, min_depth_m: float) -> BoolArray:
    """Collapse domain W: cells with a continuous weak layer, i.e. depth ≥ ``min_depth_m`` (m).

    NaN depth (nodata) is outside W.
    """
    with np.errstate(invalid="ignore"):
        return np.asarray(depth_m >= min_depth_m)


def triggerable(
    domain: BoolArray, tau_pa: FloatArray, tau_star_pa: FloatArray | float
) -> BoolArray:
    """Triggerable cells T = W ∧ τ > τ* (the collapsed layer stays fluid, paper §3.3 i)."""
    with np.errstate(invalid="ignore"):
        return np.asarray(domain & (tau_pa > tau_star_pa))


def flat_collapse_zone(
    domain: BoolArray, trig: BoolArray, slope_deg: FloatArray, flat_slope_max_deg: float
) -> BoolArray:
    """Flat collapse zones F = W ∧ ¬T ∧ slope < ``flat_slope_max_deg`` (degrees)."""
    with np.errstate(invalid="ignore"):
        return np.asarray(domain & ~trig & (slope_deg < flat_slope_max_deg))


def components_with_trigger(
    domain: BoolArray, trig: BoolArray, connectivity: Connectivity
) -> BoolArray:
    """Cells of W whose connected component (scipy.ndimage.label) contains a T cell."""
    labels, n = ndimage.label(domain, structure=structure(connectivity))
    if n == 0:
        return np.zeros(domain.shape, dtype=bool)
    hit = np.zeros(n + 1, dtype=bool)
    hit[np.unique(labels[trig])] = True
    hit[0] = False
    return hit[labels]


def _neighbour_offsets(connectivity: Connectivity) -> list[tuple[int, int]]:
    """Half of the neighbour offsets (each undirected edge once)."""
    offs = [(0, 1), (1, 0)]
    if connectivity == 8:
        offs += [(1, 1), (1, -1)]
    return offs


def trigger_distance(
    domain: BoolArray,
    trig: BoolArray,
    dx_m: FloatArray | float,
    dy_m: FloatArray | float,
    connectivity: Connectivity = 8,
    limit_m: float = np.inf,
) -> FloatArray:
    """Geodesic distance (m) through the collapse domain W to the nearest triggerable cell.

    Dijkstra on the grid graph of W (4 or 8 neighbours; edge lengths from the metric cell
    sizes, per row on geographic grids). 0 on T, NaN where no T is reachable (or beyond
    ``limit_m``).

    Args:
        domain: collapse domain W.
        trig: triggerable cells T (a subset of W).
        dx_m: cell width (m), float or one value per row.
        dy_m: cell height (m), float or one value per row.
        connectivity: 4 or 8.
        limit_m: stop the search at this distance (m).

    Returns:
        Distance (m), float32.
    """
    ny, nx = domain.shape
    dx = np.broadcast_to(np.asarray(dx_m, dtype=np.float64), (ny,))
    dy = np.broadcast_to(np.asarray(dy_m, dtype=np.float64), (ny,))
    out = np.full(domain.shape, np.nan, dtype=np.float32)
    if not trig.any():
        return out
    index = np.full(domain.shape, -1, dtype=np.int64)
    index[domain] = np.arange(int(domain.sum()))
    rows, cols, lengths = [], [], []
    for di, dj in _neighbour_offsets(connectivity):
        c0, c1 = max(0, -dj), nx - max(0, dj)
        a_sl = (slice(0, ny - di), slice(c0, c1))
        b_sl = (slice(di, ny), slice(c0 + dj, c1 + dj))
        both = domain[a_sl] & domain[b_sl]
        r = np.nonzero(both)[0]
        wx = 0.5 * (dx[r] + dx[r + di]) * abs(dj)
        wy = 0.5 * (dy[r] + dy[r + di]) * di
        rows.append(index[a_sl][both])
        cols.append(index[b_sl][both])
        lengths.append(np.hypot(wx, wy))
    n = int(domain.sum())
    graph = sparse.coo_matrix(
        (np.concatenate(lengths), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()
    sources = index[trig]
    dist = csgraph.dijkstra(graph, directed=False, indices=sources, min_only=True, limit=limit_m)
    dist = np.where(np.isfinite(dist), dist, np.nan)
    out[domain] = dist.astype(np.float32)
    return out


def remote_trigger(
    flat: BoolArray,
    connected: BoolArray,
    distance_m: FloatArray | None = None,
    max_propagation_m: float | None = None,
) -> BoolArray:
    """Remote-trigger zones R: flat collapse cells connected through W to a triggerable cell.

    With ``max_propagation_m`` only the cells whose geodesic ``distance_m`` to T is within the
    limit count (paper §4: a collapse in a thalweg propagating to adjacent slopes).
    """
    out = flat & connected
    if max_propagation_m is not None:
        if distance_m is None:
            raise ValueError("distance_m is required with max_propagation_m")
        with np.errstate(invalid="ignore"):
            out &= distance_m <= max_propagation_m
    return np.asarray(out)
