"""Dask wrappers of the scenario kernels: the same numpy code, block by block.

- Elementwise layers (stress, flags, classes, model layers) run per block with
  ``map_blocks``; all requested layers of a block come from one call (stacked).
- Connected components cross block borders: each block is labelled with scipy, a small
  summary per block is merged through border equivalences (union-find), and a second pass
  relabels each block (:mod:`hazardmap.kernels.connectivity`). A component spanning many
  blocks gets one answer.
- Wind redistribution needs two global sums (scoured volume, shelter weight), computed as
  dask reductions before the blockwise update.

Not available on this path (a clear error says so): the geodesic ``trigger_distance`` /
``max_propagation_m`` (Dijkstra over the whole grid) and wind caps (a global water-filling).
"""

from __future__ import annotations

import os
from typing import Any

import dask
import dask.array as dsa
import numpy as np
import numpy.typing as npt
import xarray as xr

from hazardmap.exceptions import WorkflowError
from hazardmap.fields.grid import CellSizes
from hazardmap.kernels import connectivity as kconn
from hazardmap.kernels import wind as kw

FLAG_LAYERS = ("triggerable", "remote_trigger", "hazard_class")
#: Placeholder cell sizes for blocks: only the geodesic distance uses them (not chunked).
_NO_DISTANCE = CellSizes(np.ones(1), np.ones(1))


def _tau_star_args(tau_star_pa: float | xr.DataArray) -> tuple[list[Any], bool]:
    if isinstance(tau_star_pa, xr.DataArray):
        data = tau_star_pa.data
        return [data if isinstance(data, dsa.Array) else dsa.from_array(np.asarray(data))], True
    return [], False


def compute_in_groups(tasks: list[Any], group: int | None = None) -> list[Any]:
    """``dask.compute`` of many independent block tasks, a few at a time (one per core).

    One compute over every block lets dask's scheduler read input blocks far ahead of their
    consumers (the whole DEM can end up in memory); a group per core bounds memory.
    """
    size = group or max(1, os.cpu_count() or 1)
    out: list[Any] = []
    for k in range(0, len(tasks), size):
        out.extend(dask.compute(*tasks[k : k + size]))
    return out


def components_with_trigger_dask(
    domain: dsa.Array, trig: dsa.Array, connectivity: kconn.Connectivity
) -> dsa.Array:
    """Cells of W whose connected component (across blocks) holds a T cell, lazily.

    Computes the small per-block summaries now (one pass over the inputs) and returns a dask
    array whose blocks relabel and look up their components (a second pass).
    """
    trig = trig.rechunk(domain.chunks)
    dom_blocks = domain.to_delayed()
    trig_blocks = trig.to_delayed()
    shape = dom_blocks.shape
    tasks = [
        dask.delayed(kconn.block_summary)(dom_blocks[i, j], trig_blocks[i, j], connectivity)
        for i in range(shape[0])
        for j in range(shape[1])
    ]
    flat = compute_in_groups(tasks)
    summaries = [list(flat[i * shape[1] : (i + 1) * shape[1]]) for i in range(shape[0])]
    lookup = kconn.merge_block_summaries(summaries, connectivity)

    def relabel(block: npt.NDArray[np.bool_], block_info: Any = None) -> npt.NDArray[np.bool_]:
        if block_info is None:
            return np.zeros((0, 0), bool)
        i, j = block_info[0]["chunk-location"]
        return kconn.connected_from_lookup(block, connectivity, lookup[i][j])

    return dsa.map_blocks(relabel, domain, dtype=bool, meta=np.zeros((0, 0), bool))


def scenario_arrays_dask(
    slope: xr.DataArray,
    depth: xr.DataArray,
    density_kg_m3: float,
    tau_star_pa: float | xr.DataArray,
    params: Any,
    layers: tuple[str, ...],
) -> dict[str, dsa.Array]:
    """Lazy per-scenario layers on dask arrays; same numbers as the in-memory path."""
    from hazardmap.fields.hazard import scenario_arrays, scenario_masks

    if params.trigger_distance or params.max_propagation_m is not None:
        raise WorkflowError(
            "trigger_distance / max_propagation_m need the whole grid (geodesic distance) and "
            "are not available in chunked runs yet; run without --chunks, or drop them"
        )
    s = slope.data
    d = (
        depth.data
        if isinstance(depth.data, dsa.Array)
        else dsa.from_array(np.asarray(depth.values), chunks=s.chunks)
    )
    d = d.rechunk(s.chunks)
    extra, raster_tau = _tau_star_args(tau_star_pa)
    extra = [e.rechunk(s.chunks) for e in extra]

    def tau_of(args: tuple[Any, ...]) -> Any:
        return args[0] if raster_tau else tau_star_pa

    def mask_block(which: str) -> Any:
        def fn(sb: Any, db: Any, *rest: Any) -> npt.NDArray[np.bool_]:
            m = scenario_masks(sb, db, density_kg_m3, tau_of(rest), params)
            return np.asarray(getattr(m, which))

        return fn

    domain = dsa.map_blocks(mask_block("domain"), s, d, *extra, dtype=bool)
    trig = dsa.map_blocks(mask_block("trig"), s, d, *extra, dtype=bool)
    connected = components_with_trigger_dask(domain, trig, params.connectivity)

    def layers_block(sb: Any, db: Any, cb: Any, *rest: Any) -> npt.NDArray[np.float32]:
        arrays = scenario_arrays(
            sb,
            db,
            density_kg_m3,
            tau_of(rest),
            params,
            _NO_DISTANCE,  # cell sizes serve only trigger_distance, refused above
            layers,
            connected=cb,
        )
        return np.stack([arrays[n].astype(np.float32) for n in layers])

    stacked = dsa.map_blocks(
        layers_block,
        s,
        d,
        connected,
        *extra,
        dtype=np.float32,
        new_axis=0,
        chunks=((len(layers),), *s.chunks),
    )
    return {
        name: stacked[k].astype(np.uint8) if name in FLAG_LAYERS else stacked[k]
        for k, name in enumerate(layers)
    }


def wind_exposure_dask(
    dem: xr.DataArray,
    sizes: CellSizes,
    from_deg: float,
    dmax_m: float,
    sector_deg: float,
    step_deg: float,
) -> dsa.Array:
    """Sx on a dask DEM: ``map_overlap`` with the kernel's halo (rays cross block borders)."""
    z = dem.data.astype(np.float32)
    halo = kw.halo_cells(dmax_m, sizes.dx_m, sizes.dy_m)
    row_starts = np.cumsum((0, *z.chunks[0]))
    ny = dem.shape[0]

    def block_fn(block: Any, block_info: Any = None) -> Any:
        if block_info is None:
            return np.zeros((0, 0), np.float32)
        i = block_info[0]["chunk-location"][0]
        g0, g1 = int(row_starts[i]) - halo, int(row_starts[i + 1]) + halo
        rows = np.clip(np.arange(g0, g1), 0, ny - 1)
        sx = kw.upwind_slope_sx(
            block, sizes.dx_m[rows], sizes.dy_m[rows], from_deg, dmax_m, sector_deg, step_deg
        )
        return sx[halo:-halo, halo:-halo]

    padded = dsa.overlap.overlap(z, depth={0: halo, 1: halo}, boundary=np.nan)
    return padded.map_blocks(
        block_fn, dtype=np.float32, chunks=z.chunks, meta=np.zeros((0, 0), np.float32)
    )


def wind_loaded_depth_dask(
    depth: dsa.Array,
    sx: dsa.Array,
    sizes: CellSizes,
    strength: float,
    max_factor: float | None,
    max_depth_m: float | None,
) -> dsa.Array:
    """Mass-conserving redistribution with the two global sums computed by dask."""
    if max_factor is not None or max_depth_m is not None:
        raise WorkflowError(
            "wind caps (max_factor, max_depth_m) need a global water-filling and are not "
            "available in chunked runs; run without --chunks, or drop the caps"
        )
    area = dsa.from_array(
        np.broadcast_to(sizes.area_m2.reshape(-1, 1), depth.shape), chunks=depth.chunks
    )
    sums = dsa.map_blocks(
        lambda h, x, a: kw.scour_budget(h, x, strength, a)[None, None, :],
        depth,
        sx,
        area,
        dtype=np.float64,
        new_axis=2,
        chunks=(*((1,) * len(c) for c in depth.chunks), (2,)),
    ).sum(axis=(0, 1))
    scoured, weight = (float(v) for v in sums.compute())
    gain_per_weight = scoured / weight if weight > 0 else 0.0
    return dsa.map_blocks(
        lambda h, x: kw.apply_redistribution(h, x, strength, gain_per_weight, weight > 0),
        depth,
        sx,
        dtype=np.float32,
    )
