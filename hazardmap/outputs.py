"""Writing a run's outputs: every requested format, the summary and the comparisons, and
``hazardmap compare``'s outputs for one pair of an existing ``hazard.nc``.

All files go into a staging directory that becomes the output directory only when complete
(:mod:`hazardmap.io.staging`). Layout::

    hazard.nc                   every layer (terrain on (y, x), scenarios on (scenario, y, x),
                                change layers on (pair, y, x))
    summary.json                parameters, cell counts and areas per class, statistics
    comparison.csv              (≥ 2 scenarios) areas per class, aspect octant, elevation band
    comparison_areas.png        (≥ 2 scenarios) triggerable / remote-trigger area per scenario
    comparison_maps.png         (≥ 2 scenarios) small multiples of the hazard classes
    terrain/<layer>.tif         elevation, slope, aspect
    <scenario>/<layer>.tif      scenario layers
    <scenario>/quicklook.png    hillshade + hazard classes
    changes/<a>_vs_<b>.tif      change layers
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from hazardmap.fields.backend import is_lazy
from hazardmap.fields.change import with_changes
from hazardmap.fields.grid import CellSizes, cell_sizes
from hazardmap.fields.layers import TERRAIN_LAYERS, geotiff_standard
from hazardmap.fields.season import season_geotiff_layers
from hazardmap.io import geotiff
from hazardmap.io import netcdf as nc_writer
from hazardmap.io.avaframe import write_avaframe_all
from hazardmap.io.geotiff_run import (
    RunGrid,
    SameLayers,
    copy_geotiff,
    layer_statistics,
    run_grid,
)
from hazardmap.io.jsonfile import write_json
from hazardmap.io.map_parts import picture_parts
from hazardmap.io.netcdf import open_result
from hazardmap.io.netcdf_bands import write_band_views
from hazardmap.io.pictures import (
    PictureWorker,
    draw_pictures,
)
from hazardmap.io.staging import staged_directory
from hazardmap.io.vector import write_zones_gpkg
from hazardmap.kernels.cores import usable_threads
from hazardmap.kernels.fused_shade import hillshade_into
from hazardmap.progress import log_progress, step
from hazardmap.statistics import all_statistics, summary_dict, write_tables
from hazardmap.workflow import OutputConfig, Workflow

log = logging.getLogger(__name__)


def scenario_layer_names(ds: xr.Dataset) -> list[str]:
    """The scenario layers present in ``ds`` (variables on the scenario dimension)."""
    return [str(n) for n, v in ds.data_vars.items() if "scenario" in v.dims]


def summarise(ds: xr.Dataset, wf: Workflow | None, seconds: float) -> dict[str, Any]:
    """summary.json content: parameters, per-scenario counts, areas and statistics."""
    depth_means = {}
    for name in ds["scenario"].values:
        depth = ds["snow_depth"].sel(scenario=name)
        depth_means[str(name)] = float(depth.mean(skipna=True))
    valid_cells = int(ds["elevation"].notnull().sum())
    return summary_dict(ds, wf, seconds, all_statistics(ds), depth_means, valid_cells)


def scenario_geotiff_layers(ds: xr.Dataset, which: str = "standard") -> list[str]:
    """The scenario layers a run writes as GeoTIFFs (the standard set, or every layer)."""
    return [
        n for n in scenario_layer_names(ds) if which == "all" or n in geotiff_standard("scenario")
    ]


def geotiff_jobs(
    ds: xr.Dataset,
    stage: Path,
    which: str = "standard",
    after: Callable[[xr.DataArray, Path], None] | None = None,
) -> list[Callable[[], None]]:
    """The GeoTIFF writes of :func:`write_geotiffs` as independent jobs, in order: the
    terrain, the changes and the season layers, then each scenario (issue 13: run by
    whichever writer thread is free).

    The grid is read once and every layer's statistics are computed here, one after
    another (:func:`~hazardmap.io.geotiff_run.layer_statistics`); a scenario layer equal
    to the same layer of an earlier scenario (values and attributes) is copied from its
    file, not encoded again. ``after(layer, path)`` runs once each file is written.
    """
    tags, grid, same = geotiff.run_tags(ds), run_grid(ds), SameLayers()
    groups = [_single_layers(ds, stage, which)]
    layers = scenario_geotiff_layers(ds, which)
    groups += [_scenario_layers(ds, str(scen), stage, layers) for scen in ds["scenario"].values]
    stats = [[layer_statistics(da) for da, _ in group] for group in groups]
    return [  # session 12: a job per layer (a group per job left one thread alone at the end)
        partial(_write_layer, da, path, layer_stats, tags, grid, same if i > 0 else None, after)
        for i, (group, group_stats) in enumerate(zip(groups, stats, strict=True))
        for (da, path), layer_stats in zip(group, group_stats, strict=True)
    ]


def write_geotiffs(ds: xr.Dataset, stage: Path, which: str = "standard") -> None:
    """GeoTIFFs: terrain/, <scenario>/ and changes/ (the standard set, or every layer)."""
    for job in geotiff_jobs(ds, stage, which):
        job()


Layers = list[tuple[xr.DataArray, Path]]


def _single_layers(ds: xr.Dataset, stage: Path, which: str) -> Layers:
    """terrain/, changes/ and season_layers/: (layer, path), their folders made."""
    (stage / "terrain").mkdir(exist_ok=True)
    terrain = (*TERRAIN_LAYERS, "forest_cover") if which == "all" else geotiff_standard("terrain")
    out = [(ds[n], stage / "terrain" / f"{n}.tif") for n in geotiff.geotiff_layers(ds, terrain)]
    if "change" in ds:
        (stage / "changes").mkdir(exist_ok=True)
        for pair in ds["pair"].values:
            out.append((ds["change"].sel(pair=pair), stage / "changes" / f"{pair}.tif"))
    season = season_geotiff_layers(ds)  # issue 17: a time-series run's season layers
    if season:
        (stage / "season_layers").mkdir(exist_ok=True)
        out += [(da, stage / "season_layers" / f"{name}.tif") for name, da in season.items()]
    return out


def _scenario_layers(ds: xr.Dataset, scen: str, stage: Path, layers: list[str]) -> Layers:
    """<scenario>/: (layer, path) of the scenario's layers, its folder made."""
    sdir = stage / scen
    sdir.mkdir(exist_ok=True)
    one = ds.sel(scenario=scen)
    no_wind = "wind_strength" in one.coords and bool(np.isnan(one["wind_strength"].values))
    wind_only = ("snow_depth_input", "wind_exposure_sx")  # only wind scenarios get them
    return [(one[n], sdir / f"{n}.tif") for n in layers if not (no_wind and n in wind_only)]


def _write_layer(
    da: xr.DataArray,
    path: Path,
    stats: dict[str, str],
    tags: dict[str, str],
    grid: RunGrid,
    same: SameLayers | None,
    after: Callable[[xr.DataArray, Path], None] | None = None,
) -> None:
    """Write one layer; with ``same``, copy it if it equals one written before; then
    ``after(da, path)``."""
    earlier = same.earlier(da) if same is not None else None
    if earlier is not None:
        copy_geotiff(earlier, path)
    else:
        geotiff.write_geotiff(da, path, tags, grid, stats)
        if same is not None:
            same.remember(da, path)
    if after is not None:
        after(da, path)


def write_pngs(ds: xr.Dataset, stage: Path, stats: dict[str, dict[str, Any]]) -> None:
    """Quicklooks per scenario, and comparison plots (from the summary's ``stats``), drawn
    in this process."""
    draw_pictures(picture_parts(ds, stage, stats))


def start_pictures(formats: Iterable[str]) -> PictureWorker | None:
    """Issue 13: the worker process that will draw the pictures, started now so that it
    imports matplotlib while the scenarios are mapped (:mod:`hazardmap.io.pictures`);
    None when no PNG is asked for or on one core (then they are drawn in the run's
    process)."""
    if "png" not in formats or usable_threads() < 2:
        return None
    try:
        return PictureWorker.start()
    except OSError as exc:  # no interpreter to start (embedded Python, limits): draw here
        log.info("drawing the PNGs in this process (no picture worker: %s)", exc)
        return None


def write_all(
    ds: xr.Dataset,
    out: OutputConfig,
    stage: Path,
    summary: dict[str, Any],
    pictures: PictureWorker | None = None,
) -> None:
    """Write every format ``out`` asks for into ``stage`` (NetCDF first, see write_run);
    the PNGs by ``pictures`` (:func:`start_pictures`; stopped here) if given."""
    steps = [f for f in FORMAT_ORDER if f in out.formats]
    try:
        if "png" in steps and pictures is not None:
            pictures.draw(picture_parts(ds, stage, summary["scenarios"]))
        views = _write_formats(ds, out, stage, summary, steps, pictures is None)
        _write_project_and_tables(ds, out, stage, summary, steps, views)
        if "png" in steps and pictures is not None:  # the worker drew meanwhile
            log_progress("wrote png", pictures.wait())
    finally:
        if pictures is not None:
            pictures.stop()


def _write_project_and_tables(
    ds: xr.Dataset,
    out: OutputConfig,
    stage: Path,
    summary: dict[str, Any],
    steps: Sequence[str],
    views_written: bool = False,
) -> None:
    """What is written from the other formats' files: band views (unless the NetCDF's
    writer wrote them, ``views_written``), the QGIS project, the tables and
    ``summary.json``."""
    if "netcdf" in steps and not views_written:  # issue 14: bands named by scenario
        with step("wrote the band views"):
            write_band_views(stage / "hazard.nc", band_view_layers(ds, out))
    if "geotiff" in steps:
        from hazardmap.io.qgis_project import write_run_project

        with step("wrote the QGIS project"):
            write_run_project(ds, stage, band_views=False)
    write_tables(summary, stage, ds.sizes.get("scenario", 0))
    write_json(summary, stage / "summary.json")


def _write_formats(
    ds: xr.Dataset,
    out: OutputConfig,
    stage: Path,
    summary: dict[str, Any],
    steps: Sequence[str],
    png_here: bool,
) -> bool:
    """Write the formats; True if the NetCDF was written here, with its band views."""
    # Issue 13: two writer threads take, in this order, the NetCDF (HDF5 chunks deflated in
    # threads), the GeoTIFFs (GDAL) one scenario at a time, the hillshade, the zones and the
    # AvaFrame hand-off, while this thread draws the pictures (matplotlib, the longest
    # chain) unless a worker process draws them: whichever thread is free takes the next
    # job.
    with ThreadPoolExecutor(max_workers=2, thread_name_prefix="writer") as pool:
        background: list[Future[None]] = []
        netcdf = "netcdf" in steps and not (stage / "hazard.nc").exists()
        if netcdf:
            views = band_view_layers(ds, out)
            background.append(
                pool.submit(_write_netcdf, ds, stage / "hazard.nc", out.netcdf_compression, views)
            )
        queued = pool.submit(_queue_geotiffs, pool, ds, stage, out) if "geotiff" in steps else None
        if "geotiff" in steps:  # the base of hazardmap.qgs
            background.append(pool.submit(_timed_hillshade, ds, stage))
        if "gpkg" in steps:
            background.append(pool.submit(_timed_format, ds, "gpkg", stage, out, summary))
        avaframe = pool.submit(_write_avaframe, ds, stage, out) if "avaframe" in steps else None
        if "png" in steps and png_here:
            _timed_format(ds, "png", stage, out, summary)
        for future in [*background, *(queued.result() if queued else [])]:
            future.result()
        for scen, text in (avaframe.result() if avaframe else {}).items():  # issue 14
            summary["scenarios"].setdefault(scen, {})["avaframe"] = text
    return netcdf


def _timed_format(
    ds: xr.Dataset, fmt: str, stage: Path, out: OutputConfig, summary: dict[str, Any]
) -> None:
    with step(f"wrote {fmt}"):
        _write_format(ds, fmt, stage, out, summary["scenarios"])


def write_hillshade(ds: xr.Dataset, stage: Path) -> Path | None:
    """``terrain/hillshade.tif`` of an in-memory run, the base of ``hazardmap.qgs``; its
    path, or None for a chunked run (its elevation stays on disk: no shade)."""
    if is_lazy(ds["elevation"]):
        return None
    (stage / "terrain").mkdir(exist_ok=True)
    shade = ds["elevation"].copy(data=hillshade_strips(ds["elevation"], cell_sizes(ds)))
    shade.name = "hillshade"
    shade.attrs = {"long_name": "hillshade (sun from NW, 45°)", "units": "1"}
    path = stage / "terrain" / "hillshade.tif"
    geotiff.write_geotiff(shade, path, geotiff.run_tags(ds), run_grid(ds))
    return path


def hillshade_strips(dem: xr.DataArray, sizes: CellSizes) -> npt.NDArray[np.float32]:
    """:func:`hazardmap.fields.terrain.hillshade` of an in-memory DEM, by
    :func:`hazardmap.kernels.fused_shade.hillshade_into`: the same values (tests) in row
    strips, without full-grid float temporaries (the peak RSS of a run was here)."""
    z = np.asarray(dem.values, np.float32)
    out = np.empty(z.shape, np.float32)
    hillshade_into(z, sizes.dx_m, sizes.dy_m, out)
    return out


def band_view_layers(ds: xr.Dataset, out: OutputConfig) -> set[str]:
    """The NetCDF variables that get band views (issue 14): the layers a run writes as
    GeoTIFFs, and the change layer."""
    return {*scenario_geotiff_layers(ds, out.geotiff_layers), "change"}


def _write_netcdf(ds: xr.Dataset, path: Path, codec: str, views: set[str] | None = None) -> None:
    """The NetCDF, then the band views of ``views`` if given (session 12: in its writer
    thread, while the other formats are written, not in the run's serial end)."""
    with step("wrote netcdf"):
        nc_writer.write_netcdf(ds, path, codec)
    if views is not None:
        write_band_views(path, views)


def _write_format(
    ds: xr.Dataset, fmt: str, stage: Path, out: OutputConfig, stats: dict[str, dict[str, Any]]
) -> None:
    if fmt == "geotiff":
        write_geotiffs(ds, stage, out.geotiff_layers)
    elif fmt == "png":
        write_pngs(ds, stage, stats)
    elif fmt == "gpkg":
        write_zones_gpkg(ds, stage / "zones.gpkg", out.min_zone_area_m2)


def _timed_hillshade(ds: xr.Dataset, stage: Path) -> None:
    from hazardmap.io.qgis_project import file_range

    with step("wrote the hillshade"):
        shade = write_hillshade(ds, stage)
    if shade is not None:  # the project's grey stretch of it, read now (session 12)
        file_range(shade)


def _write_avaframe(ds: xr.Dataset, stage: Path, out: OutputConfig) -> dict[str, str]:
    """The AvaFrame hand-off; what was written or skipped per scenario (for the summary)."""
    with step("wrote avaframe"):
        return write_avaframe_all(ds, stage / "avaframe", out.avaframe)


def _queue_geotiffs(
    pool: ThreadPoolExecutor, ds: xr.Dataset, stage: Path, out: OutputConfig
) -> list[Future[None]]:
    """Make the GeoTIFF jobs (the statistics burst runs here, in a writer thread, not in
    the one drawing the pictures) and queue them in ``pool``; each also reads the range
    the QGIS project will take from its file (session 12)."""
    from hazardmap.io.qgis_project import prefetch_range

    start = time.perf_counter()
    jobs = geotiff_jobs(ds, stage, out.geotiff_layers, after=prefetch_range)
    if ds.sizes.get("y", 0) * ds.sizes.get("x", 0) > geotiff.SMALL_COG_CELLS:
        # a large layer is held uncompressed while it is encoded: one at a time, as before
        jobs = [partial(_run_all, jobs)]
    return _submit_timed(pool, "wrote geotiff", jobs, start)


def _run_all(jobs: list[Callable[[], None]]) -> None:
    for job in jobs:
        job()


def _submit_timed(
    pool: ThreadPoolExecutor, what: str, jobs: list[Callable[[], None]], start: float
) -> list[Future[None]]:
    """Submit ``jobs``; ``what`` is logged with the seconds from ``start`` to the last
    job's end (as :func:`hazardmap.progress.step` logs a step)."""
    lock, times = threading.Lock(), {"left": len(jobs), "start": start}

    def run(job: Callable[[], None]) -> None:
        try:
            job()
        finally:
            with lock:
                times["left"] -= 1
                if times["left"] == 0:
                    log_progress(what, time.perf_counter() - times["start"])

    return [pool.submit(run, job) for job in jobs]


FORMAT_ORDER = ("netcdf", "geotiff", "png", "gpkg", "avaframe")


def write_run(
    ds: xr.Dataset,
    wf: Workflow,
    out_dir: Path,
    overwrite: bool,
    start: float,
    run_log: Callable[[], str] | None = None,
    pictures: PictureWorker | None = None,
) -> dict[str, Any]:
    """Add change layers, summarise and write a workflow's outputs atomically.

    A lazy (chunked) Dataset is computed exactly once: streamed block by block into
    ``hazard.nc`` (a hidden temporary one if NetCDF was not asked for), which is then reopened
    lazily for the GeoTIFFs, pictures and statistics. ``pictures``: the worker that draws
    the PNGs (:func:`start_pictures`), if any.
    """
    ds = with_changes(ds, list(wf.compare_pairs))
    with staged_directory(out_dir, overwrite) as stage:
        if is_lazy(ds):
            # reopen in whole multiples of the NetCDF's own 512-cell chunks (io.netcdf._encoding)
            chunks = {d: -(-c[0] // 512) * 512 for d, c in ds.chunks.items() if d in ("y", "x")}
            nc = stage / ("hazard.nc" if "netcdf" in wf.output.formats else ".hazard.tmp.nc")
            _write_netcdf(ds, nc, wf.output.netcdf_compression)
            ds = open_result(nc, chunks)
        summary = summarise(ds, wf, time.perf_counter() - start)
        write_all(ds, wf.output, stage, summary, pictures)
        if wf.output.per_tile and wf.dem.tiles and "geotiff" in wf.output.formats:
            geotiff.cut_run_to_tiles(stage, list(wf.dem.tiles))
        ds.close()
        (stage / ".hazard.tmp.nc").unlink(missing_ok=True)
        if run_log is not None:  # the run's messages, versions and step timings
            (stage / "hazardmap.log").write_text(run_log(), encoding="utf-8")
    return summary
