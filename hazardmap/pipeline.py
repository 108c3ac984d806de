"""Run a workflow: DEM + depth scenarios → layers → NetCDF/GeoTIFF/PNG/JSON.

:func:`run_workflow` runs a validated :class:`~hazardmap.workflow.Workflow`: reads and
checks every input before any work (:func:`load_dem`, :func:`scenario_inputs`, also what
``validate`` runs), chooses in-memory or chunked from a memory estimate
(:func:`choose_chunks`), maps every scenario (:func:`hazardmap.mapping.map_hazard`), and
writes the outputs atomically.
"""

from __future__ import annotations

import json
import logging
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from hazardmap.exceptions import (
    InputDataError,
    UnsupportedError,
)
from hazardmap.fields import critical_stress as fcs
from hazardmap.fields.backend import is_lazy
from hazardmap.fields.depth import elevation_gradient_field
from hazardmap.fields.extent import ForestInput, RoughnessParams
from hazardmap.fields.grid import grid_crs
from hazardmap.fields.layers import ALL_LAYERS, STANDARD_LAYERS
from hazardmap.io.avaframe import check_grid
from hazardmap.io.cover import check_cover, read_cover_raster
from hazardmap.io.dem import read_dem
from hazardmap.io.depth import depth_array, read_depth_raster
from hazardmap.io.opener import open_raster
from hazardmap.io.staging import check_target
from hazardmap.io.tiles import build_vrt
from hazardmap.kernels.fold import prepare_fixed_points
from hazardmap.kernels.pages import on_small_pages
from hazardmap.mapping import DepthInput, ScenarioInput, depth_on_grid, map_hazard
from hazardmap.outputs import start_pictures, write_run
from hazardmap.progress import collect_run_log, step
from hazardmap.run_memory import (
    RunMemory,
    check_synthetic_fits,
    choose_chunks,
    estimate_run_memory,
    runout_bytes_per_cell,
    runout_scenarios,
)
from hazardmap.series_run import expand_series, has_series, map_series, open_scenario_series
from hazardmap.stream_run import inputs_streamable, stream_workflow, streamable
from hazardmap.synthetic import synthetic_dem
from hazardmap.workflow import DepthSpec, Scenario, Workflow, resolved_workflow
from hazardmap.workflow.extent import extent_spec

log = logging.getLogger(__name__)

__all__ = [
    "DepthInput",
    "RunMemory",
    "RunResult",
    "ScenarioInput",
    "choose_chunks",
    "dask_client",
    "estimate_run_memory",
    "load_dem",
    "map_hazard",
    "map_workflow",
    "run_workflow",
    "runout_bytes_per_cell",
    "runout_scenarios",
    "scenario_inputs",
]


#: Temporary directories of VRT mosaics made in this process.
_VRT_DIRS: list[tempfile.TemporaryDirectory[str]] = []


def _raster_shape(path: Path) -> tuple[tuple[int, int], float]:
    """Rows, columns and the finer cell size (m, ~111 km per degree if geographic)."""
    with open_raster(path, "DEM") as ds:  # the guarded opener: refusals name the file
        geographic = ds.crs is not None and ds.crs.is_geographic
        return (int(ds.height), int(ds.width)), _finer_cell_m(ds.res, geographic)


def _finer_cell_m(res: tuple[float, float], geographic: bool) -> float:
    """The finer cell size of a grid (m, ~111 km per degree if geographic)."""
    return float(min(abs(res[0]), abs(res[1]))) * (111_320.0 if geographic else 1.0)


def _runout_scenarios(wf: Workflow, dem: xr.DataArray) -> int:
    """Issue 13: the scenarios the run may route side by side (:func:`runout_scenarios`)."""
    cell_m = _finer_cell_m(dem.rio.resolution(), grid_crs(dem).is_geographic)
    return runout_scenarios(wf, (dem.shape[0], dem.shape[1]), cell_m)


def load_dem(wf: Workflow, chunks: int | None = None, stream: bool | None = None) -> xr.DataArray:
    """The workflow's DEM (raster file or synthetic), dask-backed in blocks when chunked.

    Chunked or not follows from the run's memory estimate (:func:`choose_chunks`), made
    from the file's header before any value is read; ``stream`` as in :func:`run_workflow`
    (a run that will be streamed is estimated as such).
    """
    d = wf.dem

    def estimate(shape: tuple[int, int], cell_m: float) -> RunMemory:
        cells = shape[0] * shape[1]
        big = cells >= STREAM_MIN_CELLS if stream is None else stream
        return estimate_run_memory(wf, shape, cell_m, streamed=big and streamable(wf))

    if d.synthetic is not None:
        est = estimate(d.size, d.cell_size_m)
        size = choose_chunks(est, chunks, wf.output.memory_gb)
        check_synthetic_fits(est.cells, wf.output.memory_gb)
        dem = synthetic_dem(d.synthetic, d.size, d.cell_size_m, d.slope_deg, d.aspect_deg)
        return dem.chunk({"y": size, "x": size}) if size else dem
    path = d.path
    if d.tiles:  # a virtual mosaic (GDAL VRT) of the tiles: one seamless grid
        vrt_dir = tempfile.TemporaryDirectory(prefix="hazardmap-vrt-")
        _VRT_DIRS.append(vrt_dir)  # kept while the (possibly lazy) DEM reads it; removed at exit
        path = build_vrt(list(d.tiles), Path(vrt_dir.name) / "dem.vrt")
    if path is None:  # pragma: no cover - the workflow parser guarantees path or synthetic
        raise InputDataError("[dem] has neither path nor synthetic")
    size = choose_chunks(estimate(*_raster_shape(path)), chunks, wf.output.memory_gb)
    return read_dem(
        path,
        crs=d.crs,
        band=d.band,
        check_range=not d.allow_any_elevation,
        z_unit=d.z_unit,
        chunks=size or None,
    )


def scenario_depth(spec: DepthSpec, dem: xr.DataArray, name: str) -> DepthInput:
    """Resolve a scenario's depth source to a number or an array on the DEM grid (m)."""
    if spec.series is not None:  # issue 17: a time series: its first selected step
        series = open_scenario_series(Scenario(name, spec))
        return depth_array(series.step(0, dem), dem, spec.describe())
    if spec.kind == "uniform":
        return float(spec.depth_m or 0.0)
    if spec.kind == "raster" and spec.raster is not None:
        d = read_depth_raster(spec.raster, dem)
        return d if spec.scale == 1.0 else d * np.float32(spec.scale)
    if spec.kind == "increment":
        base = (
            read_depth_raster(spec.base_raster, dem)
            if spec.base_raster
            else depth_on_grid(float(spec.base_depth_m or 0.0), dem, name)
        )
        new = (
            read_depth_raster(spec.new_snow_raster, dem)
            if spec.new_snow_raster
            else float(spec.new_snow_m or 0.0)
        )
        total = base + new
        total.attrs = {"source": spec.describe()}
        return total
    values = elevation_gradient_field(  # block by block on a chunked DEM
        dem,
        float(spec.depth_m or 0.0),
        float(spec.reference_elevation_m or 0.0),
        float(spec.gradient_m_per_100m or 0.0),
        spec.max_depth_m,
    )
    return depth_array(values, dem, spec.describe())


# issue 15: tree cover and the weak-layer mask on the DEM grid
def forest_input(wf: Workflow, dem: xr.DataArray) -> ForestInput | None:
    """The ``[terrain] forest_raster`` on the DEM grid, checked, or None."""
    t = wf.terrain
    if t.forest_raster is None:
        return None
    binary = t.forest_kind == "binary"
    cover = read_cover_raster(t.forest_raster, dem, "forest raster", average=not binary)
    check_cover(cover, t.forest_raster, "forest raster", binary)
    return ForestInput(cover, t.forest_cover_max_pct, t.forest_kind)


def _layer_mask(s: Scenario, dem: xr.DataArray, cache: dict[Path, xr.DataArray]) -> Any:
    ext = s.weak_layer.extent
    if ext is None or ext.mask_raster is None:
        return None
    path = ext.mask_raster
    if path not in cache:
        mask = read_cover_raster(path, dem, "weak-layer mask raster", average=False)
        check_cover(mask, path, "weak-layer mask raster", binary=True)
        cache[path] = mask
    return cache[path]


def scenario_inputs(wf: Workflow, dem: xr.DataArray) -> dict[str, ScenarioInput]:
    """Every scenario's inputs, read and checked before any mapping starts."""
    out: dict[str, ScenarioInput] = {}
    masks: dict[Path, xr.DataArray] = {}  # issue 15
    for s in wf.scenarios:
        ext = s.weak_layer.extent
        out[s.name] = ScenarioInput(
            depth=scenario_depth(s.depth, dem, s.name),
            density_kg_m3=s.density_kg_m3,
            tau_star_pa=fcs.critical_stress_field(s.weak_layer, dem),
            wind=s.wind,
            description={"depth_source": s.depth.describe()},
            uncertainty=dict(wf.uncertainty) or None,
            extent=extent_spec(ext) if ext is not None else None,
            layer_mask=_layer_mask(s, dem, masks),
        )
    return out


def check_formats(wf: Workflow, dem: xr.DataArray) -> None:
    """Every requested format's preconditions on this DEM, before any work (and in
    ``validate``): AvaFrame needs a projected grid with square metric cells.

    Raises:
        OutputError: a format that cannot be written from this DEM, with the fix.
    """
    if "avaframe" in wf.output.formats:
        check_grid(dem)


def _run_attrs(wf: Workflow) -> dict[str, Any]:
    attrs: dict[str, Any] = {"workflow": json.dumps(resolved_workflow(wf), default=str)}
    if wf.dem.attribution:
        attrs["data_attribution"] = wf.dem.attribution
    return attrs


def map_workflow(
    wf: Workflow, chunks: int | None = None, dem: xr.DataArray | None = None
) -> xr.Dataset:
    """Read a workflow's inputs and map every scenario (no files written; lazy if chunked).

    Raises:
        UnsupportedError: an option not available in a chunked run, with the CLI fix.
    """
    if dem is None:
        dem = load_dem(wf, chunks)
        check_formats(wf, dem)
    attrs = _run_attrs(wf)
    if has_series(wf):  # issue 17: one scenario per time step, mapped one after another
        return map_series(expand_series(wf), dem, attrs)
    inputs = scenario_inputs(wf, dem)
    try:
        return map_hazard(
            dem,
            inputs,
            density_kg_m3=wf.density_kg_m3,
            tau_star_pa=wf.tau_star_pa,
            connectivity=wf.connectivity,
            attrs=attrs,
            layers=ALL_LAYERS if wf.output.layers == "all" else STANDARD_LAYERS,
            runout=wf.runout,  # issue 16
            runout_scenarios=_runout_scenarios(wf, dem),  # issue 13: what the budget holds
            forest=forest_input(wf, dem),  # issue 15
            roughness=_roughness(wf),
        )
    except UnsupportedError as exc:
        raise UnsupportedError(
            f"{exc} (this run is chunked: run it in memory with --chunk-size 0, if it fits)"
        ) from exc


def _roughness(wf: Workflow) -> RoughnessParams | None:
    r = wf.terrain.roughness
    return None if r is None else RoughnessParams(r.max_vrm, r.smoothing)


@dataclass(frozen=True)
class RunResult:
    """What :func:`run_workflow` produced."""

    out_dir: Path
    summary: dict[str, Any]
    seconds: float


@on_small_pages  # issue 13, session 7: no huge pages where they cost host faults
def run_workflow(
    wf: Workflow,
    out: Path | None = None,
    overwrite: bool | None = None,
    chunks: int | None = None,
    scheduler: str | None = None,
    stream: bool | None = None,
) -> RunResult:
    """Run a workflow: check inputs, map every scenario, write outputs atomically.

    Args:
        wf: the validated workflow.
        out: output directory (default: the workflow's ``[output] dir``).
        overwrite: replace an existing output directory.
        chunks: block size (cells per side) of a chunked dask run; None: automatic (above
            :data:`AUTO_CHUNK_CELLS` cells); 0: in memory.
        scheduler: address of a dask.distributed scheduler to run on (tcp://host:8786).
        stream: compute and write an in-memory run by row strips (issue 13,
            :mod:`hazardmap.stream_run`): None above :data:`STREAM_MIN_CELLS` cells when
            the workflow allows it, True whenever it allows it, False never.
    """
    start = time.perf_counter()
    out_dir = Path(out) if out is not None else wf.output.dir
    overwrite = wf.output.overwrite if overwrite is None else overwrite
    check_target(out_dir, overwrite)
    if wf.output.layers == "all":  # issue 13: the model layers' table, while the DEM is read
        prepare_fixed_points()
    with collect_run_log() as run_log, dask_client(scheduler):
        dem = load_dem(wf, chunks, stream)  # (timed with the mapping, as before)
        check_formats(wf, dem)
        inputs = _stream_inputs(wf, dem, stream)
        pictures = start_pictures(wf.output.formats)  # issue 13: imports while we map
        try:
            if inputs is not None:  # issue 13: computed and written by strips
                attrs = _run_attrs(wf)
                summary = stream_workflow(
                    wf, dem, inputs, attrs, out_dir, overwrite, start, run_log.text, pictures
                )
                return RunResult(out_dir, summary, time.perf_counter() - start)
            with step(f"read the inputs and mapped {len(wf.scenarios)} scenarios"):
                ds = map_workflow(wf, chunks, dem)
            wf = expand_series(wf)  # issue 17: a depth time series -> one scenario per step
            summary = write_run(ds, wf, out_dir, overwrite, start, run_log.text, pictures)
        finally:
            if pictures is not None:
                pictures.stop()
    return RunResult(out_dir, summary, time.perf_counter() - start)


#: Issue 13: in-memory runs of at least this many cells are streamed when they can be
#: (:func:`hazardmap.stream_run.streamable`): their peak memory no longer holds the result.
STREAM_MIN_CELLS = 4096 * 4096


def _stream_inputs(
    wf: Workflow, dem: xr.DataArray, stream: bool | None
) -> dict[str, ScenarioInput] | None:
    """The scenario inputs of a run to stream, or None (``stream`` as in run_workflow)."""
    big = dem.size >= STREAM_MIN_CELLS if stream is None else stream
    if not big or is_lazy(dem) or not streamable(wf):
        return None
    with step("read the scenario inputs"):
        inputs = scenario_inputs(wf, dem)
    return inputs if inputs_streamable(inputs) else None


@contextmanager
def dask_client(address: str | None) -> Iterator[None]:
    """Run the dask work of the block on an existing dask.distributed cluster."""
    if address is None:
        yield
        return
    import distributed

    dist: Any = distributed  # untyped library
    try:
        client = dist.Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise InputDataError(
            f"cannot reach the dask scheduler at {address} ({exc}); start it or fix --scheduler"
        ) from exc
    try:
        yield
    finally:
        client.close()
