"""A snow-depth time series as a scenario set: one scenario per time step (issue 17).

A scenario whose ``depth_raster`` is a CF NetCDF/Zarr series (:mod:`hazardmap.io.series`)
is expanded by :func:`expand_series` into one scenario per selected time step, named by its
ISO time (``2026-01-12``, or ``2026-01-12T0600`` below a day), with day-to-day change
pairs (each step against the one before). :func:`map_series` maps the steps one after
another on one DEM (the terrain and each wind Sx once, :class:`~hazardmap.mapping.StepMapper`):
each step is computed, folded into the season products
(:class:`~hazardmap.fields.season.SeasonProducts`) and appended to one temporary NetCDF, so
memory holds one step plus the season grids, on the numpy and on the dask backend. The
result is a lazy Dataset over that file, with a CF ``time`` coordinate on the scenario
dimension (the NetCDF writer makes ``time`` the file's dimension) and the season layers,
ready for :func:`hazardmap.outputs.write_run`.
"""

from __future__ import annotations

import itertools
import logging
import tempfile
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import numpy.typing as npt
import pandas as pd
import xarray as xr

from hazardmap.exceptions import WorkflowError
from hazardmap.fields import critical_stress as fcs
from hazardmap.fields.backend import is_lazy
from hazardmap.fields.layers import ALL_LAYERS, STANDARD_LAYERS
from hazardmap.fields.season import SeasonProducts
from hazardmap.io import hdf5_chunks
from hazardmap.io.depth import depth_array
from hazardmap.io.netcdf import open_read_once, placeholder, write_structure
from hazardmap.io.series import DepthSeries, SeriesSelection, open_depth_series
from hazardmap.mapping import ScenarioInput, StepMapper, georeference
from hazardmap.workflow import Scenario, Workflow
from hazardmap.workflow.model import SeriesSpec

log = logging.getLogger(__name__)

#: CF attributes of the ``time`` coordinate of a series run.
TIME_ATTRS = {"standard_name": "time", "long_name": "time of the snow-depth step", "axis": "T"}
#: Temporary directories holding the steps of series runs in this process (removed at exit).
_WORK_DIRS: list[tempfile.TemporaryDirectory[str]] = []
#: Encoding of the steps' grids in the temporary steps file (as hazard.nc's: shuffle +
#: deflate, so :mod:`hazardmap.io.hdf5_chunks` stores each step's chunks directly).
STEPS_CODEC = {"zlib": True, "complevel": 1, "shuffle": True}
#: Block side (cells) of an in-memory run's assembled result: two 512² NetCDF chunks.
BLOCK_SIDE = 1024


def has_series(wf: Workflow) -> bool:
    """Whether some scenario's depth is a time series."""
    return any(s.depth.series is not None for s in wf.scenarios)


def selection(spec: SeriesSpec) -> SeriesSelection:
    """The :class:`SeriesSelection` of a scenario's series keys."""
    t = spec.time
    time: str | tuple[str, str] = t[0] if len(t) == 1 else (t[0], t[1])
    return SeriesSelection(spec.variable, time, spec.every, spec.crs, spec.new_snow_days)


def open_scenario_series(s: Scenario) -> DepthSeries:
    """Open the series of a series scenario (lazily)."""
    if s.depth.series is None or s.depth.raster is None:
        raise WorkflowError(f"scenario {s.name!r} has no depth time series")
    return open_depth_series(s.depth.raster, selection(s.depth.series))


def step_names(times: npt.NDArray[np.datetime64], prefix: str = "") -> list[str]:
    """Scenario names of time steps: the ISO date, with hours and minutes below a day."""
    stamps = pd.DatetimeIndex(times)
    daily = bool((stamps == stamps.normalize()).all())
    fmt = "%Y-%m-%d" if daily else "%Y-%m-%dT%H%M"
    names = [prefix + t.strftime(fmt) for t in stamps]
    if len(set(names)) != len(names):  # steps closer than a minute
        names = [prefix + t.strftime("%Y-%m-%dT%H%M%S") for t in stamps]
    return names


def _iso(t: np.datetime64) -> str:
    return str(pd.Timestamp(t).strftime("%Y-%m-%dT%H:%M:%S"))


def _expand_one(s: Scenario, prefix: str) -> list[Scenario]:
    series = open_scenario_series(s)
    spec = s.depth.series
    if spec is None:  # pragma: no cover - open_scenario_series refuses it
        return [s]
    times = series.times
    return [
        replace(s, name=name, depth=replace(s.depth, series=replace(spec, time=(_iso(t),))))
        for name, t in zip(step_names(times, prefix), times, strict=True)
    ]


def _single_step(s: Scenario) -> bool:
    """A series scenario of one instant (given, or already expanded): kept as it is."""
    spec = s.depth.series
    return spec is not None and len(spec.time) == 1 and spec.time[0] != "all"


def expand_series(wf: Workflow) -> Workflow:
    """One scenario per time step of every series scenario, and day-to-day change pairs.

    A series scenario of one instant keeps its name; expanding twice changes nothing.

    Raises:
        WorkflowError: series and other depth scenarios mixed in one workflow.
    """
    if not has_series(wf) or all(_single_step(s) for s in wf.scenarios):
        return wf
    others = [s.name for s in wf.scenarios if s.depth.series is None]
    if others:
        raise WorkflowError(
            f"scenarios {', '.join(others)} are not time series: a workflow maps either a "
            "depth time series or depth scenarios; put them in two workflows"
        )
    several = len(wf.scenarios) > 1
    steps: list[Scenario] = []
    pairs: list[tuple[str, str]] = []
    for s in wf.scenarios:
        one = [s] if _single_step(s) else _expand_one(s, f"{s.name}_" if several else "")
        pairs += [(a.name, b.name) for a, b in itertools.pairwise(one)]
        steps += one
    return replace(wf, scenarios=tuple(steps), compare_pairs=tuple(pairs))


def describe_steps(wf: Workflow) -> str:
    """What ``hazardmap validate`` says a workflow maps: ``"3 scenarios"``, or for a time
    series the steps its selection picks, e.g. ``"10 time steps (2026-01-10 to
    2026-01-19)"`` (per series scenario when there are several).

    Raises:
        WorkflowError: series and other depth scenarios mixed (as :func:`expand_series`).
        InputDataError: a series that cannot be read or selects nothing.
    """
    if not has_series(wf):
        return f"{len(wf.scenarios)} scenarios"
    expand_series(wf)  # refuses what a run refuses
    parts = []
    for s in wf.scenarios:
        times = open_scenario_series(s).times
        first, last = (_shown(t) for t in (times[0], times[-1]))
        span = first if times.size == 1 else f"{first} to {last}"
        parts.append(f"{times.size} time step{'' if times.size == 1 else 's'}, {span}")
    if len(parts) == 1:
        return parts[0]
    named = "; ".join(f"{s.name}: {p}" for s, p in zip(wf.scenarios, parts, strict=True))
    return f"{len(parts)} time series ({named})"


def _shown(t: np.datetime64) -> str:
    """A time as ``validate`` shows it: ISO, without a midnight's ``T00:00:00``."""
    text: str = pd.Timestamp(t).isoformat()
    return text.removesuffix("T00:00:00")


def _step_depth(series: DepthSeries, k: int, dem: xr.DataArray, source: str) -> xr.DataArray:
    values = series.step(k, dem)
    depth = depth_array(values, dem, source)
    return depth.chunk(dem.chunksizes) if is_lazy(dem) else depth


class _Opened:
    """Each series file opened once, and the position of a step's time in it (selected steps)."""

    def __init__(self) -> None:
        self.series: dict[tuple[Any, ...], DepthSeries] = {}

    def step(self, s: Scenario) -> tuple[DepthSeries, int]:
        spec, path = s.depth.series, s.depth.raster
        if spec is None or path is None:
            raise WorkflowError(f"scenario {s.name!r} has no depth time series")
        key = (path, spec.variable, spec.crs, spec.new_snow_days)
        if key not in self.series:
            every_step = replace(spec, time=("all",), every=None)
            self.series[key] = open_depth_series(path, selection(every_step))
        series = self.series[key]
        t = np.datetime64(spec.time[0], "ns")
        hits = np.flatnonzero(series.times.astype("datetime64[ns]") == t)
        if hits.size != 1:
            raise WorkflowError(f"scenario {s.name!r}: no step at {spec.time[0]} in {path}")
        return series, int(hits[0])


def _inputs(wf: Workflow, s: Scenario, depth: xr.DataArray, dem: xr.DataArray) -> ScenarioInput:
    return ScenarioInput(
        depth=depth,
        density_kg_m3=s.density_kg_m3,
        tau_star_pa=fcs.critical_stress_field(s.weak_layer, dem),
        wind=s.wind,
        description={"depth_source": s.depth.describe()},
        uncertainty=dict(wf.uncertainty) or None,
    )


def _block_size(dem: xr.DataArray) -> int:
    """Cells per side of the assembled result's blocks: :data:`BLOCK_SIDE` (the NetCDF's
    512² chunk grid, so its writer stores them directly) or the chunked DEM's blocks. The
    writer computes one step of a block at a time, so the number of steps does not matter."""
    if is_lazy(dem):
        return int(max(dem.data.chunks[0]))
    return BLOCK_SIDE


def map_series(
    wf: Workflow, dem: xr.DataArray, attrs: Mapping[str, Any] | None = None
) -> xr.Dataset:
    """Map an expanded series workflow step after step (see the module docstring).

    Raises:
        WorkflowError: a scenario that is not a single step of a series.
    """
    mapper = StepMapper(
        dem,
        density_kg_m3=wf.density_kg_m3,
        tau_star_pa=wf.tau_star_pa,
        connectivity=wf.connectivity,
        layers=ALL_LAYERS if wf.output.layers == "all" else STANDARD_LAYERS,
    )
    opened = _Opened()
    work = tempfile.TemporaryDirectory(prefix="hazardmap-series-")
    _WORK_DIRS.append(work)
    located = [opened.step(s) for s in wf.scenarios]
    times = np.array([series.times[k] for series, k in located], dtype="datetime64[ns]")
    season = SeasonProducts((int(dem.shape[0]), int(dem.shape[1])), times)
    block = _block_size(dem)
    steps = _StepsFile(Path(work.name) / "steps.nc", len(wf.scenarios), block)
    for i, (s, (series, k)) in enumerate(zip(wf.scenarios, located, strict=True)):
        depth = _step_depth(series, k, dem, s.depth.describe())
        one = mapper.step(s.name, _inputs(wf, s, depth, dem)).compute()
        season.add(i, one["hazard_class"].values[0], one["stress_ratio"].values[0])
        steps.append(i, one)
        log.info("series step %d/%d: %s", i + 1, len(wf.scenarios), s.name)
    return _assemble(steps, block, mapper, season, dem, attrs or {})


class _StepsFile:
    """The steps' grids in one temporary NetCDF of all steps (created at the first step),
    each step's chunks stored by :func:`hazardmap.io.hdf5_chunks.write_block` (ISA-L
    shuffle + deflate in threads, as ``hazard.nc``); the steps' scalar coordinates (names,
    parameters, depth statistics) are kept in memory."""

    def __init__(self, path: Path, steps: int, block: int) -> None:
        self.path, self.steps, self.block = path, steps, block
        self.grids: list[str] = []
        self.scalars: dict[str, list[Any]] = {}
        self.attrs: dict[str, dict[str, Any]] = {}

    def append(self, i: int, one: xr.Dataset) -> None:
        """Step ``i`` (a one-scenario Dataset, computed)."""
        one = one.drop_vars("spatial_ref", errors="ignore")
        if i == 0:
            self._create(one)
        for name, v in one.variables.items():
            if v.dims == ("scenario",):
                self.scalars[str(name)].append(v.values[0])
        with h5py.File(self.path, "r+") as f:
            for name in self.grids:
                step = np.asarray(one[name].values)  # booleans stored as int8, as by xarray
                hdf5_chunks.write_block(f[name], step.astype(f[name].dtype), (i, 0, 0))

    def _create(self, one: xr.Dataset) -> None:
        n = self.steps
        shell = xr.Dataset(coords={"y": one["y"], "x": one["x"]})
        encoding: dict[str, dict[str, Any]] = {}
        for name, v in one.variables.items():
            key = str(name)
            if v.dims == ("scenario",):
                self.scalars[key], self.attrs[key] = [], dict(v.attrs)
            elif v.dims == ("scenario", "y", "x"):
                self.grids.append(key)
                shape = (n, *v.shape[1:])
                empty = placeholder(shape, v.dtype, (1, *v.shape[1:]))
                shell[key] = (v.dims, empty, dict(v.attrs))
                chunks = (1, min(self.block, v.shape[1]), min(self.block, v.shape[2]))
                encoding[key] = {**STEPS_CODEC, "chunksizes": chunks}
        write_structure(shell, encoding, self.path)  # the grids' data: stored step by step

    def opened(self, chunks: dict[str, int]) -> xr.Dataset:
        """The steps, lazily (each step's chunks read once, when written), with their scalar
        coordinates; each grid lists them (but ``scenario``) in its CF ``coordinates``, as
        written before the steps were stored directly."""
        scen = open_read_once(self.path, chunks).assign_coords(self.coords())
        listed = " ".join(sorted(n for n in self.scalars if n != "scenario"))
        for name in self.grids:
            scen[name].encoding["coordinates"] = listed
        return scen

    def coords(self) -> dict[str, tuple[str, npt.NDArray[Any], dict[str, Any]]]:
        """The steps' scalar coordinates, on the ``scenario`` dimension."""
        out = {}
        for name, values in self.scalars.items():
            kind = np.asarray(values[:1]).dtype.kind
            array = np.array(values, dtype=object if kind in "OUS" else None)
            out[name] = ("scenario", array, self.attrs[name])
        return out


def _assemble(
    steps: _StepsFile,
    block: int,
    mapper: StepMapper,
    season: SeasonProducts,
    dem: xr.DataArray,
    attrs: Mapping[str, Any],
) -> xr.Dataset:
    """The steps (lazily, from their files), the terrain, the season layers, georeferenced."""
    chunks = {"scenario": 1, "y": block, "x": block}
    scen = steps.opened(chunks)
    scen = scen.assign_coords(time=("scenario", season.times, dict(TIME_ATTRS)))
    slope = mapper.terrain["slope"]
    valid = np.asarray(slope.notnull().values) & np.isfinite(season.peak)
    ds = xr.merge(
        [
            mapper.terrain.drop_vars("spatial_ref", errors="ignore"),
            scen.drop_vars("spatial_ref", errors="ignore"),
            season.dataset(dem, valid),
        ],
        combine_attrs="override",
    )
    return georeference(ds, dem, attrs)
