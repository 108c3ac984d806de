"""The streamed in-memory run (issue 13): compute by row strips, write each strip, drop it.

An in-memory run of a large grid held its whole result (31 B/cell) and its intermediates
before writing; here only the DEM and what must be global stay in memory — per scenario the
collapse domain W, the flat zones F and the triggerable flag T (3 B/cell) for scipy's
``label``, and one scenario's component labels (4 B/cell) at a time. Two passes over strips
of :data:`STREAM_ROWS` rows, and the change layers:

1. terrain (``kernels.fused.terrain_into`` with a one-row halo), every scenario's depth,
   thickness, τ, τ/τ* and flags (``scenario_into``), the hillshade: written (``io.strips``)
   in a worker thread while the next strip is computed; triggerable areas summed as they pass;
2. per scenario: the components of W, then remote-trigger flags and classes by strip
   (``classes_into``), written the same way, the class areas summed; the classes of a
   scenario in a compared pair are kept whole (1 B/cell);
3. per compared pair (session 15): its change layer by strip (``change_class`` of the two
   kept class layers), written the same way, the cells per change class summed.

Same files as the in-memory run (tests/test_stream_run.py): the same kernels on the same
cells, statistics summed over the same strips in order, ``map_hazard``'s structure from a
4 × 4 stand-in (:func:`template`); but summary.json's ``depth_mean_m`` is a float64 strip
mean (in memory: float32, last digits) and a run without a valid depth cell keeps NaN depth
coordinates (in memory: none). Used by :func:`hazardmap.pipeline.run_workflow` for large
runs of the standard layers as NetCDF and/or GeoTIFF (:func:`streamable`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
import xarray as xr

from hazardmap.fields.change import pair_name, with_changes
from hazardmap.fields.grid import CellSizes, cell_sizes
from hazardmap.fields.layers import STANDARD_LAYERS, geotiff_standard
from hazardmap.io import geotiff
from hazardmap.io import netcdf as nc_writer
from hazardmap.io.jsonfile import write_json
from hazardmap.io.map_parts import MapStrips, PictureFeed, picture_parts
from hazardmap.io.pictures import PictureWorker, draw_pictures
from hazardmap.io.strips import GeotiffRows, StripWriters
from hazardmap.kernels import components as kcomp
from hazardmap.kernels import fused as kfused
from hazardmap.kernels.classification import change_class
from hazardmap.kernels.fused_shade import hillshade_into
from hazardmap.mapping import ScenarioInput, map_hazard
from hazardmap.mapping.coords import DepthSums
from hazardmap.mapping.core import depth_on_grid
from hazardmap.progress import log_progress, step
from hazardmap.statistics import (
    add_change_counts,
    add_sums,
    class_sums,
    finish_statistics,
    strip_area,
    summary_dict,
    trigger_sums,
    write_tables,
    zero_change_counts,
)
from hazardmap.workflow import Workflow

#: Rows per strip, a multiple of the NetCDF chunk and of the statistics' strips (512). Not
#: 1024 (session 6): strip temporaries of 8192 columns stay under glibc's 32 MB mmap limit
#: and reuse the heap (with ``statistics.strip_area`` a view, 8192² standard job: minor
#: faults 2.2 → 1.35 million, system time 6.5 → 5.1 s, RSS 1.55 → 1.50 GB, wall −2.5 s).
STREAM_ROWS = 512
#: Layers computed in the first pass (the remote-trigger flag and the classes: the second).
FIRST_PASS = ("snow_depth", "slab_thickness", "shear_stress", "stress_ratio", "triggerable")
Arr = npt.NDArray[Any]


def streamable(wf: Workflow) -> bool:
    """Whether a workflow's run can be streamed: the standard layers of the fused kernels
    (no wind, extent, forest, roughness, runout, uncertainty, τ* raster, trigger distance
    or time series), written as zlib NetCDF and/or standard GeoTIFFs; with the change
    layers of compared pairs and the PNG pictures (session 15)."""
    out, c = wf.output, wf.connectivity
    plain = all(
        s.wind is None
        and s.weak_layer.extent is None
        and s.depth.series is None
        and (s.weak_layer.temperature is None or s.weak_layer.temperature.t_k is not None)
        for s in wf.scenarios
    )
    return (
        plain
        and set(out.formats) <= {"netcdf", "geotiff", "png"}
        and out.layers == "standard"
        and out.geotiff_layers == "standard"
        and out.netcdf_compression == "zlib"
        and not wf.uncertainty
        and wf.runout is None
        and wf.terrain.forest_raster is None
        and wf.terrain.roughness is None
        and not c.trigger_distance
        and c.max_propagation_m is None
    )


def inputs_streamable(inputs: Mapping[str, ScenarioInput]) -> bool:
    """The resolved inputs are fused-kernel inputs: numbers for τ*, in-memory depths."""
    return all(
        not isinstance(i.tau_star_pa, xr.DataArray)
        and i.uncertainty is None
        and i.wind is None
        and i.extent is None
        and i.layer_mask is None
        and not (isinstance(i.depth, xr.DataArray) and i.depth.chunks is not None)
        for i in inputs.values()
    )


@dataclass
class _Scenario:
    """One scenario's parameters, its global flags and its sums."""

    name: str
    index: int
    depth: float | npt.NDArray[np.float32]
    params: kfused.ScenarioParams
    flags: kfused.ScenarioArrays  #: W, F, T on the whole grid; no float layers
    sums: dict[str, dict[str, float]] = field(default_factory=dict)
    depth_sums: DepthSums = field(default_factory=DepthSums)  #: of the snow_depth layer
    #: the hazard classes on the whole grid, kept for the change layers (in a compared pair)
    classes: npt.NDArray[np.uint8] | None = None


def _no_floats() -> npt.NDArray[np.float32]:
    return np.empty((0, 0), np.float32)


def _flags_view(
    flags: kfused.ScenarioArrays, rows: slice, floats: list[npt.NDArray[np.float32]]
) -> kfused.ScenarioArrays:
    """Rows of a scenario's flags, with the strip's float layers (or empty placeholders)."""
    a, b, c, d = floats or [_no_floats()] * 4
    return kfused.ScenarioArrays(
        a, b, c, d, flags.triggerable[rows], flags.domain[rows], flags.flat[rows]
    )


def _scenarios(
    wf: Workflow, dem: xr.DataArray, inputs: Mapping[str, ScenarioInput]
) -> list[_Scenario]:
    from hazardmap.fields.depth import uniform_depth

    shape, p = dem.shape, wf.connectivity
    out = []
    for k, (name, inp) in enumerate(inputs.items()):
        depth: float | npt.NDArray[np.float32]
        if isinstance(inp.depth, xr.DataArray):
            depth = np.asarray(depth_on_grid(inp.depth, dem, name).values)
        else:  # checked as the in-memory run checks it
            uniform_depth(float(inp.depth), dem[:1, :1], name)
            depth = float(inp.depth)
        rho = inp.density_kg_m3 if inp.density_kg_m3 is not None else wf.density_kg_m3
        tau = inp.tau_star_pa if inp.tau_star_pa is not None else wf.tau_star_pa
        params = kfused.ScenarioParams(rho, float(tau), p.min_depth_m, p.flat_slope_max_deg)
        e = _no_floats()
        t, w, f = np.empty(shape, np.uint8), np.empty(shape, bool), np.empty(shape, bool)
        flags = kfused.ScenarioArrays(e, e, e, e, t, w, f)
        out.append(_Scenario(name, k, depth, params, flags, depth_sums=DepthSums.of(depth)))
    return out


#: Side (cells) of the stand-in grid :func:`template` maps to get the result's structure.
_SMALL = 4


def template(
    wf: Workflow, dem: xr.DataArray, inputs: Mapping[str, ScenarioInput], attrs: Mapping[str, Any]
) -> xr.Dataset:
    """The result's structure, as the in-memory run builds it, without its values.

    ``map_hazard`` on a 4 × 4 stand-in (the DEM's top-left corner, zeros: its origin, cell
    size and CRS, so the grid mapping is the DEM's), then each layer a lazy placeholder of
    the DEM's shape (never computed) on the DEM's coordinates; ``depth_mean_m`` and
    ``depth_max_m`` are set when known."""
    corner = dem.isel(y=slice(0, _SMALL), x=slice(0, _SMALL))
    corner = corner.copy(data=np.zeros(corner.shape, np.float32))
    small_inputs = {n: _small_depth(i, corner) for n, i in inputs.items()}
    small = map_hazard(
        corner,
        small_inputs,
        density_kg_m3=wf.density_kg_m3,
        tau_star_pa=wf.tau_star_pa,
        connectivity=wf.connectivity,
        attrs=attrs,
        layers=STANDARD_LAYERS,
    )
    small = with_changes(small, list(wf.compare_pairs))  # as outputs.write_run adds them
    variables: dict[str, Any] = {}
    for name, var in small.variables.items():
        if name in ("x", "y"):
            var = xr.Variable(var.dims, dem[name].values, var.attrs, var.encoding)
        elif "y" in var.dims:
            shape = tuple(dem.sizes.get(d, n) for d, n in zip(var.dims, var.shape, strict=True))
            chunks = tuple(1 if d in ("scenario", "pair") else -1 for d in var.dims)
            data = nc_writer.placeholder(shape, var.dtype, chunks)
            var = xr.Variable(var.dims, data, var.attrs, var.encoding)
        variables[str(name)] = var
    coords = [str(n) for n in small.coords]
    ds = xr.Dataset(
        {n: v for n, v in variables.items() if n not in coords},
        coords={n: v for n, v in variables.items() if n in coords},
        attrs=small.attrs,
    )
    return ds[list(small.variables)] if list(ds.variables) != list(small.variables) else ds


def _small_depth(inp: ScenarioInput, corner: xr.DataArray) -> ScenarioInput:
    """A scenario's input on the stand-in grid (a depth array's source, not its values)."""
    if not isinstance(inp.depth, xr.DataArray):
        return inp
    depth = corner.copy(data=np.full(corner.shape, 1.0, np.float32))
    depth.attrs = {"source": inp.depth.attrs.get("source", "array")}
    return replace(inp, depth=depth)


def strips(ny: int, rows: int = STREAM_ROWS) -> Iterator[tuple[int, int]]:
    """(r0, r1) of the strips of a grid of ``ny`` rows."""
    for r0 in range(0, ny, rows):
        yield r0, min(ny, r0 + rows)


@dataclass
class _Grid:
    """The DEM as float32 rows, its cell sizes, the valid cells counted so far and the PNG
    maps' layers gathered so far (None: no PNG asked for)."""

    z: npt.NDArray[np.float32]
    sizes: CellSizes
    valid_cells: int = 0
    maps: MapStrips | None = None


def _terrain_strip(
    g: _Grid, w: StripWriters, r0: int, r1: int
) -> list[tuple[str, int | None, Arr]]:
    """Elevation, slope, aspect (and hillshade) of rows r0..r1−1, with a one-row halo."""
    ny, nx = g.z.shape
    a, b = max(0, r0 - 1), min(ny, r1 + 1)
    halo = kfused.Halo(top=r0 > 0, bottom=r1 < ny)
    slope, aspect = (w.buffer(n, r1 - r0, nx, np.float32) for n in ("slope", "aspect"))
    dx, dy = g.sizes.dx_m[a:b], g.sizes.dy_m[a:b]
    kfused.terrain_into(g.z[a:b], dx, dy, slope, aspect, halo)
    layers: list[tuple[str, int | None, Arr]] = [
        ("elevation", None, g.z[r0:r1]),
        ("slope", None, slope),
        ("aspect", None, aspect),
    ]
    return layers


def _hillshade_strip(g: _Grid, tif: GeotiffRows, r0: int, r1: int) -> None:
    """The hillshade of rows r0..r1−1 (``kernels.terrain.hillshade``'s values, as
    ``outputs.hillshade_strips``: a 3 × 3 stencil with a one-row halo), written."""
    ny = g.z.shape[0]
    a, b = max(0, r0 - 1), min(ny, r1 + 1)
    shade = np.empty((r1 - r0, g.z.shape[1]), np.float32)
    halo = kfused.Halo(top=r0 > 0, bottom=r1 < ny)
    hillshade_into(g.z[a:b], g.sizes.dx_m[a:b], g.sizes.dy_m[a:b], shade, halo, threads=1)
    tif.write(shade, r0)


def _first_pass(g: _Grid, scens: list[_Scenario], w: StripWriters) -> None:
    """Terrain and every scenario's first-pass layers, strip by strip, written as computed."""
    nx = g.z.shape[1]
    for r0, r1 in strips(g.z.shape[0]):
        rows = slice(r0, r1)
        layers = _terrain_strip(g, w, r0, r1)
        shade = w.tifs.get(("hillshade", None))
        if shade is not None:  # beside the strip writer, in the thread the COG copies use later
            w.side(partial(_hillshade_strip, g, shade, r0, r1))
        aspect = layers[2][2]
        per_scenario = []
        for s in scens:
            floats = [w.buffer(f"{s.index}:{n}", r1 - r0, nx, np.float32) for n in FIRST_PASS[:4]]
            out = _flags_view(s.flags, rows, floats)
            depth = s.depth if isinstance(s.depth, float) else s.depth[rows]
            kfused.scenario_into(layers[1][2], depth, s.params, out)
            if g.maps is not None:
                g.maps.take("stress_ratio", s.index, out.stress_ratio, r0)
            per_scenario.append(out)
            layers += [(n, s.index, getattr(out, n)) for n in FIRST_PASS]

        def sums(rows: slice = rows, aspect: Arr = aspect, outs: list[Any] = per_scenario) -> None:
            elev = g.z[rows]
            area = strip_area(g.sizes, rows, elev.shape)
            g.valid_cells += int(np.count_nonzero(~np.isnan(elev)))
            for s, out in zip(scens, outs, strict=True):
                add_sums(s.sums, trigger_sums(out.triggerable == 1, aspect, elev, area))
                s.depth_sums.add(out.snow_depth)

        w.submit(r0, layers, sums)


def _second_pass(
    g: _Grid,
    s: _Scenario,
    w: StripWriters,
    connectivity: int,
    previous: kcomp.Components | None,
    last: bool,
) -> kcomp.Components:
    """One scenario's components of W, then its remote-trigger flags and classes by strip
    (``last``: no later scenario may reuse the components, W is not copied for them)."""
    comp, hit = kcomp.label_components(
        _flags_view(s.flags, slice(None), []), connectivity, previous, copy_domain=not last
    )
    nx = g.z.shape[1]
    for r0, r1 in strips(g.z.shape[0]):
        rows = slice(r0, r1)
        remote = w.buffer("remote", r1 - r0, nx, np.uint8)
        hazard = w.buffer("hazard", r1 - r0, nx, np.uint8) if s.classes is None else s.classes[rows]
        kfused.classes_into(
            _flags_view(s.flags, rows, []), (comp.labels[rows], hit), remote, hazard
        )
        if g.maps is not None:
            g.maps.take("hazard_class", s.index, hazard, r0)

        def sums(rows: slice = rows, hazard: Arr = hazard) -> None:
            add_sums(s.sums, class_sums(hazard, strip_area(g.sizes, rows, hazard.shape)))

        w.submit(r0, [("remote_trigger", s.index, remote), ("hazard_class", s.index, hazard)], sums)
    return comp


def _change_pass(
    scens: list[_Scenario], pairs: list[tuple[str, str]], w: StripWriters
) -> dict[str, dict[str, int]]:
    """The change layer of each compared pair, by strip, written: ``change_class`` of the
    two scenarios' kept classes (:mod:`hazardmap.kernels.classification`). Returns each
    pair's cells per change class (summary.json's ``changes``)."""
    kept = {s.name: s.classes for s in scens if s.classes is not None}
    changes: dict[str, dict[str, int]] = {}
    for j, (a, b) in enumerate(pairs):
        counts = changes[pair_name(a, b)] = zero_change_counts()
        ka, kb = kept[a], kept[b]
        for r0, r1 in strips(ka.shape[0]):
            change = change_class(ka[r0:r1], kb[r0:r1])
            w.submit(r0, [("change", j, change)], partial(add_change_counts, counts, change))
    return changes


class _Streamed(NamedTuple):
    """What a streamed run found besides its files."""

    valid_cells: int
    changes: dict[str, dict[str, int]] | None  #: cells per change class of each pair
    maps: xr.Dataset | None  #: the PNG maps' layers (None: no PNG asked for)
    feed: PictureFeed | None  #: the worker's picture parts, but the last (None: no worker)


def _stream(
    ds: xr.Dataset,
    dem: xr.DataArray,
    scens: list[_Scenario],
    wf: Workflow,
    stage: Path,
    *,
    pictures: PictureWorker | None = None,
) -> _Streamed:
    """Both passes (and the change layers) into ``stage``; with PNGs and a ``pictures``
    worker, each scenario's maps are handed to it as soon as its classes are done."""
    formats = wf.output.formats
    g = _Grid(np.asarray(dem.values, np.float32), cell_sizes(ds))
    small, feed = None, None
    w = StripWriters(ds, stage, formats)
    coords: dict[str, Arr] = {}
    try:
        if "png" in formats:
            g.maps = MapStrips.of(g.z.shape, len(scens))
            small = g.maps.dataset(ds, g.z)  # its arrays are filled as the strips pass
            feed = PictureFeed(pictures, ds, stage, small) if pictures is not None else None
        _first_pass(g, scens, w)
        copies = w.finish(("slope", "hillshade", *FIRST_PASS))
        stats = [s.depth_sums.mean_max for s in scens]
        coords = {
            "depth_mean_m": np.array([m for m, _ in stats]),
            "depth_max_m": np.array([mx for _, mx in stats]),
        }
        w.buffers.clear()  # the first pass's strips (issue 13: the peak RSS)
        pairs = list(wf.compare_pairs)
        for s in (s for s in scens if any(s.name in pair for pair in pairs)):
            s.classes = np.empty(g.z.shape, np.uint8)  # 1 B/cell each (session 15)
        previous = None
        for k, s in enumerate(scens):
            last = k == len(scens) - 1
            previous = _second_pass(g, s, w, wf.connectivity.connectivity, previous, last)
            s.flags = _flags_view(s.flags, slice(0, 0), [])  # W, F, T no longer needed
            if feed is not None:  # its classes (this pass) and τ/τ* (the first) are in
                feed.scenario(s.name)
        del previous
        changes = _change_pass(scens, pairs, w) if pairs else None
        copies += w.finish(("remote_trigger", "hazard_class", "change"))
        w.close_netcdf(coords)  # flushed to disk while the last COG copies run
        for future in copies:
            future.result()
    except BaseException:
        if feed is not None:
            feed.close()
        raise
    finally:
        w.close(coords)
        for s in scens:
            s.classes = None
    return _Streamed(g.valid_cells, changes, small, feed)


def stream_workflow(
    wf: Workflow,
    dem: xr.DataArray,
    inputs: Mapping[str, ScenarioInput],
    attrs: Mapping[str, Any],
    out_dir: Path,
    overwrite: bool,
    start: float,
    run_log: Callable[[], str] | None = None,
    pictures: PictureWorker | None = None,
) -> dict[str, Any]:
    """Map and write a streamable workflow (:func:`streamable`) atomically; its summary.
    ``pictures``: the worker that draws the PNGs (else drawn here), stopped by the caller."""
    from hazardmap.io.staging import staged_directory

    ds = template(wf, dem, inputs, attrs)
    scens = _scenarios(wf, dem, inputs)
    with staged_directory(out_dir, overwrite) as stage:
        with step(f"mapped and wrote {len(scens)} scenarios by strips"):
            done = _stream(ds, dem, scens, wf, stage, pictures=pictures)
        try:
            stats = {s.name: finish_statistics(s.sums) for s in scens}
            means = {s.name: s.depth_sums.mean_max[0] for s in scens}
            seconds = time.perf_counter() - start
            summary = summary_dict(ds, wf, seconds, stats, means, done.valid_cells, done.changes)
            if done.maps is not None:  # the worker has drawn the maps meanwhile
                _comparisons(ds, means, stage, summary, done)
            _write_tail(ds, wf, stage, summary, len(scens))
            if done.feed is not None:
                log_progress("wrote png", done.feed.wait())
        finally:
            if done.feed is not None:
                done.feed.close()
        if run_log is not None:
            (stage / "hazardmap.log").write_text(run_log(), encoding="utf-8")
    return summary


def _write_tail(
    ds: xr.Dataset, wf: Workflow, stage: Path, summary: dict[str, Any], n_scenarios: int
) -> None:
    """What is written from the other files and the summary (as ``outputs.write_all``):
    the band views, the QGIS project, the tables, summary.json, the per-tile cuts."""
    from hazardmap.io.netcdf_bands import write_band_views
    from hazardmap.io.qgis_project import write_run_project

    formats = wf.output.formats
    if "netcdf" in formats and "geotiff" not in formats:
        views = {*(n for n in STANDARD_LAYERS if n in geotiff_standard("scenario")), "change"}
        write_band_views(stage / "hazard.nc", views)
    if "geotiff" in formats:
        with step("wrote the QGIS project"):
            write_run_project(ds, stage)
    write_tables(summary, stage, n_scenarios)
    write_json(summary, stage / "summary.json")
    if wf.output.per_tile and wf.dem.tiles and "geotiff" in formats:
        geotiff.cut_run_to_tiles(stage, list(wf.dem.tiles))


def _comparisons(
    ds: xr.Dataset, means: dict[str, float], stage: Path, summary: dict[str, Any], done: _Streamed
) -> None:
    """The comparison plots, to the worker (its last part), or every picture drawn here
    (no worker); ``means``: each scenario's mean depth (the comparison plot's)."""
    assert done.maps is not None
    depths = ("scenario", [means[str(n)] for n in ds["scenario"].values])
    ds = ds.assign_coords(depth_mean_m=depths)
    if done.feed is not None:
        done.feed.finish(ds, summary["scenarios"])
        return
    with step("wrote png"):
        draw_pictures(picture_parts(ds, stage, summary["scenarios"], done.maps))
