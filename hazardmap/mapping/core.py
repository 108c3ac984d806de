"""map_hazard and what one call shares: terrain once, every scenario's layers (fused
kernels in memory where they apply, the fields otherwise), runout, extent."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr
from tqdm.auto import tqdm

from hazardmap.constants import PAPER_DENSITY_KG_M3, PAPER_TAU_STAR_PA
from hazardmap.exceptions import InputDataError
from hazardmap.fields import extent as fext
from hazardmap.fields import snow as fsnow
from hazardmap.fields import terrain as ft
from hazardmap.fields.backend import is_lazy
from hazardmap.fields.depth import uniform_depth
from hazardmap.fields.grid import CellSizes, cell_sizes, grid_crs
from hazardmap.fields.hazard import ConnectivityParams, layer_attrs, scenario_dataset
from hazardmap.fields.layers import CATEGORICAL, MODEL_LAYERS, STANDARD_LAYERS, cf_attrs
from hazardmap.fields.probability import trigger_probability_field
from hazardmap.fields.runout import RunoutParams, runout_dataset, scenario_workers  # issue 16
from hazardmap.io.dem import check_dem_values
from hazardmap.io.depth import check_depth_values, depth_array
from hazardmap.kernels import components as kcomp
from hazardmap.kernels import fused as kfused
from hazardmap.kernels.extent import ExtentSpec
from hazardmap.kernels.fold import prepare_fixed_points
from hazardmap.kernels.pages import on_small_pages, populate_all
from hazardmap.mapping.coords import _georeference, _global_attrs, _stack_scenarios
from hazardmap.mapping.inputs import DepthInput, ScenarioInput
from hazardmap.workflow import WindSpec

log = logging.getLogger(__name__)


def terrain_dataset(dem: xr.DataArray, sizes: CellSizes) -> xr.Dataset:
    """Elevation, slope and aspect of a DEM (once per run; in memory: the fused kernel)."""
    elevation = dem.astype(np.float32, copy=False)  # issue 13: a float32 DEM is not copied
    elevation.attrs = cf_attrs("elevation")
    if is_lazy(dem):
        slope, aspect = ft.slope_aspect(dem, sizes)
    else:
        s, a = (np.empty(dem.shape, np.float32) for _ in range(2))
        populate_all((s, a))  # issue 13, session 8: cheaper than faults
        kfused.terrain_into(np.asarray(elevation.values), sizes.dx_m, sizes.dy_m, s, a)
        slope, aspect = (dem.copy(data=v).rename(n) for n, v in (("slope", s), ("aspect", a)))
        slope.attrs, aspect.attrs = cf_attrs("slope"), cf_attrs("aspect")
    return xr.Dataset({"elevation": elevation, "slope": slope, "aspect": aspect})


def depth_on_grid(depth: DepthInput, dem: xr.DataArray, name: str) -> xr.DataArray:
    """A scenario's depth as a float32 array on the DEM grid (checked if in memory)."""
    if isinstance(depth, xr.DataArray):
        if depth.shape != dem.shape:
            raise InputDataError(
                f"scenario {name!r}: depth array has shape {depth.shape}, the DEM {dem.shape}; "
                "give it on the DEM grid (or a raster file, which is reprojected)"
            )
        if not is_lazy(depth):  # lazy depths are checked where read
            check_depth_values(np.asarray(depth.values), f"scenario {name!r}")
        source = str(depth.attrs.get("source", "array"))
        return depth_array(depth.data.astype(np.float32), dem, source=source)
    return depth_array(uniform_depth(float(depth), dem, name), dem, source=f"uniform {depth} m")


class _WindCache:
    """Wind exposure Sx computed once per distinct (direction, dmax, sector, step)."""

    def __init__(self, dem: xr.DataArray, sizes: CellSizes) -> None:
        self.dem, self.sizes = dem, sizes
        self.fields: dict[tuple[float, float, float, float], xr.DataArray] = {}

    def get(self, wind: WindSpec) -> xr.DataArray:
        key = wind.exposure_key
        if key not in self.fields:
            log.info("wind exposure Sx from %g deg (dmax %g m)", wind.from_deg, wind.dmax_m)
            self.fields[key] = fsnow.wind_exposure(self.dem, self.sizes, *key)
        return self.fields[key]


@dataclass(frozen=True)
class _Run:
    """What every scenario of one map_hazard call shares."""

    dem: xr.DataArray
    terrain: xr.Dataset
    sizes: CellSizes
    winds: _WindCache
    density_kg_m3: float
    tau_star_pa: float | xr.DataArray
    params: ConnectivityParams
    layers: tuple[str, ...]
    # issue 15: where the weak layer is
    forest: fext.ForestInput | None = None
    roughness: fext.RoughnessParams | None = None
    with_extent: bool = False
    runout: RunoutParams | None = None  # issue 16: runout + exposure layers when set
    components: list[kcomp.Components] = field(default_factory=list)
    #: issue 13: W and F grids of finished scenarios, for the next one (no fresh pages)
    spare: list[npt.NDArray[np.bool_]] = field(default_factory=list)
    #: issue 13: the call's only scenario: its W and F live in its class and remote grids
    #: until :func:`kfused.classes_into` overwrites them cell by cell (2 B/cell fewer pages)
    single: bool = False
    stacks: dict[str, npt.NDArray[Any]] = field(default_factory=dict)


def _extent_layers(
    inp: ScenarioInput, run: _Run, depth: xr.DataArray
) -> tuple[xr.DataArray | None, dict[str, xr.DataArray]]:
    """issue 15: a scenario's weak-layer extent, and its layers (none when nothing is set)."""
    if not run.with_extent:
        return None, {}
    spec = inp.extent or ExtentSpec()
    forest = None
    if run.forest is not None:
        forest = run.forest.cover
        spec = replace(spec, forest_cover_max_pct=run.forest.max_pct, forest_kind=run.forest.kind)
    layers: dict[str, xr.DataArray] = {}
    anchored = None
    if run.roughness is not None:
        vrm = fext.roughness_field(run.terrain["elevation"], depth, run.sizes, run.roughness)
        layers["snow_roughness"] = vrm
        anchored = fext.anchored_mask(vrm, run.roughness)
    extent = fext.extent_field(
        spec, run.terrain, forest=forest, layer_mask=inp.layer_mask, anchored=anchored
    )
    valid = run.terrain["slope"].notnull() & depth.notnull()
    layers["weak_layer_extent"] = fext.extent_flag(extent, valid)
    return extent, layers


def _fusable(inp: ScenarioInput, run: _Run) -> bool:
    """issue 13: in memory, standard layers, no wind, extent, runout or geodesic distance."""
    return not (
        run.with_extent
        or run.runout is not None
        or is_lazy(run.terrain["slope"])
        or (isinstance(inp.depth, xr.DataArray) and is_lazy(inp.depth))
        or isinstance(run.tau_star_pa if inp.tau_star_pa is None else inp.tau_star_pa, xr.DataArray)
        or inp.uncertainty is not None
        or run.winds.fields
        or not set(run.layers) <= set(STANDARD_LAYERS)
        or run.params.trigger_distance
        or run.params.max_propagation_m is not None
    )


def _outputs(run: _Run, k: int, shape: tuple[int, int]) -> tuple[kfused.ScenarioArrays, Any, Any]:
    """Scenario k's layers (in the stacks if there are), W and F from the spare grids (a
    single scenario: in its hazard and remote grids)."""
    if run.stacks:
        a, b, c, d, e, remote, hazard = (run.stacks[n][k] for n in STANDARD_LAYERS)
    else:
        a, b, c, d = (np.empty(shape, np.float32) for _ in range(4))
        e, remote, hazard = (np.empty(shape, np.uint8) for _ in range(3))
    if run.single:
        domain, flat = hazard.view(np.bool_), remote.view(np.bool_)
    else:
        domain, flat = (run.spare.pop() if run.spare else np.empty(shape, bool) for _ in range(2))
    # issue 13, session 8: faulted in side by side first (spare grids: resident, a quick no-op)
    populate_all((a, b, c, d, e, remote, hazard, domain, flat))
    return kfused.ScenarioArrays(a, b, c, d, e, domain, flat), remote, hazard


def _components(
    run: _Run, out: kfused.ScenarioArrays, sloped: bool
) -> tuple[kcomp.Components, Any]:
    """W's components (the previous scenario's if its W is this W); unused W grids to spare.
    ``sloped``: W is every cell with a slope (``kcomp.domain_is_sloped``)."""
    previous = next(iter(run.components), None)
    comp, hit = kcomp.label_components(
        out, run.params.connectivity, previous, copy_domain=False, reuse_labels=True, sloped=sloped
    )
    if run.single:  # W is overwritten by the classes: nothing to keep
        return comp, hit
    if comp is previous:
        run.spare.append(out.domain)
    else:
        if previous is not None:
            run.spare.append(previous.domain)
        run.components[:] = [comp]
    return comp, hit


def _fused_layers(
    name: str, inp: ScenarioInput, run: _Run, rho: float, tau: Any, k: int
) -> xr.Dataset:
    """A scenario's standard layers by :mod:`hazardmap.kernels.fused` (scenario_dataset's)."""
    if isinstance(inp.depth, xr.DataArray):
        depth: Any = depth_on_grid(inp.depth, run.dem, name).values
    else:  # a number: checked as uniform_depth checks it, never spread on the grid
        uniform_depth(float(inp.depth), run.dem[:1, :1], name)
        depth = float(inp.depth)
    p = run.params
    params = kfused.ScenarioParams(rho, tau, p.min_depth_m, p.flat_slope_max_deg)
    s_deg = np.asarray(run.terrain["slope"].values)
    out, remote, hazard = _outputs(run, k, s_deg.shape)
    kfused.scenario_into(s_deg, depth, params, out)
    comp, hit = _components(run, out, kcomp.domain_is_sloped(depth, params))
    kfused.classes_into(out, (comp.labels, hit), remote, hazard)
    if not run.single:
        run.spare.append(out.flat)
    arrays = [*(getattr(out, f) for f in STANDARD_LAYERS[:5]), remote, hazard]
    data = {
        n: (("y", "x"), a, layer_attrs(n)) for n, a in zip(STANDARD_LAYERS, arrays, strict=True)
    }
    return xr.Dataset(data, coords={"y": run.terrain["y"], "x": run.terrain["x"]})


def _scenario_layers(name: str, inp: ScenarioInput, run: _Run, k: int = 0) -> xr.Dataset:
    slope = run.terrain["slope"]
    rho = inp.density_kg_m3 if inp.density_kg_m3 is not None else run.density_kg_m3
    tau = inp.tau_star_pa if inp.tau_star_pa is not None else run.tau_star_pa
    if _fusable(inp, run):  # issue 13: in memory, standard layers
        return _fused_layers(name, inp, run, rho, tau, k)
    depth_in = depth_on_grid(inp.depth, run.dem, name)
    # Only cells with a slope are mapped (not the 3×3 rim around nodata): wind moves snow
    # among those cells, so the volume is conserved over exactly what is mapped.
    depth_in = depth_in.where(slope.notnull())
    w = inp.wind
    sx = run.winds.get(w) if w is not None else None
    depth = depth_in
    if sx is not None and w is not None:
        depth = fsnow.wind_loaded_depth(
            depth_in, sx, run.sizes, w.strength, w.max_factor, w.max_depth_m
        )
    layers = run.layers
    if isinstance(tau, xr.DataArray) and "critical_stress" not in layers:
        layers = (*layers, "critical_stress")  # a τ* raster is always worth seeing
    extent, extent_layers = _extent_layers(inp, run, depth)  # issue 15
    ds = scenario_dataset(slope, depth, rho, tau, run.params, run.sizes, layers, extent)
    for extent_name, extent_layer in extent_layers.items():
        ds[extent_name] = extent_layer.reset_coords(drop=True)
    if inp.uncertainty:
        ds["trigger_probability"] = trigger_probability_field(
            ds["snow_depth"], slope, rho, tau, inp.uncertainty
        )
    if run.winds.fields:  # some scenario has wind: every scenario gets both layers
        ds["snow_depth_input"] = depth_in.where(ds["snow_depth"].notnull()).astype(np.float32)
        ds["snow_depth_input"].attrs = layer_attrs("snow_depth_input")
        # the layer's attrs, not one scenario's wind settings (those are coordinates)
        ds["wind_exposure_sx"] = (sx if sx is not None else xr.full_like(slope, np.nan)).astype(
            np.float32
        )
        ds["wind_exposure_sx"].attrs = layer_attrs("wind_exposure_sx")
    return ds


def _every_scenario(inputs: Mapping[str, ScenarioInput], run: _Run) -> list[xr.Dataset]:
    """Each scenario's layers, in order (a progress bar on a terminal)."""
    items = tqdm(inputs.items(), desc="scenarios", unit="scenario", disable=None, leave=False)
    return [_scenario_layers(name, inp, run, k) for k, (name, inp) in enumerate(items)]


def _with_runouts(run: _Run, scenarios: list[xr.Dataset], most: int | None) -> list[xr.Dataset]:
    """Issue 16: each scenario with its runout layers (after its scenario layers). Issue
    13: the scenarios are routed side by side where :func:`scenario_workers` allows (at
    most ``most``), the runout's threads shared among them (the same layers)."""
    if run.runout is None:
        return scenarios
    workers = scenario_workers(run.runout, len(scenarios), run.dem.size, most)
    params = run.runout.shared(workers)

    def with_runout(ds: xr.Dataset) -> xr.Dataset:
        return ds.merge(_runout_layers(run, ds, params))

    if workers == 1:
        return [with_runout(ds) for ds in scenarios]
    with ThreadPoolExecutor(workers, thread_name_prefix="runout") as pool:
        return list(pool.map(with_runout, scenarios))


def _runout_layers(run: _Run, ds: xr.Dataset, params: RunoutParams) -> xr.Dataset:
    """Issue 16: runout of the triggerable zones (the components of T), exposure classes."""
    if "hazard_class" not in ds:
        raise InputDataError("the runout needs the hazard_class layer of the scenario")
    return runout_dataset(run.dem, ds["hazard_class"], run.sizes, params, run.params.connectivity)


def _as_input(value: DepthInput | ScenarioInput) -> ScenarioInput:
    return value if isinstance(value, ScenarioInput) else ScenarioInput(depth=value)


@on_small_pages  # issue 13, session 7: no huge pages where they cost host faults
def map_hazard(
    dem: xr.DataArray,
    depths: Mapping[str, DepthInput | ScenarioInput],
    *,
    density_kg_m3: float = PAPER_DENSITY_KG_M3,
    tau_star_pa: float | xr.DataArray = PAPER_TAU_STAR_PA,
    connectivity: ConnectivityParams | None = None,
    attrs: Mapping[str, Any] | None = None,
    layers: tuple[str, ...] = STANDARD_LAYERS,
    forest: fext.ForestInput | None = None,
    roughness: fext.RoughnessParams | None = None,
    runout: RunoutParams | None = None,
    runout_scenarios: int | None = None,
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
        forest: tree cover on the DEM grid (issue 15): dense forest leaves the collapse
            domain; adds the ``forest_cover`` terrain layer.
        roughness: snow-smoothed roughness filter (issue 15): rough ground anchors the slab;
            adds the ``snow_roughness`` layer. With any extent, layer mask, forest or
            roughness every scenario gets ``weak_layer_extent``; with none, nothing changes.
        runout: Flow-Py runout parameters (issue 16); when given, every scenario also gets
            the runout layers and ``exposure_class`` (:mod:`hazardmap.fields.runout`).
        runout_scenarios: at most this many scenarios routed side by side (issue 13; None:
            :func:`~hazardmap.fields.runout.scenario_workers` alone decides).

    A dask-backed DEM (``dem.chunk(...)``) gives a lazy Dataset computed block by block.

    Returns:
        Dataset with terrain layers on (y, x), scenario layers on (scenario, y, x), the
        scenarios' parameters as auxiliary coordinates, a ``spatial_ref`` grid mapping.
    """
    if not depths:
        raise InputDataError("no scenarios: give at least one depth")
    crs = grid_crs(dem)
    if not is_lazy(dem):
        check_dem_values(np.asarray(dem.values), "array passed to map_hazard", check_range=False)
    inputs = {name: _as_input(v) for name, v in depths.items()}
    run = _make_run(
        dem, inputs, density_kg_m3, tau_star_pa, connectivity, layers, forest, roughness, runout
    )
    per_scenario = _with_runouts(run, _every_scenario(inputs, run), runout_scenarios)
    scen = _stack_scenarios(per_scenario, inputs, density_kg_m3, tau_star_pa, run.stacks)
    terrain = run.terrain if forest is None else run.terrain.assign(forest_cover=forest.layer())
    ds = xr.merge(
        [terrain.drop_vars("spatial_ref", errors="ignore"), scen], combine_attrs="override"
    )
    ds.attrs = {**_global_attrs(), **dict(attrs or {})}
    return _georeference(ds, dem, crs)


def _make_run(
    dem: xr.DataArray,
    inputs: Mapping[str, ScenarioInput],
    density_kg_m3: float,
    tau_star_pa: float | xr.DataArray,
    connectivity: ConnectivityParams | None,
    layers: tuple[str, ...],
    forest: fext.ForestInput | None,
    roughness: fext.RoughnessParams | None,
    runout: RunoutParams | None = None,
) -> _Run:
    """What every scenario shares: terrain, cell sizes, wind exposures (computed once)."""
    if set(layers) & set(MODEL_LAYERS):  # issue 13: their table is built meanwhile
        prepare_fixed_points()
    sizes = cell_sizes(dem)
    run = _Run(
        dem,
        terrain_dataset(dem, sizes),
        sizes,
        _WindCache(dem, sizes),
        density_kg_m3,
        tau_star_pa,
        connectivity or ConnectivityParams(),
        layers,
        forest,
        roughness,
        _any_extent(inputs, forest, roughness),
        runout,
        single=len(inputs) == 1,
    )
    for inp in inputs.values():
        if inp.wind is not None:
            run.winds.get(inp.wind)
    _preallocate(inputs, run)
    return run


def _preallocate(inputs: Mapping[str, ScenarioInput], run: _Run) -> None:
    """issue 13: every scenario by the fused kernel: write into stacks, no ``xr.concat``."""
    if len(inputs) < 2 or not all(_fusable(i, run) for i in inputs.values()):
        return
    shape = (len(inputs), *run.dem.shape)
    for n in STANDARD_LAYERS:
        run.stacks[n] = np.empty(shape, "u1" if n in CATEGORICAL else "f4")


def _any_extent(
    inputs: Mapping[str, ScenarioInput],
    forest: fext.ForestInput | None,
    roughness: fext.RoughnessParams | None,
) -> bool:
    """issue 15: whether anything restricts where the weak layer is."""
    given = any(i.extent is not None or i.layer_mask is not None for i in inputs.values())
    return given or forest is not None or roughness is not None
