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

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy import ndimage, sparse

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.floating]
Connectivity = Literal[4, 8]


def structure(connectivity: Connectivity) -> npt.NDArray[np.bool_]:
    """3×3 structuring element of 4- or 8-connectivity."""
    if connectivity == 8:
        return np.ones((3, 3), dtype=bool)
    if connectivity == 4:
        return np.asarray(ndimage.generate_binary_structure(2, 1), dtype=bool)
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
    hit[labels[trig]] = True  # fancy assignment: repeated labels are harmless
    hit[0] = False
    return hit[np.asarray(labels, dtype=np.intp)]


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
    from scipy.sparse import csgraph  # issue 13: imported where used (46 ms at start-up)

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


# --- Connected components across blocks (for chunked/dask runs) ---------------------------
#
# Each block is labelled on its own (scipy.ndimage.label); a small summary (number of labels,
# which labels hold a triggerable cell, the labels along the four block edges) is enough to
# merge labels across block borders: adjacent edge cells that are both in the domain join
# their labels (4-connectivity: the facing cell; 8-connectivity: also the two diagonal ones,
# and the corner cells of diagonal blocks). A union-find over those pairs (a sparse graph's
# connected components) gives, per block label, whether its global component holds a
# triggerable cell. A second pass relabels each block and looks its labels up.


@dataclass(frozen=True)
class BlockSummary:
    """What the cross-block merge needs of one labelled block."""

    n: int  #: number of labels in the block (1..n)
    has_trigger: npt.NDArray[np.bool_]  #: (n+1,) label holds a triggerable cell
    top: npt.NDArray[np.int32]  #: labels of the first row (0: not in the domain)
    bottom: npt.NDArray[np.int32]
    left: npt.NDArray[np.int32]
    right: npt.NDArray[np.int32]


def block_summary(domain: BoolArray, trig: BoolArray, connectivity: Connectivity) -> BlockSummary:
    """Label one block of the collapse domain and summarise it for the cross-block merge."""
    labels, n = ndimage.label(domain, structure=structure(connectivity))
    labels = labels.astype(np.int32, copy=False)
    has = np.zeros(n + 1, dtype=bool)
    has[labels[trig & domain]] = True
    has[0] = False
    return BlockSummary(
        n, has, labels[0].copy(), labels[-1].copy(), labels[:, 0].copy(), labels[:, -1].copy()
    )


def _edge_pairs(
    a: npt.NDArray[np.int32], b: npt.NDArray[np.int32], diagonal: bool
) -> list[tuple[npt.NDArray[np.int32], npt.NDArray[np.int32]]]:
    """Label pairs joined across a border: a[i]–b[i] (and a[i]–b[i±1] with diagonals)."""
    out = [(a, b)]
    if diagonal and a.size > 1:
        out += [(a[:-1], b[1:]), (a[1:], b[:-1])]
    return out


#: Neighbour blocks a block joins with: (row step, column step, border); the last two
#: (corners) only with 8-connectivity.
_NEIGHBOURS = ((1, 0, "bottom"), (0, 1, "right"), (1, 1, "corner_se"), (1, -1, "corner_sw"))


def _links(
    s: BlockSummary, t: BlockSummary, border: str, diagonal: bool
) -> list[tuple[npt.NDArray[np.int32], npt.NDArray[np.int32]]]:
    """Label pairs joined between block ``s`` and its neighbour ``t`` across ``border``."""
    if border == "bottom":
        return _edge_pairs(s.bottom, t.top, diagonal)
    if border == "right":
        return _edge_pairs(s.right, t.left, diagonal)
    if border == "corner_se":
        return [(s.bottom[-1:], t.top[:1])]
    return [(s.bottom[:1], t.top[-1:])]


def _border_pairs(
    summaries: list[list[BlockSummary]], offsets: npt.NDArray[np.int64], diagonal: bool
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Global label pairs (src, dst) joined across every block border and corner."""
    rows, cols = len(summaries), len(summaries[0])
    src: list[npt.NDArray[np.int64]] = [np.zeros(0, np.int64)]
    dst: list[npt.NDArray[np.int64]] = [np.zeros(0, np.int64)]
    for i in range(rows):
        for j in range(cols):
            for di, dj, border in _NEIGHBOURS if diagonal else _NEIGHBOURS[:2]:
                ti, tj = i + di, j + dj
                if ti >= rows or not 0 <= tj < cols:
                    continue
                for la, lb in _links(summaries[i][j], summaries[ti][tj], border, diagonal):
                    both = (la > 0) & (lb > 0)
                    src.append(la[both].astype(np.int64) + offsets[i, j])
                    dst.append(lb[both].astype(np.int64) + offsets[ti, tj])
    return np.concatenate(src), np.concatenate(dst)


def merge_block_summaries(
    summaries: list[list[BlockSummary]], connectivity: Connectivity
) -> list[list[npt.NDArray[np.bool_]]]:
    """Per block, per local label: does its global component hold a triggerable cell?

    Args:
        summaries: block summaries on the block grid, ``summaries[i][j]`` for block row i,
            column j.
        connectivity: 4 or 8 (8 also joins diagonal neighbours across borders and corners).

    Returns:
        ``lookup[i][j][label]`` → bool, label 0 (outside the domain) False.
    """
    rows, cols = len(summaries), len(summaries[0])
    component, offsets = _global_components(summaries, connectivity)
    total = component.size
    has_local = np.concatenate(
        [summaries[i][j].has_trigger for i in range(rows) for j in range(cols)]
    )
    comp_has = np.zeros(component.max() + 1 if total else 1, dtype=bool)
    comp_has[component[has_local]] = True
    merged = comp_has[component]
    return [
        [merged[offsets[i, j] : offsets[i, j] + summaries[i][j].n + 1].copy() for j in range(cols)]
        for i in range(rows)
    ]


def _global_components(
    summaries: list[list[BlockSummary]], connectivity: Connectivity
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Global component of every (block, local label), and each block's label offset."""
    rows, cols = len(summaries), len(summaries[0])
    offsets = np.zeros((rows, cols), dtype=np.int64)
    total = 0
    for i in range(rows):
        for j in range(cols):
            offsets[i, j] = total
            total += summaries[i][j].n + 1
    a, b = _border_pairs(summaries, offsets, connectivity == 8)
    graph = sparse.coo_matrix((np.ones(a.size, np.int8), (a, b)), shape=(total, total))
    from scipy.sparse import csgraph  # (chunked runs only)

    _, component = csgraph.connected_components(graph, directed=False)
    return np.asarray(component, np.int64), offsets


def label_areas(
    mask: BoolArray, area_m2_per_row: FloatArray, connectivity: Connectivity
) -> npt.NDArray[np.float64]:
    """Area (m²) of each label of ``mask`` in one block (index 0: outside the mask), with
    the block's per-row cell areas; the labels are those of :func:`block_summary`."""
    labels, n = ndimage.label(mask, structure=structure(connectivity))
    weights = np.broadcast_to(np.asarray(area_m2_per_row, np.float64).reshape(-1, 1), mask.shape)
    areas = np.bincount(labels.ravel(), weights=weights.ravel(), minlength=n + 1)
    areas[0] = 0.0
    return np.asarray(areas, np.float64)


def merge_block_sums(
    summaries: list[list[BlockSummary]],
    values: list[list[npt.NDArray[np.float64]]],
    connectivity: Connectivity,
) -> list[list[npt.NDArray[np.float64]]]:
    """Per block, per local label: the sum of ``values`` over its global component (e.g. a
    triggerable component's whole area across blocks); label 0 gets 0."""
    rows, cols = len(summaries), len(summaries[0])
    component, offsets = _global_components(summaries, connectivity)
    local = np.concatenate([values[i][j] for i in range(rows) for j in range(cols)])
    sums = np.asarray(np.bincount(component, weights=local), np.float64)[component]
    out: list[list[npt.NDArray[np.float64]]] = []
    for i in range(rows):
        row: list[npt.NDArray[np.float64]] = []
        for j in range(cols):
            part = sums[offsets[i, j] : offsets[i, j] + summaries[i][j].n + 1].copy()
            part[0] = 0.0
            row.append(part)
        out.append(row)
    return out


def connected_from_lookup(
    domain: BoolArray, connectivity: Connectivity, lookup: npt.NDArray[np.bool_]
) -> BoolArray:
    """Relabel a block and map its labels through the merged lookup (second pass)."""
    labels, n = ndimage.label(domain, structure=structure(connectivity))
    if n + 1 != lookup.size:  # the same block must give the same labels
        raise RuntimeError(f"block relabelling gave {n} labels, the summary {lookup.size - 1}")
    return np.asarray(lookup[labels])
