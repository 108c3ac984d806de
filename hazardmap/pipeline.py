"""The hazard-mapping pipeline: DEM + depth scenarios → layers → NetCDF/GeoTIFF/PNG/JSON.

- :func:`map_hazard` is the Python API: an xarray DEM and depths in, an ``xarray.Dataset``
  of every layer out, no files.
- :func:`run_workflow` runs a validated :class:`~hazardmap.workflow.Workflow`: reads the
  inputs, checks them before any work, maps every scenario (terrain once), and writes the
  outputs atomically.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from hazardmap import __version__
from hazardmap.exceptions import InputDataError
from hazardmap.fields import terrain as ft
from hazardmap.fields.grid import CellSizes, cell_sizes, grid_crs
from hazardmap.fields.hazard import (
    ConnectivityParams,
    class_areas_m2,
    class_counts,
    scenario_dataset,
)
from hazardmap.fields.terrain import ELEVATION_ATTRS
from hazardmap.io import writers
from hazardmap.io.quicklook import quicklook
from hazardmap.io.rasters import check_depth_values, depth_array, read_dem, read_depth_raster
from hazardmap.io.staging import check_target, staged_directory
from hazardmap.synthetic import synthetic_dem
from hazardmap.workflow import Workflow

log = logging.getLogger(__name__)

TERRAIN_LAYERS = ("elevation", "slope", "aspect")
SCENARIO_LAYERS = (
    "snow_depth",
    "slab_thickness",
    "shear_stress",
    "stress_ratio",
    "triggerable",
    "remote_trigger",
    "hazard_class",
    "trigger_distance",
)

DepthInput = float | xr.DataArray


def terrain_dataset(dem: xr.DataArray, sizes: CellSizes) -> xr.Dataset:
    """Elevation, slope and aspect of a DEM as one Dataset (computed once per run)."""
    elevation = dem.astype(np.float32)
    elevation.attrs = dict(ELEVATION_ATTRS)
    return xr.Dataset(
        {
            "elevation": elevation,
            "slope": ft.slope(dem, sizes),
            "aspect": ft.aspect(dem, sizes),
        }
    )


def _depth_on_grid(depth: DepthInput, dem: xr.DataArray, name: str) -> xr.DataArray:
    if isinstance(depth, xr.DataArray):
        if depth.shape != dem.shape:
            raise InputDataError(
                f"scenario {name!r}: depth array has shape {depth.shape}, the DEM {dem.shape}; "
                "give it on the DEM grid (or a raster file, which is reprojected)"
            )
        values = np.asarray(depth.values, dtype=np.float32)
        check_depth_values(values, f"scenario {name!r}")
        return depth_array(values, dem, source=str(depth.attrs.get("source", "array")))
    if not np.isfinite(depth) or depth < 0:
        raise InputDataError(f"scenario {name!r}: depth_m = {depth}; expected a depth >= 0 m")
    values = np.where(np.isfinite(dem.values), np.float32(depth), np.float32(np.nan))
    return depth_array(values, dem, source=f"uniform {depth} m")


def map_hazard(
    dem: xr.DataArray,
    depths: Mapping[str, DepthInput],
    *,
    density_kg_m3: float = 300.0,
    tau_star_pa: float = 480.0,
    connectivity: ConnectivityParams | None = None,
    attrs: Mapping[str, Any] | None = None,
) -> xr.Dataset:
    """Map slab-avalanche triggering hazard for one DEM and several depth scenarios.

    Args:
        dem: elevation (m), (y, x), north-up, with a CRS (rioxarray) and nodata as NaN.
        depths: scenario name → vertical snow depth h_∥ (m): a number or a (y, x) array on
            the DEM grid.
        density_kg_m3: slab density ρ (kg m⁻³).
        tau_star_pa: critical weak-layer shear stress τ* (Pa).
        connectivity: parameters of the remote-trigger connectivity pass.
        attrs: extra global attributes.

    Returns:
        Dataset with terrain layers on (y, x), scenario layers on (scenario, y, x), a
        ``spatial_ref`` grid-mapping coordinate and CF attributes.
    """
    if not depths:
        raise InputDataError("no scenarios: give at least one depth")
    params = connectivity or ConnectivityParams()
    crs = grid_crs(dem)
    sizes = cell_sizes(dem)
    terrain = terrain_dataset(dem, sizes)
    per_scenario = [
        scenario_dataset(
            terrain["slope"],
            _depth_on_grid(depth, dem, name),
            density_kg_m3,
            tau_star_pa,
            params,
            sizes,
        )
        for name, depth in depths.items()
    ]
    scen = xr.concat(per_scenario, dim="scenario", combine_attrs="override")
    scen = scen.assign_coords(scenario=("scenario", np.array(list(depths), dtype=object)))
    scen["scenario"].attrs = {"long_name": "snow-depth scenario name"}
    ds = xr.merge(
        [terrain.drop_vars("spatial_ref", errors="ignore"), scen], combine_attrs="override"
    )
    ds.attrs = {
        "Conventions": "CF-1.8",
        "title": "slab-avalanche triggering hazard (weak-layer fluid-solid transition model)",
        "institution": "hazardmap",
        "source": f"hazardmap {__version__}",
        "references": "Louchet, Modeling a fluid to solid phase transition in snow weak-layers; "
        "Horn (1981) slope",
        "density_kg_m3": float(density_kg_m3),
        "tau_star_pa": float(tau_star_pa),
        "cell_area_m2_min": float(sizes.area_m2.min()),
        **dict(attrs or {}),
    }
    return _georeference(ds, dem, crs)


def _georeference(ds: xr.Dataset, dem: xr.DataArray, crs: Any) -> xr.Dataset:
    ds = ds.rio.write_crs(crs, grid_mapping_name="spatial_ref")
    ds = ds.rio.write_transform(dem.rio.transform())
    ds = ds.rio.write_coordinate_system()
    for name in ds.data_vars:
        ds[name].attrs["grid_mapping"] = "spatial_ref"
    return ds


@dataclass(frozen=True)
class RunResult:
    """What :func:`run_workflow` produced."""

    out_dir: Path
    summary: dict[str, Any]
    seconds: float


def load_dem(wf: Workflow) -> xr.DataArray:
    """The workflow's DEM: a raster file or a synthetic terrain."""
    d = wf.dem
    if d.synthetic is not None:
        return synthetic_dem(d.synthetic, d.size, d.cell_size_m, d.slope_deg, d.aspect_deg)  # type: ignore[arg-type]
    assert d.path is not None  # guaranteed by the workflow parser
    return read_dem(d.path, crs=d.crs, band=d.band)


def load_depths(wf: Workflow, dem: xr.DataArray) -> dict[str, DepthInput]:
    """Every scenario's depth, read and checked before any mapping starts."""
    depths: dict[str, DepthInput] = {}
    for s in wf.scenarios:
        if s.depth_raster is not None:
            depths[s.name] = read_depth_raster(s.depth_raster, dem)
        else:
            assert s.depth_m is not None  # guaranteed by the workflow parser
            depths[s.name] = s.depth_m
    return depths


def summarise(ds: xr.Dataset, wf: Workflow, seconds: float) -> dict[str, Any]:
    """summary.json content: per scenario cell counts and areas per class, parameters."""
    sizes = cell_sizes(ds)
    scenarios: dict[str, Any] = {}
    for s in wf.scenarios:
        hz = np.asarray(ds["hazard_class"].sel(scenario=s.name).values)
        depth = np.asarray(ds["snow_depth"].sel(scenario=s.name).values)
        scenarios[s.name] = {
            "depth_source": str(s.depth_raster) if s.depth_raster else f"uniform {s.depth_m} m",
            "depth_mean_m": float(np.nanmean(depth)) if np.isfinite(depth).any() else None,
            "density_kg_m3": wf.density_kg_m3,
            "tau_star_pa": wf.tau_star_pa,
            "cells": class_counts(hz),
            "area_m2": class_areas_m2(hz, sizes),
        }
    return {
        "hazardmap_version": __version__,
        "workflow": str(wf.source) if wf.source else None,
        "dem": {
            "crs": grid_crs(ds).to_string(),
            "shape": [int(ds.sizes["y"]), int(ds.sizes["x"])],
            "valid_cells": int(np.isfinite(ds["elevation"].values).sum()),
            "cell_size_m": [float(sizes.dx_m.mean()), float(sizes.dy_m.mean())],
        },
        "connectivity": vars(wf.connectivity),
        "scenarios": scenarios,
        "attribution": ds.attrs.get("data_attribution"),
        "seconds": round(seconds, 3),
    }


def write_outputs(ds: xr.Dataset, wf: Workflow, stage: Path, summary: dict[str, Any]) -> None:
    """Write every requested format into the staging directory."""
    formats = set(wf.output.formats)
    if "netcdf" in formats:
        writers.write_netcdf(ds, stage / "hazard.nc")
    tags = {"hazardmap_version": __version__}
    if ds.attrs.get("data_attribution"):
        tags["data_attribution"] = str(ds.attrs["data_attribution"])
    if "geotiff" in formats:
        (stage / "terrain").mkdir()
        for name in writers.geotiff_layers(ds, TERRAIN_LAYERS):
            writers.write_geotiff(ds[name], stage / "terrain" / f"{name}.tif", tags)
    sizes = cell_sizes(ds)
    shade = ft.hillshade(ds["elevation"], sizes) if "png" in formats else None
    for scen in wf.scenarios:
        sdir = stage / scen.name
        sdir.mkdir(exist_ok=True)
        one = ds.sel(scenario=scen.name)
        if "geotiff" in formats:
            for layer in writers.geotiff_layers(ds, SCENARIO_LAYERS):
                writers.write_geotiff(one[layer], sdir / f"{layer}.tif", tags)
        if shade is not None:
            b = ds.rio.bounds()
            quicklook(
                shade,
                np.asarray(one["hazard_class"].values),
                (b[0], b[2], b[1], b[3]),
                float(sizes.dx_m.mean() * ds.sizes["x"]),
                f"{scen.name}: hazard classes",
                sdir / "quicklook.png",
            )
    writers.write_json(summary, stage / "summary.json")


def run_workflow(wf: Workflow, out: Path | None = None, overwrite: bool | None = None) -> RunResult:
    """Run a workflow: check inputs, map every scenario, write outputs atomically."""
    start = time.perf_counter()
    out_dir = Path(out) if out is not None else wf.output.dir
    overwrite = wf.output.overwrite if overwrite is None else overwrite
    check_target(out_dir, overwrite)
    dem = load_dem(wf)
    depths = load_depths(wf, dem)
    attrs: dict[str, Any] = {"workflow": _workflow_text(wf)}
    attribution = wf.dem.attribution
    if attribution:
        attrs["data_attribution"] = attribution
    ds = map_hazard(
        dem,
        depths,
        density_kg_m3=wf.density_kg_m3,
        tau_star_pa=wf.tau_star_pa,
        connectivity=wf.connectivity,
        attrs=attrs,
    )
    with staged_directory(out_dir, overwrite) as stage:
        summary = summarise(ds, wf, time.perf_counter() - start)
        write_outputs(ds, wf, stage, summary)
    seconds = time.perf_counter() - start
    return RunResult(out_dir, summary, seconds)


def _workflow_text(wf: Workflow) -> str:
    """The full resolved workflow as JSON text (recorded in every output)."""
    import json

    resolved = {
        "dem": {k: str(v) if isinstance(v, Path) else v for k, v in vars(wf.dem).items()},
        "slab": {"density_kg_m3": wf.density_kg_m3},
        "weak_layer": {"tau_star_pa": wf.tau_star_pa},
        "connectivity": vars(wf.connectivity),
        "scenario": [
            {k: str(v) if isinstance(v, Path) else v for k, v in vars(s).items()}
            for s in wf.scenarios
        ],
        "output": {"formats": list(wf.output.formats)},
    }
    return json.dumps(resolved, default=str)
