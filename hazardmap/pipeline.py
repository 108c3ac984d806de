"""The hazard-mapping pipeline: DEM + depth scenarios → layers → NetCDF/GeoTIFF/PNG/JSON.

- :func:`map_hazard` is the Python API: an xarray DEM and depths in, an ``xarray.Dataset``
  of every layer out, no files.
- :func:`run_workflow` runs a validated :class:`~hazardmap.workflow.Workflow`: reads and
  checks every input before any work, computes the terrain once (slope, aspect, and wind
  exposure once per distinct wind setting), maps every scenario, compares them, and writes
  the outputs atomically.
"""

from __future__ import annotations

import json
import logging
import tempfile
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import dask.array as dsa
import numpy as np
import rasterio
import rasterio.errors
import xarray as xr
from tqdm.auto import tqdm

from hazardmap import __version__
from hazardmap.exceptions import InputDataError
from hazardmap.fields import chunked
from hazardmap.fields import snow as fsnow
from hazardmap.fields import terrain as ft
from hazardmap.fields.grid import CellSizes, cell_sizes, grid_crs
from hazardmap.fields.hazard import (
    ALL_LAYERS,
    LAYER_ATTRS,
    STANDARD_LAYERS,
    ConnectivityParams,
    scenario_dataset,
)
from hazardmap.fields.terrain import ELEVATION_ATTRS
from hazardmap.fields.weak_layer import temperature_field
from hazardmap.io.chunked import read_dem_chunked
from hazardmap.io.mosaic import build_vrt
from hazardmap.io.rasters import (
    check_dem_values,
    check_depth_values,
    depth_array,
    read_dem,
    read_depth_raster,
)
from hazardmap.io.staging import check_target
from hazardmap.kernels import weak_layer as kwl
from hazardmap.kernels.uncertainty import TRIGGER_PROBABILITY_ATTRS, trigger_probability
from hazardmap.outputs import write_run
from hazardmap.synthetic import synthetic_dem
from hazardmap.workflow import DepthSpec, WeakLayerSpec, WindSpec, Workflow, resolved_workflow

log = logging.getLogger(__name__)

DepthInput = float | xr.DataArray


@dataclass(frozen=True)
class ScenarioInput:
    """One scenario for :func:`map_hazard`: depth and its slab / weak-layer / wind settings.

    Attributes:
        depth: vertical snow depth h_∥ (m), a number or a (y, x) array on the DEM grid.
        density_kg_m3: slab density ρ (kg m⁻³); None takes map_hazard's default.
        tau_star_pa: critical stress τ* (Pa), a number or a (y, x) array; None: default.
        wind: wind loading applied to the depth before eq. 13, or None.
        description: resolved parameters recorded on the scenario coordinate.
        uncertainty: ``density_sd_kg_m3`` and ``tau_star_log_sd`` for the
            ``trigger_probability`` layer, or None.
    """

    depth: DepthInput
    density_kg_m3: float | None = None
    tau_star_pa: float | xr.DataArray | None = None
    wind: WindSpec | None = None
    description: Mapping[str, Any] = field(default_factory=dict)
    uncertainty: Mapping[str, float] | None = None


def terrain_dataset(dem: xr.DataArray, sizes: CellSizes) -> xr.Dataset:
    """Elevation, slope and aspect of a DEM as one Dataset (computed once per run)."""
    elevation = dem.astype(np.float32)
    elevation.attrs = dict(ELEVATION_ATTRS)
    slope, aspect = ft.slope_aspect(dem, sizes)
    return xr.Dataset({"elevation": elevation, "slope": slope, "aspect": aspect})


def _depth_on_grid(depth: DepthInput, dem: xr.DataArray, name: str) -> xr.DataArray:
    if isinstance(depth, xr.DataArray):
        if depth.shape != dem.shape:
            raise InputDataError(
                f"scenario {name!r}: depth array has shape {depth.shape}, the DEM {dem.shape}; "
                "give it on the DEM grid (or a raster file, which is reprojected)"
            )
        if not isinstance(depth.data, dsa.Array):  # lazy depths are checked where read
            check_depth_values(np.asarray(depth.values), f"scenario {name!r}")
        source = str(depth.attrs.get("source", "array"))
        return depth_array(depth.data.astype(np.float32), dem, source=source)
    if not np.isfinite(depth) or depth < 0:
        raise InputDataError(f"scenario {name!r}: depth_m = {depth}; expected a depth >= 0 m")
    values = xr.where(dem.notnull(), np.float32(depth), np.float32(np.nan)).astype(np.float32)
    return depth_array(values.data, dem, source=f"uniform {depth} m")


class _WindCache:
    """Wind exposure Sx computed once per distinct (direction, dmax, sector, step)."""

    def __init__(self, dem: xr.DataArray, sizes: CellSizes) -> None:
        self.dem, self.sizes = dem, sizes
        self.fields: dict[tuple[float, float, float, float], xr.DataArray] = {}

    def get(self, wind: WindSpec) -> xr.DataArray:
        key = wind.exposure_key
        if key not in self.fields:
            log.info("wind exposure Sx from %g deg (dmax %g m)", wind.from_deg, wind.dmax_m)
            if isinstance(self.dem.data, dsa.Array):
                sx = self.dem.copy(data=chunked.wind_exposure_dask(self.dem, self.sizes, *key))
                sx.attrs = layer_attrs("wind_exposure_sx")
                self.fields[key] = sx
            else:
                self.fields[key] = fsnow.wind_exposure(self.dem, self.sizes, *key)
        return self.fields[key]


def _wind_loaded(
    depth_in: xr.DataArray, sx: xr.DataArray, sizes: CellSizes, w: WindSpec
) -> xr.DataArray:
    if isinstance(depth_in.data, dsa.Array):
        data = chunked.wind_loaded_depth_dask(
            depth_in.data, sx.data, sizes, w.strength, w.max_factor, w.max_depth_m
        )
        return depth_in.copy(data=data)
    return fsnow.wind_loaded_depth(depth_in, sx, sizes, w.strength, w.max_factor, w.max_depth_m)


def _scenario_layers(
    name: str,
    inp: ScenarioInput,
    dem: xr.DataArray,
    terrain: xr.Dataset,
    sizes: CellSizes,
    winds: _WindCache,
    defaults: tuple[float, float | xr.DataArray],
    params: ConnectivityParams,
    layers: tuple[str, ...],
) -> xr.Dataset:
    depth_in = _depth_on_grid(inp.depth, dem, name)
    # Only cells with a slope are mapped (not the 3×3 rim around nodata): wind moves snow
    # among those cells, so the volume is conserved over exactly what is mapped.
    depth_in = depth_in.where(terrain["slope"].notnull())
    sx = winds.get(inp.wind) if inp.wind is not None else None
    depth = _wind_loaded(depth_in, sx, sizes, inp.wind) if sx is not None and inp.wind else depth_in
    rho = inp.density_kg_m3 if inp.density_kg_m3 is not None else defaults[0]
    tau = inp.tau_star_pa if inp.tau_star_pa is not None else defaults[1]
    if isinstance(tau, xr.DataArray) and "critical_stress" not in layers:
        layers = (*layers, "critical_stress")  # a τ* raster is always worth seeing
    ds = scenario_dataset(terrain["slope"], depth, rho, tau, params, sizes, layers)
    if inp.uncertainty:
        ds["trigger_probability"] = _trigger_probability(
            ds["snow_depth"], terrain["slope"], rho, tau, inp.uncertainty
        )
    if winds.fields:  # some scenario has wind: every scenario gets both layers
        ds["snow_depth_input"] = depth_in.where(ds["snow_depth"].notnull()).astype(np.float32)
        ds["snow_depth_input"].attrs = layer_attrs("snow_depth_input")
        nan_sx = xr.full_like(terrain["slope"], np.nan)
        ds["wind_exposure_sx"] = (sx if sx is not None else nan_sx).astype(np.float32)
        ds["wind_exposure_sx"].attrs = layer_attrs("wind_exposure_sx")
    return ds


def _trigger_probability(
    depth: xr.DataArray,
    slope: xr.DataArray,
    rho: float,
    tau: float | xr.DataArray,
    spread: Mapping[str, float],
) -> xr.DataArray:
    """P(τ > τ*) for an uncertain density and a lognormal τ* (see kernels.uncertainty)."""
    sd_rho = float(spread.get("density_sd_kg_m3", 0.0))
    sd_tau = float(spread.get("tau_star_log_sd", 0.0))

    def kernel(h: Any, a: Any, t: Any) -> Any:
        return trigger_probability(h, a, rho, sd_rho, t, sd_tau)

    tau_da = tau if isinstance(tau, xr.DataArray) else xr.full_like(slope, float(tau))
    out = xr.apply_ufunc(
        kernel, depth, slope, tau_da, dask="parallelized", output_dtypes=[np.float32]
    )
    out.attrs = dict(TRIGGER_PROBABILITY_ATTRS)
    return out


def layer_attrs(name: str) -> dict[str, Any]:
    """CF attributes of a layer."""
    return dict(LAYER_ATTRS[name])


def _as_input(value: DepthInput | ScenarioInput) -> ScenarioInput:
    return value if isinstance(value, ScenarioInput) else ScenarioInput(depth=value)


def map_hazard(
    dem: xr.DataArray,
    depths: Mapping[str, DepthInput | ScenarioInput],
    *,
    density_kg_m3: float = 300.0,
    tau_star_pa: float | xr.DataArray = 480.0,
    connectivity: ConnectivityParams | None = None,
    attrs: Mapping[str, Any] | None = None,
    layers: tuple[str, ...] = STANDARD_LAYERS,
) -> xr.Dataset:
    """Map slab-avalanche triggering hazard for one DEM and several depth scenarios.

    Args:
        dem: elevation (m), (y, x), north-up, with a CRS (rioxarray) and nodata as NaN.
        depths: scenario name → vertical snow depth h_∥ (m) — a number, a (y, x) array on
            the DEM grid, or a :class:`ScenarioInput` with its own ρ, τ* and wind.
        density_kg_m3: default slab density ρ (kg m⁻³).
        tau_star_pa: default critical weak-layer shear stress τ* (Pa), number or (y, x) array.
        connectivity: parameters of the remote-trigger connectivity pass.
        attrs: extra global attributes.
        layers: scenario layers to compute (:data:`STANDARD_LAYERS` or :data:`ALL_LAYERS`).

    A dask-backed DEM (``dem.chunk(...)``) gives a lazy Dataset computed block by block.

    Returns:
        Dataset with terrain layers on (y, x), scenario layers on (scenario, y, x), the
        scenarios' parameters as auxiliary coordinates, a ``spatial_ref`` grid mapping.
    """
    if not depths:
        raise InputDataError("no scenarios: give at least one depth")
    params = connectivity or ConnectivityParams()
    crs = grid_crs(dem)
    if not isinstance(dem.data, dsa.Array):
        check_dem_values(np.asarray(dem.values), "array passed to map_hazard", check_range=False)
    sizes = cell_sizes(dem)
    terrain = terrain_dataset(dem, sizes)
    inputs = {name: _as_input(v) for name, v in depths.items()}
    winds = _WindCache(dem, sizes)
    for inp in inputs.values():
        if inp.wind is not None:
            winds.get(inp.wind)
    defaults = (density_kg_m3, tau_star_pa)
    per_scenario = [
        _scenario_layers(name, inp, dem, terrain, sizes, winds, defaults, params, layers)
        for name, inp in tqdm(
            inputs.items(), desc="scenarios", unit="scenario", disable=None, leave=False
        )
    ]
    if len(per_scenario) == 1:  # no copy of every layer for a single scenario
        scen = per_scenario[0].expand_dims("scenario")
    else:
        scen = xr.concat(per_scenario, dim="scenario", combine_attrs="override")
    scen = scen.assign_coords(scenario=("scenario", np.array(list(inputs), dtype=object)))
    scen["scenario"].attrs = {"long_name": "snow-depth scenario name"}
    scen = scen.assign_coords(_scenario_coords(scen, inputs, density_kg_m3, tau_star_pa))
    ds = xr.merge(
        [terrain.drop_vars("spatial_ref", errors="ignore"), scen], combine_attrs="override"
    )
    ds.attrs = {
        "Conventions": "CF-1.8",
        "title": "slab-avalanche triggering hazard (weak-layer fluid-solid transition model)",
        "institution": "hazardmap",
        "source": f"hazardmap {__version__}",
        "references": "Louchet, Modeling a fluid to solid phase transition in snow weak-layers; "
        "Horn (1981) slope; Winstral et al. (2002) wind exposure",
        "history": f"created by hazardmap {__version__}",
        "sigma_star": kwl.sigma_star().sigma_star,
        "nc_star": kwl.sigma_star().nc_star,
        **dict(attrs or {}),
    }
    return _georeference(ds, dem, crs)


def _scenario_coords(
    scen: xr.Dataset,
    inputs: Mapping[str, ScenarioInput],
    density: float,
    tau_star: float | xr.DataArray,
) -> dict[str, Any]:
    """Auxiliary coordinates on ``scenario``: each scenario's resolved parameters."""

    def stat(fn: Any, name: str) -> list[float]:
        return [
            float(fn(scen[name].isel(scenario=i).values)) for i in range(scen.sizes["scenario"])
        ]

    def tau_value(inp: ScenarioInput) -> float:
        t = inp.tau_star_pa if inp.tau_star_pa is not None else tau_star
        return float(t.mean()) if isinstance(t, xr.DataArray) else float(t)

    wind = [i.wind for i in inputs.values()]
    lazy = isinstance(scen["snow_depth"].data, dsa.Array)  # stats would cost a pass: skipped
    has_depth = not lazy and bool(np.isfinite(scen["snow_depth"].values).any())
    coords: dict[str, tuple[str, Any, dict[str, str]]] = {
        "depth_source": (
            "scenario",
            np.array(
                [
                    str(i.description.get("depth_source", _describe_depth(i.depth)))
                    for i in inputs.values()
                ],
                dtype=object,
            ),
            {"long_name": "source of the scenario's vertical snow depth"},
        ),
        "density_kg_m3": (
            "scenario",
            np.array(
                [
                    i.density_kg_m3 if i.density_kg_m3 is not None else density
                    for i in inputs.values()
                ]
            ),
            {"units": "kg m-3", "long_name": "slab density"},
        ),
        "tau_star_pa": (
            "scenario",
            np.array([tau_value(i) for i in inputs.values()]),
            {"units": "Pa", "long_name": "critical shear stress (mean if a raster)"},
        ),
        "wind_from_deg": (
            "scenario",
            np.array([w.from_deg if w else np.nan for w in wind]),
            {"units": "degree", "long_name": "wind direction (from), NaN: no wind"},
        ),
        "wind_strength": (
            "scenario",
            np.array([w.strength if w else np.nan for w in wind]),
            {"units": "1", "long_name": "wind scour strength, NaN: no wind"},
        ),
    }
    if has_depth:
        coords["depth_mean_m"] = (
            "scenario",
            np.array(stat(np.nanmean, "snow_depth")),
            {"units": "m", "long_name": "mean vertical snow depth"},
        )
        coords["depth_max_m"] = (
            "scenario",
            np.array(stat(np.nanmax, "snow_depth")),
            {"units": "m", "long_name": "maximum vertical snow depth"},
        )
    return coords


def _describe_depth(depth: DepthInput) -> str:
    if isinstance(depth, xr.DataArray):
        return str(depth.attrs.get("source", "array"))
    return f"uniform {depth} m"


def _georeference(ds: xr.Dataset, dem: xr.DataArray, crs: Any) -> xr.Dataset:
    # inplace: rioxarray otherwise deep-copies every array (half the run time at 4096²)
    ds.rio.write_crs(crs, grid_mapping_name="spatial_ref", inplace=True)
    ds.rio.write_transform(dem.rio.transform(), inplace=True)
    ds.rio.write_coordinate_system(inplace=True)
    for name in ds.data_vars:
        ds[name].attrs["grid_mapping"] = "spatial_ref"
    return ds


#: Above this many cells a run is chunked (dask) unless told otherwise (``chunks=0``).
AUTO_CHUNK_CELLS = 64_000_000
#: Temporary directories of VRT mosaics made in this process.
_VRT_DIRS: list[tempfile.TemporaryDirectory[str]] = []

#: Block size (cells per side) of automatically chunked runs.
AUTO_CHUNK_SIZE = 2048


#: Measured peak memory of an in-memory run (bytes per cell): ~35 + ~25 per scenario
#: (55 B/cell at 8192² with one scenario, benchmarks/README.md).
BYTES_PER_CELL_BASE = 35
BYTES_PER_CELL_PER_SCENARIO = 25


def choose_chunks(
    n_cells: int, chunks: int | None, memory_gb: float | None = None, n_scenarios: int = 1
) -> int | None:
    """Block size of a run: given (0 = in memory); else chunked when the estimated in-memory
    footprint exceeds ``memory_gb`` (GiB), or above :data:`AUTO_CHUNK_CELLS` cells."""
    if chunks is not None:
        return chunks or None
    if memory_gb is not None:
        need = n_cells * (BYTES_PER_CELL_BASE + BYTES_PER_CELL_PER_SCENARIO * n_scenarios)
        chunked = need > memory_gb * 2**30
        if chunked:
            log.info(
                "in memory this run would need ~%.1f GiB > budget %.1f GiB: chunked",
                need / 2**30,
                memory_gb,
            )
        return AUTO_CHUNK_SIZE if chunked else None
    return AUTO_CHUNK_SIZE if n_cells > AUTO_CHUNK_CELLS else None


def _raster_cells(path: Path) -> int:
    try:
        with rasterio.open(path) as ds:
            return int(ds.width * ds.height)
    except rasterio.errors.RasterioError:
        return 0  # read_dem reports the problem with the file


def load_dem(wf: Workflow, chunks: int | None = None) -> xr.DataArray:
    """The workflow's DEM (raster file or synthetic), dask-backed in blocks when chunked."""
    d = wf.dem
    budget = (wf.output.memory_gb, len(wf.scenarios))
    if d.synthetic is not None:
        kind = d.synthetic
        dem = synthetic_dem(kind, d.size, d.cell_size_m, d.slope_deg, d.aspect_deg)  # type: ignore[arg-type]
        size = choose_chunks(d.size[0] * d.size[1], chunks, *budget)
        return dem.chunk({"y": size, "x": size}) if size else dem
    path = d.path
    if d.tiles:  # a virtual mosaic (GDAL VRT) of the tiles: one seamless grid
        vrt_dir = tempfile.TemporaryDirectory(prefix="hazardmap-vrt-")
        _VRT_DIRS.append(vrt_dir)  # kept while the (possibly lazy) DEM reads it; removed at exit
        path = build_vrt(list(d.tiles), Path(vrt_dir.name) / "dem.vrt")
    if path is None:  # pragma: no cover - the workflow parser guarantees path or synthetic
        raise InputDataError("[dem] has neither path nor synthetic")
    size = choose_chunks(_raster_cells(path), chunks, *budget)
    if size:
        return read_dem_chunked(
            path, size, crs=d.crs, band=d.band, check_range=not d.allow_any_elevation
        )
    return read_dem(path, crs=d.crs, band=d.band, check_range=not d.allow_any_elevation)


def scenario_depth(spec: DepthSpec, dem: xr.DataArray, name: str) -> DepthInput:
    """Resolve a scenario's depth source to a number or an array on the DEM grid (m)."""
    if spec.kind == "uniform":
        return float(spec.depth_m or 0.0)
    if spec.kind == "raster" and spec.raster is not None:
        d = read_depth_raster(spec.raster, dem)
        return d if spec.scale == 1.0 else d * np.float32(spec.scale)
    if spec.kind == "increment":
        base = (
            read_depth_raster(spec.base_raster, dem)
            if spec.base_raster
            else _depth_on_grid(float(spec.base_depth_m or 0.0), dem, name)
        )
        new = (
            read_depth_raster(spec.new_snow_raster, dem)
            if spec.new_snow_raster
            else float(spec.new_snow_m or 0.0)
        )
        total = base + new
        total.attrs = {"source": spec.describe()}
        return total
    values = fsnow.elevation_gradient_depth(
        dem.values,
        float(spec.depth_m or 0.0),
        float(spec.reference_elevation_m or 0.0),
        float(spec.gradient_m_per_100m or 0.0),
        spec.max_depth_m,
    )
    return depth_array(np.where(np.isfinite(dem.values), values, np.nan), dem, spec.describe())


def reference_critical_stress(spec: WeakLayerSpec) -> float:
    """τ* at the reference temperature (Pa): given, or η0 √(B Σ*/(4A)) (§3.3, eq. 11)."""
    k = spec.kinetics
    if k is None:
        return spec.tau_star_pa
    return float(kwl.critical_stress(k.eta0_pa_s, k.a, k.b_per_s2))


def uniform_critical_stress(spec: WeakLayerSpec) -> float:
    """τ* (Pa) without a lapse rate: at the uniform temperature ``t_k`` if given (eq. 5)."""
    tau_ref = reference_critical_stress(spec)
    t = spec.temperature
    if t is None or t.t_k is None:
        return tau_ref
    return float(kwl.critical_stress_at_temperature(tau_ref, t.q_ev, t.t_ref_k, t.t_k))


def critical_stress_field(spec: WeakLayerSpec, dem: xr.DataArray) -> float | xr.DataArray:
    """τ* (Pa) of a weak-layer spec: a number, or a raster with a temperature lapse rate."""
    t = spec.temperature
    if t is None or t.t_k is not None:
        return uniform_critical_stress(spec)
    tau_ref = reference_critical_stress(spec)
    temp = temperature_field(
        dem.values,
        float(t.t_at_elevation_k or 0.0),
        float(t.reference_elevation_m or 0.0),
        float(t.lapse_k_per_m or 0.0),
    )
    if np.nanmin(temp) <= 0:
        raise InputDataError(
            f"the temperature lapse rate gives T <= 0 K somewhere (min {np.nanmin(temp):.1f} K); "
            "check t_at_elevation_k, reference_elevation_m and lapse_k_per_m"
        )
    tau = kwl.critical_stress_at_temperature(tau_ref, t.q_ev, t.t_ref_k, temp)
    return dem.copy(data=np.asarray(tau, np.float32))


def scenario_inputs(wf: Workflow, dem: xr.DataArray) -> dict[str, ScenarioInput]:
    """Every scenario's inputs, read and checked before any mapping starts."""
    out: dict[str, ScenarioInput] = {}
    for s in wf.scenarios:
        out[s.name] = ScenarioInput(
            depth=scenario_depth(s.depth, dem, s.name),
            density_kg_m3=s.density_kg_m3,
            tau_star_pa=critical_stress_field(s.weak_layer, dem),
            wind=s.wind,
            description={"depth_source": s.depth.describe()},
            uncertainty=dict(wf.uncertainty) or None,
        )
    return out


def map_workflow(wf: Workflow, chunks: int | None = None) -> xr.Dataset:
    """Read a workflow's inputs and map every scenario (no files written; lazy if chunked)."""
    dem = load_dem(wf, chunks)
    inputs = scenario_inputs(wf, dem)
    attrs: dict[str, Any] = {"workflow": json.dumps(resolved_workflow(wf), default=str)}
    if wf.dem.attribution:
        attrs["data_attribution"] = wf.dem.attribution
    return map_hazard(
        dem,
        inputs,
        density_kg_m3=wf.density_kg_m3,
        tau_star_pa=wf.tau_star_pa,
        connectivity=wf.connectivity,
        attrs=attrs,
        layers=ALL_LAYERS if wf.output.layers == "all" else STANDARD_LAYERS,
    )


@dataclass(frozen=True)
class RunResult:
    """What :func:`run_workflow` produced."""

    out_dir: Path
    summary: dict[str, Any]
    seconds: float


def run_workflow(
    wf: Workflow,
    out: Path | None = None,
    overwrite: bool | None = None,
    chunks: int | None = None,
    scheduler: str | None = None,
) -> RunResult:
    """Run a workflow: check inputs, map every scenario, write outputs atomically.

    Args:
        wf: the validated workflow.
        out: output directory (default: the workflow's ``[output] dir``).
        overwrite: replace an existing output directory.
        chunks: block size (cells per side) of a chunked dask run; None: automatic (above
            :data:`AUTO_CHUNK_CELLS` cells); 0: in memory.
        scheduler: address of a dask.distributed scheduler to run on (tcp://host:8786).
    """
    start = time.perf_counter()
    out_dir = Path(out) if out is not None else wf.output.dir
    overwrite = wf.output.overwrite if overwrite is None else overwrite
    check_target(out_dir, overwrite)
    with dask_client(scheduler):
        ds = map_workflow(wf, chunks)
        summary = write_run(ds, wf, out_dir, overwrite, start)
    return RunResult(out_dir, summary, time.perf_counter() - start)


@contextmanager
def dask_client(address: str | None) -> Iterator[None]:
    """Run the dask work of the block on an existing dask.distributed cluster."""
    if address is None:
        yield
        return
    from distributed import Client

    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise InputDataError(
            f"cannot reach the dask scheduler at {address} ({exc}); start it or fix --scheduler"
        ) from exc
    try:
        yield
    finally:
        client.close()
