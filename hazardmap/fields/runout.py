"""Runout of the triggerable zones and the thalweg trap (issue 16).

The paper's application: a collapse triggered on flat terrain (a thalweg) propagates through
the weak layer to a slope with τ > τ*, which releases "and possibly buries the people who
triggered the collapse in the thalweg". This module routes the Flow-Py runout
(:func:`hazardmap.kernels.runout.runout`) from each scenario's triggerable cells and
combines it with the connectivity pass:

- **release zones** are the connected components of the triggerable cells T (the
  connectivity pass's 4- or 8-neighbourhood), labelled 1, 2, … in raster order;
- **runout**: every release cell is routed (or a deterministic subsample, see
  :class:`RunoutParams`). A zone's window is its bounding box plus a halo of
  (z_release_max − z_min)/tan α + 2 cells: no path can leave it (the energy-line height
  z_δ = z_release − z − s·tan α must stay > 0 along a path of length s ≥ the straight
  distance). The zones of one collapse component are routed in one kernel call on the union
  of their windows; release cells are independent, so the result equals one whole-grid call
  cell for cell;
- **trap**: a remote-trigger cell reached by the runout of a zone in its own collapse
  component W (so its own collapse can release that zone);
- **exposure_class**: 0 not reached, 1 runout zone, 2 trap, 3 release zone (255 nodata).

Chunked (dask) runs gather the DEM and the hazard classes into memory (the runout needs
whole zones and their windows, which cross blocks) and return the layers chunked like the
DEM: the runout needs the grid to fit in memory once (about 30 B per cell).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr
from scipy import ndimage

from hazardmap.exceptions import UnsupportedError
from hazardmap.fields import backend
from hazardmap.fields.grid import CellSizes
from hazardmap.fields.layers import FLAG_NODATA, RUNOUT_LAYERS, cf_attrs
from hazardmap.kernels import connectivity as kconn
from hazardmap.kernels import runout as kr
from hazardmap.kernels.classification import HazardClass

#: Largest grid a chunked run gathers for the runout (8192², ~160 B per cell at worst: the
#: DEM, labels, the results and the kernel's 88 B/cell output stack per thread on a
#: grid-wide window).
MAX_GATHERED_CELLS = 8192 * 8192

#: Issue 13: largest grid whose scenarios are routed side by side (:func:`scenario_workers`):
#: 2048², where each scenario in flight holds up to ~1.1 GiB of working memory (a run
#: routes only as many side by side as its budget holds: ``run_memory.runout_scenarios``).
SIDE_BY_SIDE_CELLS = 2**22

F64 = npt.NDArray[np.float64]
I32 = npt.NDArray[np.int32]
Bool = npt.NDArray[np.bool_]


class ExposureClass:
    """Values of the ``exposure_class`` layer."""

    NOT_REACHED = 0  #: no runout reaches the cell
    RUNOUT = 1  #: inside the runout of a release zone
    TRAP = 2  #: remote-trigger cell reached by a zone of its own collapse component
    RELEASE = 3  #: triggerable cell (part of a release zone)


@dataclass(frozen=True)
class RunoutParams:
    """``[runout]``: Flow-Py parameters (com4FlowPy's defaults) and the release-cell budget.

    alpha_deg: travel angle α of the energy line (°, com4FlowPy ``alpha`` = 25).
    exponent: Holmgren exponent (com4FlowPy ``exp`` = 8; 1 spreads widely, large values
    follow the steepest descent). flux_threshold: smallest flux routed on (``flux_threshold``
    = 3e-4). max_z_delta_m: cap of the energy-line height (m, ``max_z`` = 8848, no cap).
    release_stride: route only the highest cell of each zone in each ``release_stride`` ×
    ``release_stride`` block (:func:`block_tops`); 1 routes every cell, like com4FlowPy.
    max_release_cells: if set, the stride grows until at most this many cells are routed
    (at least one per zone, its highest): the cost is ~10–35 ms per routed cell on a 5 m
    DEM. Fewer routed cells give a smaller runout (a lower bound of the full one).
    dominance_flux (issue 16, session 3): 0 (default) routes every selected cell; f in
    (0, 1] skips a release cell that a higher cell of the same zone reached with flux ≥ f
    (:func:`hazardmap.kernels.runout.runout`), measured in benchmarks/results/runout.md.
    threads: threads routing release cells (numba; 1 = serial, 0 = all cores), shared
    among the scenarios where they are routed side by side (:func:`scenario_workers`). The
    layers are bit-identical for any number of threads.
    preview_mode (issue 16, session 4): com4FlowPy's ``previewMode``: within each collapse
    component, a release cell that the path of a higher release cell reached with z_δ > 0
    is not routed (hs40 of the demo: 1 875 of 101 787 cells; errors against the full
    routing in benchmarks/results/runout.md); the layers do not depend on ``threads``.
    """

    alpha_deg: float = kr.ALPHA_DEG
    exponent: int = kr.EXPONENT
    flux_threshold: float = kr.FLUX_THRESHOLD
    max_z_delta_m: float = kr.MAX_Z_DELTA_M
    release_stride: int = 1
    max_release_cells: int | None = None
    dominance_flux: float = 0.0
    threads: int = 1
    preview_mode: bool = False

    @property
    def n_threads(self) -> int:
        """The threads a run uses: :attr:`threads`, or all cores for 0."""
        return self.threads if self.threads > 0 else kr.available_threads()

    def shared(self, workers: int) -> RunoutParams:
        """These parameters for one of ``workers`` scenarios routed side by side: the
        threads split among them (at least one each; the layers do not depend on it)."""
        return replace(self, threads=max(1, self.n_threads // max(workers, 1)))


def scenario_workers(
    params: RunoutParams, scenarios: int, cells: int, most: int | None = None
) -> int:
    """Issue 13: how many scenarios' runouts are routed side by side, each on its share of
    :attr:`RunoutParams.n_threads` (:meth:`RunoutParams.shared`); at most ``most``.

    The scenarios are independent, and a scenario's own threads share little in preview
    mode (the demo's 5 scenarios: 1.11-1.14 s on 2 threads against 1.16-1.24 s on one; 3
    scenarios on 2048² cells of the benchmark DEM 13.6 s against 8.9-9.2 s side by side).
    Only grids up to :data:`SIDE_BY_SIDE_CELLS`: each scenario in flight holds its own
    working memory.
    """
    if cells > SIDE_BY_SIDE_CELLS:
        return 1
    workers = max(1, min(scenarios, params.n_threads))
    return workers if most is None else max(1, min(workers, most))


def label_components(mask: Bool, connectivity: kconn.Connectivity) -> I32:
    """Connected components of ``mask`` labelled 1, 2, … in raster order (0 outside)."""
    labels, _ = ndimage.label(mask, structure=kconn.structure(connectivity))
    return np.asarray(labels, dtype=np.int32)


def block_tops(
    dem: F64, zones: I32, stride: int, order: tuple[npt.NDArray[np.int64], ...] | None = None
) -> Bool:
    """The highest cell of each zone in each ``stride`` × ``stride`` block of the grid.

    Blocks are aligned to the grid's origin (so the choice does not depend on chunks); ties
    in elevation go as in :func:`~hazardmap.kernels.runout.release_order`. Stride 1 gives
    every release cell; every zone keeps its highest cell at any stride. ``order``: the
    release order of ``dem`` and ``zones`` if already sorted (the bisection of
    :func:`routed_cells` sorts once).
    """
    rows, cols, ids = order if order is not None else kr.release_order(dem, zones)
    nbx = -(-zones.shape[1] // stride)
    nby = -(-zones.shape[0] // stride)
    key = (ids * nby + rows // stride) * nbx + cols // stride
    _, first = np.unique(key, return_index=True)
    out = np.zeros(zones.shape, dtype=bool)
    out[rows[first], cols[first]] = True
    return out


def routed_cells(dem: F64, zones: I32, params: RunoutParams) -> tuple[Bool, int]:
    """The release cells that are routed, and the stride used (see :class:`RunoutParams`).

    With ``max_release_cells``: the smallest stride (from ``release_stride``, by bisection)
    whose :func:`block_tops` fit the budget; each zone's highest cell if none does.
    """
    lo = params.release_stride
    order = kr.release_order(dem, zones)  # highest first, sorted once for every stride
    routed = block_tops(dem, zones, lo, order)
    budget = params.max_release_cells
    if budget is None or int(routed.sum()) <= budget:
        return routed, lo
    hi = max(lo + 1, max(zones.shape))
    best = block_tops(dem, zones, hi, order)
    if int(best.sum()) > budget:
        return best, hi
    while hi - lo > 1:  # invariant: hi fits, lo does not
        mid = (lo + hi) // 2
        cand = block_tops(dem, zones, mid, order)
        if int(cand.sum()) <= budget:
            hi, best = mid, cand
        else:
            lo = mid
    return best, hi


def _window(
    cells: tuple[slice, slice], halo_m: float, sizes: CellSizes, shape: tuple[int, int]
) -> tuple[slice, slice]:
    rs, cs = cells
    step = float(min(sizes.dx_m.min(), sizes.dy_m.min()))  # all rows: geographic grids
    halo = math.ceil(max(halo_m, 0.0) / step) + 2
    return (
        slice(max(rs.start - halo, 0), min(rs.stop + halo, shape[0])),
        slice(max(cs.start - halo, 0), min(cs.stop + halo, shape[1])),
    )


def zone_window(
    dem: F64, routed: Bool, box: tuple[slice, slice], sizes: CellSizes, tan_alpha: float
) -> tuple[slice, slice]:
    """The window no path from the routed cells can leave (module docstring); ``routed``
    is the zone's routed cells on ``box`` (its bounding box).

    The halo uses the grid's lowest cell first, then the lowest cell of that window (every
    reachable cell lies in the first window, so its minimum bounds the drop as well).
    """
    z_top = float(np.nanmax(dem[box][routed]))
    win = _window(box, (z_top - float(np.nanmin(dem))) / tan_alpha, sizes, dem.shape)
    return _window(box, (z_top - float(np.nanmin(dem[win]))) / tan_alpha, sizes, dem.shape)


@dataclass
class RunoutFields:
    """Runout of all zones of one scenario (whole-grid arrays)."""

    reach: Bool
    z_delta_m: F64
    travel_angle_deg: F64
    release_zone: I32
    trap: Bool
    routed: Bool  #: release cells routed (the selection minus the dominated cells)

    @classmethod
    def empty(cls, shape: tuple[int, int]) -> RunoutFields:
        nan = np.full(shape, np.nan)
        zeros = np.zeros(shape, dtype=bool)
        return cls(zeros, nan, nan.copy(), np.zeros(shape, np.int32), zeros.copy(), zeros.copy())

    def add(self, win: tuple[slice, slice], res: kr.RunoutResult) -> None:
        """Fold one group's result on ``win`` in: z_δ and travel angle by max, the zone by
        the largest z_δ (ties: the smaller label), as one kernel call on all zones would."""
        old_zd, old_zone = self.z_delta_m[win], self.release_zone[win]
        new_zd = res.z_delta_m
        tie = (new_zd == old_zd) & (res.release_zone < old_zone)
        better = res.reach & (~self.reach[win] | (new_zd > old_zd) | tie)
        self.release_zone[win] = np.where(better, res.release_zone, old_zone)
        self.z_delta_m[win] = np.fmax(old_zd, new_zd)
        self.travel_angle_deg[win] = np.fmax(self.travel_angle_deg[win], res.travel_angle_deg)
        self.reach[win] |= res.reach
        self.routed[win] |= res.routed


def _union(a: tuple[slice, slice] | None, b: tuple[slice, slice]) -> tuple[slice, slice]:
    if a is None:
        return b
    return (
        slice(min(a[0].start, b[0].start), max(a[0].stop, b[0].stop)),
        slice(min(a[1].start, b[1].start), max(a[1].stop, b[1].stop)),
    )


def group_windows(
    dem: F64, zones: I32, routed: Bool, domain_labels: I32, sizes: CellSizes, tan_alpha: float
) -> dict[int, tuple[slice, slice]]:
    """Per collapse component (W label) holding zones: the union of its zones' windows."""
    comp_of = np.zeros(int(zones.max()) + 1, dtype=np.int64)
    comp_of[zones[zones > 0]] = domain_labels[zones > 0]  # T ⊂ W: one component per zone
    windows: dict[int, tuple[slice, slice]] = {}
    for k, box in enumerate(ndimage.find_objects(zones), start=1):
        if box is None:
            continue
        win = zone_window(dem, routed[box] & (zones[box] == k), (box[0], box[1]), sizes, tan_alpha)
        windows[int(comp_of[k])] = _union(windows.get(int(comp_of[k])), win)
    return windows


def route_zones(
    dem: F64, zones: I32, domain_labels: I32, remote: Bool, sizes: CellSizes, params: RunoutParams
) -> RunoutFields:
    """Route the routed cells of each collapse component's zones together on the union of
    their windows (exact: release cells are independent); traps per component."""
    routed, _ = routed_cells(dem, zones, params)
    out = RunoutFields.empty(zones.shape)
    tan_alpha = math.tan(math.radians(params.alpha_deg))
    for comp, win in group_windows(dem, zones, routed, domain_labels, sizes, tan_alpha).items():
        mine = (domain_labels[win] == comp) & routed[win]
        res = kr.runout(
            dem[win],
            np.where(mine, zones[win], 0).astype(np.int32),
            sizes.dx_m[win[0]],
            sizes.dy_m[win[0]],
            alpha_deg=params.alpha_deg,
            exponent=params.exponent,
            flux_threshold=params.flux_threshold,
            max_z_delta_m=params.max_z_delta_m,
            n_threads=params.n_threads,
            dominance_flux=params.dominance_flux,
            preview=params.preview_mode,
        )
        out.trap[win] |= res.reach & remote[win] & (domain_labels[win] == comp)
        out.add(win, res)
    return out


def runout_arrays(
    dem: npt.NDArray[np.floating[Any]],
    hazard: npt.NDArray[np.uint8],
    sizes: CellSizes,
    params: RunoutParams,
    connectivity: kconn.Connectivity = 8,
) -> dict[str, npt.NDArray[Any]]:
    """The :data:`RUNOUT_LAYERS` of one scenario from its DEM and ``hazard_class``."""
    return scenario_runout(dem, hazard, sizes, params, connectivity)[0]


def scenario_runout(
    dem: npt.NDArray[np.floating[Any]],
    hazard: npt.NDArray[np.uint8],
    sizes: CellSizes,
    params: RunoutParams,
    connectivity: kconn.Connectivity = 8,
) -> tuple[dict[str, npt.NDArray[Any]], RunoutFields]:
    """:func:`runout_arrays` and the whole-grid :class:`RunoutFields` behind them."""
    kr.check_parameters(
        params.alpha_deg, params.exponent, params.flux_threshold, params.max_z_delta_m
    )
    z = np.asarray(dem, dtype=np.float64)
    valid = hazard != HazardClass.NODATA
    trig = hazard == HazardClass.TRIGGERABLE
    domain = valid & (hazard != HazardClass.NO_SNOW)
    zones = label_components(trig, connectivity)
    wlab = label_components(domain, connectivity)
    f = route_zones(z, zones, wlab, hazard == HazardClass.REMOTE_TRIGGER, sizes, params)
    reach = f.reach & valid
    exposure = np.full(hazard.shape, ExposureClass.NOT_REACHED, dtype=np.uint8)
    exposure[reach] = ExposureClass.RUNOUT
    exposure[f.trap & valid] = ExposureClass.TRAP
    exposure[trig] = ExposureClass.RELEASE
    exposure[~valid] = FLAG_NODATA
    flag = np.where(valid, reach, FLAG_NODATA).astype(np.uint8)
    layers: dict[str, npt.NDArray[Any]] = {
        "runout_reach": flag,
        "runout_z_delta": np.where(reach, f.z_delta_m, np.nan).astype(np.float32),
        "runout_travel_angle": np.where(reach, f.travel_angle_deg, np.nan).astype(np.float32),
        "runout_release_zone": np.where(reach, f.release_zone, np.nan).astype(np.float32),
        "exposure_class": exposure,
    }
    return layers, f


def runout_dataset(
    dem: xr.DataArray,
    hazard: xr.DataArray,
    sizes: CellSizes,
    params: RunoutParams,
    connectivity: kconn.Connectivity = 8,
) -> xr.Dataset:
    """The runout layers of one scenario as a Dataset on the DEM's (y, x) grid.

    Chunked inputs are gathered into memory (see the module docstring) and the layers are
    returned chunked like the DEM; more than :data:`MAX_GATHERED_CELLS` cells are refused.
    """
    lazy = backend.is_lazy(dem) or backend.is_lazy(hazard)
    if lazy and dem.size > MAX_GATHERED_CELLS:
        raise UnsupportedError(
            f"[runout] on a chunked run gathers the grid into memory; {dem.size} cells are "
            f"more than {MAX_GATHERED_CELLS} (~{MAX_GATHERED_CELLS * 150 / 2**30:.0f} GiB "
            "with the kernel's output stack): map a smaller area, or drop [runout]"
        )
    arrays = runout_arrays(
        np.asarray(dem.values), np.asarray(hazard.values), sizes, params, connectivity
    )
    ds = xr.Dataset(coords={"y": dem["y"], "x": dem["x"]})
    for name, values in arrays.items():
        ds[name] = (("y", "x"), values, dict(cf_attrs(name)))
    if lazy:
        ref = dem if backend.is_lazy(dem) else hazard
        ds = ds.chunk(dict(ref.chunksizes))
    return ds


__all__ = [
    "MAX_GATHERED_CELLS",
    "RUNOUT_LAYERS",
    "ExposureClass",
    "RunoutFields",
    "RunoutParams",
    "block_tops",
    "group_windows",
    "label_components",
    "routed_cells",
    "runout_arrays",
    "runout_dataset",
    "scenario_runout",
    "zone_window",
]
