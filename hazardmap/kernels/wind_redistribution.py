"""Wind redistribution kernel: mass-conserving scour and deposition of snow by Sx.

Plain numpy on a (y, x) block; depth is vertical (h_∥, m), Sx (degrees) is the maximum
upwind slope of :mod:`hazardmap.kernels.wind_exposure`, NaN is nodata.

Mass-conserving redistribution (scour and deposition)
-----------------------------------------------------
:func:`redistribute_depth` turns a vertical snow depth h_∥ into a wind-loaded depth h_w:

1. Exposed cells (Sx < 0) lose the fraction s = min(1, k·tan|Sx|) of their snow, k being the
   dimensionless ``strength`` (default 1: a cell 10° below its upwind horizon loses 18 %,
   one 45° below loses all). Since s ≤ 1, h_w ≥ 0.
2. The scoured volume V = Σ s·h·A (A the cell area) is deposited on sheltered cells
   (Sx > 0) as a depth gain λ·tan(Sx), with λ chosen so that the deposited volume is V.
3. Optional caps (``max_depth_m`` on h_w, ``max_factor`` on h_w/h) limit each sheltered
   cell's gain; the excess goes to the uncapped sheltered cells (exact water-filling). If
   every sheltered cell is full, the scour is scaled down so that only what fits is removed.
4. Cells with Sx = 0 (flat open terrain), or NaN Sx where the depth is valid (treated as 0),
   are left exactly unchanged; NaN depth stays NaN and takes no part.
5. The budget is the whole block, or each region of ``labels`` separately; volumes are
   summed in float64, so Σ h_w·A = Σ h·A to rounding (relative error ~1e-15 before the
   cast back to the input's float dtype).

Assumptions: redistribution is non-local within a budget (snow scoured anywhere in the block
or region is spread over all its sheltered cells in proportion to tan Sx; no transport path
or fetch is modelled); a block is its own budget, so for a tiled/dask run pass ``labels`` or
run it on the whole snow region. The strength k is an engineering choice to be calibrated,
not a value from Winstral et al. (2002), who use Sx as a statistical predictor of depth.

References: Winstral, A., Elder, K., Davis, R. E. (2002), Spatial snow modeling of
wind-redistributed snow using terrain-based parameters, J. Hydrometeorol. 3, 524–538
(definition of Sx, dmax, the 30° sector in 5° steps); Winstral, A., Marks, D. (2002),
Simulating wind fields and snow redistribution using terrain-based parameters to model snow
accumulation and melt over a semi-arid mountain catchment, Hydrol. Process. 16, 3585–3603.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.floating]

#: Default scour strength k (dimensionless): fraction of the snow removed per unit of
#: tan|Sx| on exposed cells. An engineering default to calibrate, not a published value.
WIND_STRENGTH: Final = 1.0


def _cell_area(cell_area_m2: float | FloatArray | None, shape: tuple[int, int]) -> np.ndarray:
    """Cell area (m²) broadcast to ``shape``: float, one value per row (ny,), or (ny, nx)."""
    if cell_area_m2 is None:
        return np.ones(shape)
    area = np.asarray(cell_area_m2, dtype=np.float64)
    if area.ndim == 1 and area.shape == (shape[0],):
        area = area[:, None]
    try:
        area = np.broadcast_to(area, shape)
    except ValueError as err:
        raise ValueError(
            f"cell_area_m2 must be a float, one value per row ({shape[0]},) or the grid "
            f"shape {shape}, got shape {area.shape}"
        ) from err
    return area


def _group_cumsum(x: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Inclusive cumulative sum of ``x`` restarting at each index in ``starts``."""
    total = np.cumsum(x)
    before = np.concatenate([[0.0], total])[starts]
    lengths = np.diff(np.concatenate([starts, [x.size]]))
    out: np.ndarray = total - np.repeat(before, lengths)
    return out


def _fill_capped(
    group: np.ndarray, shape: np.ndarray, area: np.ndarray, cap: np.ndarray, volume: np.ndarray
) -> np.ndarray:
    """Water-filling: depth gains min(λ_g·shape, cap) with Σ gain·area = volume per group.

    Args:
        group: budget index per receiving cell (int).
        shape: gain per unit λ (dimensionless, > 0), here tan Sx.
        area: cell area (m²), > 0.
        cap: largest gain (m) per cell, ≥ 0, may be inf.
        volume: volume (m³) to place per budget index.

    Returns:
        Depth gain (m) per receiving cell; where a budget's caps hold less than its volume,
        every cell of it is filled to its cap.
    """
    if group.size == 0:
        return np.zeros(0)
    breakpoint_ = cap / shape  # λ at which a cell reaches its cap
    order = np.lexsort((breakpoint_, group))
    grp, lam_b = group[order], breakpoint_[order]
    ga = (shape * area)[order]
    capped_vol = np.where(np.isfinite(cap), cap * area, 0.0)[order]
    starts = np.flatnonzero(np.concatenate([[True], grp[1:] != grp[:-1]]))
    lengths = np.diff(np.concatenate([starts, [grp.size]]))
    cum_cap = _group_cumsum(capped_vol, starts)
    cum_ga = _group_cumsum(ga, starts)
    tot_ga = np.repeat(cum_ga[starts + lengths - 1], lengths)
    finite = np.isfinite(lam_b)
    placed_at = np.full(grp.size, np.inf)
    tail = np.maximum(tot_ga - cum_ga, 0.0)
    placed_at[finite] = cum_cap[finite] + lam_b[finite] * tail[finite]
    target = volume[grp]
    position = np.arange(grp.size)
    first = np.minimum.reduceat(np.where(placed_at >= target, position, grp.size), starts)
    first = np.minimum(first, starts + lengths)  # all capped → one past the group's end
    # Sums over the group's cells before ``first`` (cum[first − 1], or 0 at the start).
    prev_cap = np.where(first > starts, np.concatenate([[0.0], cum_cap])[first], 0.0)
    prev_ga = np.where(first > starts, np.concatenate([[0.0], cum_ga])[first], 0.0)
    rest_ga = cum_ga[starts + lengths - 1] - prev_ga
    lam = np.zeros(starts.size)
    open_ = (first < starts + lengths) & (rest_ga > 0)
    lam[open_] = np.maximum(volume[grp[starts]][open_] - prev_cap[open_], 0.0) / rest_ga[open_]
    is_capped = position < np.repeat(first, lengths)
    cap_sorted = cap[order]
    gain_sorted = np.where(
        is_capped, cap_sorted, np.minimum(np.repeat(lam, lengths) * shape[order], cap_sorted)
    )
    gain = np.empty_like(gain_sorted)
    gain[order] = gain_sorted
    return gain


def _gain_cap(h: np.ndarray, max_factor: float | None, max_depth_m: float | None) -> np.ndarray:
    """Largest depth gain (m) per receiving cell from the optional caps (inf if none)."""
    cap = np.full(h.shape, np.inf)
    if max_depth_m is not None:
        if not (math.isfinite(max_depth_m) and max_depth_m >= 0):
            raise ValueError(f"max_depth_m must be a depth ≥ 0 in metres, got {max_depth_m!r}")
        cap = np.minimum(cap, np.maximum(max_depth_m - h, 0.0))
    if max_factor is not None:
        if not (math.isfinite(max_factor) and max_factor >= 1):
            raise ValueError(f"max_factor must be a ratio ≥ 1 (h_w/h), got {max_factor!r}")
        cap = np.minimum(cap, (max_factor - 1.0) * h)
    return cap


def _budget_index(labels: npt.ArrayLike | None, valid: np.ndarray) -> tuple[np.ndarray, int]:
    """Budget index (0..n−1) per valid cell, from ``labels`` or one budget for all."""
    if labels is None:
        return np.zeros(int(valid.sum()), dtype=np.int64), 1
    lab = np.asarray(labels)
    if lab.shape != valid.shape:
        raise ValueError(f"labels must have the depth's shape {valid.shape}, got {lab.shape}")
    if not (np.issubdtype(lab.dtype, np.integer) or lab.dtype == np.bool_):
        raise ValueError(f"labels must be an integer region array, got dtype {lab.dtype}")
    uniq, index = np.unique(lab[valid], return_inverse=True)
    return index.astype(np.int64), int(uniq.size)


#: Largest |placed / scoured − 1| of :func:`redistribute_depth` taken for rounding (all of
#: the scoured volume placed): far above the sums' rounding (~1e-16 per term), far below any
#: cap that binds.
KEPT_ROUNDING = 1e-12


def redistribute_depth(
    depth_m: FloatArray,
    sx_deg: FloatArray,
    strength: float = WIND_STRENGTH,
    *,
    max_factor: float | None = None,
    max_depth_m: float | None = None,
    cell_area_m2: float | FloatArray | None = None,
    labels: npt.ArrayLike | None = None,
) -> FloatArray:
    """Wind-loaded vertical snow depth h_w (m) by mass-conserving scour and deposition.

    .. math::
        h_w = h\\,(1 − s)\\ \\text{where } Sx < 0,\\quad s = \\min(1, k \\tan|Sx|);\\qquad
        h_w = h + \\min(λ \\tan Sx,\\ c)\\ \\text{where } Sx > 0;\\qquad
        Σ h_w A = Σ h A

    with λ (m) set per budget so the deposited volume equals the scoured one and c the
    optional gain cap. Scheme, caps and assumptions: see the module docstring.

    Args:
        depth_m: vertical snow depth h_∥ (m), ≥ 0, shape (ny, nx); NaN is nodata.
        sx_deg: maximum upwind slope Sx (degrees), same shape; NaN is treated as 0.
        strength: scour strength k (dimensionless, ≥ 0): fraction removed per unit tan|Sx|.
        max_factor: optional largest h_w/h on receiving cells (dimensionless, ≥ 1).
        max_depth_m: optional largest h_w (m) on receiving cells (deeper cells get nothing).
        cell_area_m2: cell area (m²): float, one value per row (ny,), or (ny, nx); default
            uniform. Pass the true areas on a geographic grid to conserve true volume.
        labels: optional integer regions, same shape; each value is a separate budget.

    Returns:
        h_w (m), shape of ``depth_m``, its float dtype (float64 for integer input), ≥ 0;
        NaN where ``depth_m`` is NaN.
    """
    h_in = _checked_depth(depth_m, sx_deg, strength)
    valid = np.isfinite(h_in)
    h = h_in[valid].astype(np.float64)
    if np.any(h < 0):
        raise ValueError(f"depth_m must be ≥ 0 (metres), got minimum {h.min()!r}")
    area = _cell_area(cell_area_m2, h_in.shape)[valid]
    if not (np.all(np.isfinite(area)) and np.all(area > 0)):
        raise ValueError("cell_area_m2 must be finite and positive (m²) on valid depth cells")
    budget, n_budgets = _budget_index(labels, valid)
    tan_sx = _tan_sx(np.asarray(sx_deg, dtype=np.float64)[valid])
    out = h.copy()
    exposed = (tan_sx < 0) & (h > 0) & (strength > 0)
    frac = np.minimum(1.0, strength * -tan_sx[exposed])
    scoured = np.bincount(
        budget[exposed], weights=frac * h[exposed] * area[exposed], minlength=n_budgets
    )
    sheltered = tan_sx > 0
    cap = _gain_cap(h[sheltered], max_factor, max_depth_m)
    gain = _fill_capped(budget[sheltered], tan_sx[sheltered], area[sheltered], cap, scoured)
    placed = np.bincount(budget[sheltered], weights=gain * area[sheltered], minlength=n_budgets)
    kept = _placed_fraction(placed, scoured)
    out[exposed] = h[exposed] * (1.0 - frac * np.minimum(kept[budget[exposed]], 1.0))
    out[sheltered] = h[sheltered] + gain
    result = np.full(h_in.shape, np.nan, dtype=h_in.dtype)
    result[valid] = out
    return result


def _placed_fraction(placed: npt.ArrayLike, scoured: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Placed / scoured volume per budget (0 where nothing is scoured).

    Where no cap binds, the deposit places all of V up to the rounding of the two sums
    (placed / V = 1 ± a few ulps, which way depending on the machine's summation): 1 then,
    so that a fully scoured cell keeps exactly nothing, as in the blockwise form.
    """
    v = np.asarray(scoured, dtype=np.float64)
    kept = np.divide(np.asarray(placed, dtype=np.float64), v, out=np.zeros(v.shape), where=v > 0)
    kept[np.abs(kept - 1.0) <= KEPT_ROUNDING] = 1.0
    return kept


def _checked_depth(depth_m: FloatArray, sx_deg: FloatArray, strength: float) -> np.ndarray:
    """The depth as a float array, after checking shapes and the strength."""
    h_in = np.asarray(depth_m)
    if not np.issubdtype(h_in.dtype, np.floating):
        h_in = h_in.astype(np.float64)
    sx_shape = np.shape(sx_deg)
    if h_in.ndim != 2 or sx_shape != h_in.shape:
        raise ValueError(
            f"depth_m and sx_deg must be 2-D arrays of one shape, got {h_in.shape} and {sx_shape}"
        )
    if not (math.isfinite(strength) and strength >= 0):
        raise ValueError(f"strength must be a finite number ≥ 0, got {strength!r}")
    return h_in


# --- Blockwise form (no caps) for chunked runs ---------------------------------------------
# Without caps the deposit is λ·tan Sx with λ = V / Σ(tan Sx · A) over sheltered cells, so a
# chunked run needs only two global sums: :func:`scour_budget` per block, summed, then
# :func:`apply_redistribution` per block. Same numbers as :func:`redistribute_depth` without
# caps (up to the order of floating-point summation).


def _tan_sx(sx_deg: FloatArray) -> np.ndarray:
    sx = np.nan_to_num(np.asarray(sx_deg, dtype=np.float64), nan=0.0)
    return np.tan(np.radians(np.clip(sx, -89.999, 89.999)))


def scour_budget(
    depth_m: FloatArray, sx_deg: FloatArray, strength: float, cell_area_m2: FloatArray
) -> npt.NDArray[np.float64]:
    """Block sums for the uncapped redistribution: [scoured volume V (m³), Σ tan Sx · A (m²)].

    .. math:: V = Σ_{Sx<0} \\min(1, k \\tan|Sx|)\\, h A,\\qquad W = Σ_{Sx>0} \\tan(Sx)\\, A

    Args:
        depth_m: vertical depth h (m), NaN is nodata.
        sx_deg: Sx (degrees), NaN treated as 0.
        strength: scour strength k (dimensionless).
        cell_area_m2: cell area A (m²), same shape.
    """
    h = np.asarray(depth_m, dtype=np.float64)
    valid = np.isfinite(h)
    tan_sx = _tan_sx(sx_deg)
    area = np.asarray(cell_area_m2, dtype=np.float64)
    exposed = valid & (tan_sx < 0) & (h > 0) & (strength > 0)
    frac = np.minimum(1.0, strength * -tan_sx[exposed])
    scoured = float(np.sum(frac * h[exposed] * area[exposed]))
    sheltered = valid & (tan_sx > 0)
    weight = float(np.sum(tan_sx[sheltered] * area[sheltered]))
    return np.array([scoured, weight])


def apply_redistribution(
    depth_m: FloatArray,
    sx_deg: FloatArray,
    strength: float,
    gain_per_weight_m: float,
    has_shelter: bool,
) -> npt.NDArray[np.float32]:
    """Uncapped redistribution of one block given the global λ = V/W (m), float32 out.

    Exposed cells lose min(1, k tan|Sx|) of their depth (only if some cell is sheltered,
    otherwise nothing moves); sheltered cells gain λ tan Sx.
    """
    h = np.asarray(depth_m, dtype=np.float64)
    out = h.copy()
    if has_shelter:
        tan_sx = _tan_sx(sx_deg)
        valid = np.isfinite(h)
        exposed = valid & (tan_sx < 0) & (h > 0) & (strength > 0)
        out[exposed] = h[exposed] * (1.0 - np.minimum(1.0, strength * -tan_sx[exposed]))
        sheltered = valid & (tan_sx > 0)
        out[sheltered] = h[sheltered] + gain_per_weight_m * tan_sx[sheltered]
    return out.astype(np.float32)
