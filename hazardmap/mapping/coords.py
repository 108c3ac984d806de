"""The scenario dimension of a result: stacking, auxiliary coordinates, global attributes
and the CF grid mapping."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from hazardmap.fields.backend import is_lazy
from hazardmap.fields.grid import grid_crs
from hazardmap.kernels import fold
from hazardmap.mapping.inputs import DepthInput, ScenarioInput
from hazardmap.version import __version__


def _stack_scenarios(
    per_scenario: list[xr.Dataset],
    inputs: Mapping[str, ScenarioInput],
    density: float,
    tau_star: float | xr.DataArray,
    stacks: Mapping[str, npt.NDArray[Any]] | None = None,
) -> xr.Dataset:
    """The scenarios' layers on a ``scenario`` dimension, their parameters as coordinates."""
    if stacks:  # the fused kernel wrote every scenario into these (scenario, y, x) arrays
        first, dims = per_scenario[0], ("scenario", "y", "x")
        data = {n: (dims, a, first[n].attrs) for n, a in stacks.items() if n in first}
        scen = xr.Dataset(data, coords={"y": first["y"], "x": first["x"]})
    elif len(per_scenario) == 1:  # no copy of every layer for a single scenario
        scen = per_scenario[0].expand_dims("scenario")
    else:
        scen = xr.concat(per_scenario, dim="scenario", combine_attrs="override")
    scen = scen.assign_coords(scenario=("scenario", np.array(list(inputs), dtype=object)))
    scen["scenario"].attrs = {"long_name": "snow-depth scenario name"}
    return scen.assign_coords(_scenario_coords(scen, inputs, density, tau_star))


def _global_attrs() -> dict[str, Any]:
    return {
        "Conventions": "CF-1.8",
        "title": "slab-avalanche triggering hazard (weak-layer fluid-solid transition model)",
        "institution": "hazardmap",
        "source": f"hazardmap {__version__}",
        "references": "Louchet, Modeling a fluid to solid phase transition in snow weak-layers; "
        "Horn (1981) slope; Winstral et al. (2002) wind exposure",
        "history": f"created by hazardmap {__version__}",
        "sigma_star": fold.sigma_star().sigma_star,
        "nc_star": fold.sigma_star().nc_star,
    }


_Coord = tuple[str, Any, dict[str, str]]


def _scenario_coords(
    scen: xr.Dataset,
    inputs: Mapping[str, ScenarioInput],
    density: float,
    tau_star: float | xr.DataArray,
) -> dict[str, _Coord]:
    """Auxiliary coordinates on ``scenario``: each scenario's resolved parameters."""

    def tau_value(inp: ScenarioInput) -> float:
        t = inp.tau_star_pa if inp.tau_star_pa is not None else tau_star
        return float(t.mean()) if isinstance(t, xr.DataArray) else float(t)

    def coord(values: list[Any], attrs: dict[str, str], dtype: Any = None) -> _Coord:
        return ("scenario", np.array(values, dtype=dtype), attrs)

    ins = list(inputs.values())
    wind = [i.wind for i in ins]
    coords = {
        "depth_source": coord(
            [str(i.description.get("depth_source", _describe_depth(i.depth))) for i in ins],
            {"long_name": "source of the scenario's vertical snow depth"},
            object,
        ),
        "density_kg_m3": coord(
            [i.density_kg_m3 if i.density_kg_m3 is not None else density for i in ins],
            {"units": "kg m-3", "long_name": "slab density"},
        ),
        "tau_star_pa": coord(
            [tau_value(i) for i in ins],
            {"units": "Pa", "long_name": "critical shear stress (mean if a raster)"},
        ),
        "wind_from_deg": coord(
            [w.from_deg if w else np.nan for w in wind],
            {"units": "degree", "long_name": "wind direction (from), NaN: no wind"},
        ),
        "wind_strength": coord(
            [w.strength if w else np.nan for w in wind],
            {"units": "1", "long_name": "wind scour strength, NaN: no wind"},
        ),
    }
    coords.update(_depth_stats(scen["snow_depth"], ins))
    return coords


def _depth_stats(depth: xr.DataArray, inputs: list[ScenarioInput]) -> dict[str, _Coord]:
    """Mean and maximum depth per scenario; skipped when lazy (they would cost a pass)."""
    if is_lazy(depth):
        return {}
    stats = []
    for k, inp in enumerate(inputs):
        sums = DepthSums.of(inp.depth, inp.wind)
        sums.add(np.asarray(depth.isel(scenario=k).values))
        stats.append(sums.mean_max)
    if not any(np.isfinite(mx) for _, mx in stats):
        return {}
    return {
        "depth_mean_m": (
            "scenario",
            np.array([m for m, _ in stats]),
            {"units": "m", "long_name": "mean vertical snow depth"},
        ),
        "depth_max_m": (
            "scenario",
            np.array([mx for _, mx in stats]),
            {"units": "m", "long_name": "maximum vertical snow depth"},
        ),
    }


#: Rows per strip of :class:`DepthSums`.
_STRIP_ROWS = 512


def finite_sum_count_max(part: npt.NDArray[np.floating[Any]]) -> tuple[float, int, float]:
    """Sum (float64), count and maximum of the finite cells of ``part`` (0, 0, −inf if none).
    A part with no NaN is summed in place, without copying its values out (same bits)."""
    finite = np.isfinite(part)
    n = int(np.count_nonzero(finite))
    if not n:
        return 0.0, 0, -np.inf
    values = part if n == part.size else part[finite]
    return float(values.sum(dtype=np.float64)), n, float(values.max())


@dataclass
class DepthSums:
    """NaN-skipping mean and maximum of a depth layer, added part by part.

    Summed in row strips (float64 sums): no full-grid copy or mask at the run's peak. A
    ``uniform`` depth (a number, no wind) is its float32 value on every finite cell: its
    mean and maximum are that value (the float64 sum of n equal float32 values is exact
    below 2²⁹ cells), found without the pass (issue 13, session 7: 0.11 s per 8192² layer).
    """

    uniform: float | None = None
    total: float = 0.0
    count: int = 0
    peak: float = -np.inf

    @classmethod
    def of(cls, depth: object, wind: object = None) -> DepthSums:
        """Sums of a scenario's layer whose depth input is ``depth`` with ``wind`` loading:
        uniform for a number without wind."""
        if isinstance(depth, int | float) and not isinstance(depth, bool) and wind is None:
            return cls(uniform=float(depth))
        return cls()

    def add(self, part: npt.NDArray[np.floating[Any]]) -> None:
        strips = range(0, part.shape[0], _STRIP_ROWS)
        if self.uniform is not None:  # the value, once some cell holds it
            if not self.count and any(np.isfinite(part[r : r + _STRIP_ROWS]).any() for r in strips):
                v = float(np.float32(self.uniform))
                self.total, self.count, self.peak = v, 1, v
            return
        for r in strips:
            t, n, m = finite_sum_count_max(part[r : r + _STRIP_ROWS])
            self.total, self.count, self.peak = self.total + t, self.count + n, max(self.peak, m)

    @property
    def mean_max(self) -> tuple[float, float]:
        """(mean, maximum); NaN, NaN when no cell is finite."""
        return (self.total / self.count, self.peak) if self.count else (math.nan, math.nan)


def _describe_depth(depth: DepthInput) -> str:
    if isinstance(depth, xr.DataArray):
        return str(depth.attrs.get("source", "array"))
    return f"uniform {depth} m"


def _georeference(ds: xr.Dataset, dem: xr.DataArray, crs: Any) -> xr.Dataset:
    """The CRS, transform and coordinate attributes rioxarray writes, set on ``ds`` in place.

    rioxarray writes them on a stand-in holding only the x and y coordinates, and they are
    copied from it: its accessors, cached on every object they touch, form reference cycles
    (object → accessor → object), and on ``ds`` those kept every layer alive after the
    caller dropped the result, until Python's cycle collector ran (issue 13, session 7: the
    next call then paid for freeing the last one's GBs). Same variables and attributes.
    """
    stand_in = xr.Dataset(coords={"y": ds["y"].variable, "x": ds["x"].variable})
    stand_in.rio.write_crs(crs, grid_mapping_name="spatial_ref", inplace=True)
    stand_in.rio.write_transform(dem.rio.transform(), inplace=True)
    stand_in.rio.write_coordinate_system(inplace=True)
    if "spatial_ref" in ds.coords:  # replaced at the end, as rioxarray does
        del ds.coords["spatial_ref"]
    ds.coords["spatial_ref"] = stand_in["spatial_ref"].variable
    for axis in ("y", "x"):
        ds.coords[axis].attrs.update(stand_in[axis].attrs)
    for key in ("crs", "transform", "grid_mapping"):
        ds.attrs.pop(key, None)
    ds.encoding["grid_mapping"] = "spatial_ref"
    for name in ds.data_vars:
        if {"y", "x"} <= set(ds[name].dims):
            ds[name].encoding["grid_mapping"] = "spatial_ref"
        ds[name].attrs["grid_mapping"] = "spatial_ref"
    return ds


def georeference(ds: xr.Dataset, dem: xr.DataArray, attrs: Mapping[str, Any]) -> xr.Dataset:
    """The global attributes and the CF grid mapping of a result assembled step by step."""
    ds.attrs = {**_global_attrs(), **dict(attrs)}
    ds = _georeference(ds, dem, grid_crs(dem))
    # the CF checker asks a name of the grid mapping of a file with a time axis (section 3.3)
    ds["spatial_ref"].attrs["long_name"] = "coordinate reference system of the grid"
    return ds
