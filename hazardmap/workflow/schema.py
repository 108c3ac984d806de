"""The allowed keys of every workflow table, derived from the dataclasses of :mod:`.model`.

A table's key names, accepted TOML types and defaults come from ``dataclasses.fields()`` of
its dataclass; ``Literal`` fields check membership by themselves. What the dataclasses cannot
say -- the plausible range of a number and the fix to suggest -- is written here once, as a
:class:`Bound` per numeric key (a numeric field without a bound is a programming error caught
at import). Every bound is checked where the value enters, with a message naming the key,
the range and the fix (:class:`~hazardmap.exceptions.WorkflowError`, exit 2).
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, get_args, get_origin

from hazardmap.fields.hazard import ConnectivityParams
from hazardmap.fields.runout import RunoutParams
from hazardmap.io.avaframe_options import AvaframeOptions  # issue 14: [output.avaframe]
from hazardmap.synthetic import MAX_CELL_SIZE_M, MAX_SLOPE_DEG
from hazardmap.workflow.model import (
    DemConfig,
    DepthSpec,
    ExtentConfig,
    Kinetics,
    OutputConfig,
    RoughnessConfig,
    Scenario,
    SeriesSpec,
    SlabSpec,
    TemperatureSpec,
    TerrainConfig,
    WeakLayerSpec,
    WindSpec,
)

Check = Callable[[object], bool]
SCENARIO_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
#: Every file or folder a run writes at the top of its output directory
#: (hazardmap/outputs.py, io/staging.py, io/mosaic.py and the run log / QGIS project):
#: a scenario directory may not take one of these names (compared case-insensitively).
RESERVED_NAMES = frozenset(
    {
        "terrain",  # outputs.write_geotiffs: terrain layers
        "changes",  # outputs.write_geotiffs: change layers per compare pair
        "avaframe",  # io/avaframe export
        "tiles",  # outputs: per-tile GeoTIFFs ([output] per_tile)
        "hazard_bands",  # io/netcdf_bands.BANDS_DIR: band views of hazard.nc
        "hazard.nc",
        ".hazard.tmp.nc",  # the NetCDF staged for the other writers when netcdf is not asked
        "summary.json",
        "comparison.csv",
        "comparison.json",  # hazardmap compare
        "comparison_areas.png",
        "comparison_maps.png",
        "series_areas.png",  # issue 17: outputs.write_pngs of a time-series run
        "season_layers",  # issue 17: outputs.write_geotiffs: season layers of a time-series run
        "zones.gpkg",
        "hazardmap.log",
        "hazardmap.qgs",
        ".hazardmap-output",  # io/staging.MARKER
    }
)
#: A uniform depth above this (m) is probably centimetres.
MAX_PLAUSIBLE_DEPTH_M = 20.0
#: Longest wind-exposure ray (m); the pipeline also refuses rays longer than the DEM diagonal.
MAX_WIND_DMAX_M = 100_000.0
#: Smallest wind direction step (degrees): below it the ray count explodes.
MIN_WIND_STEP_DEG = 0.1
#: Plausible slab density (kg/m3): fresh snow to ice.
DENSITY_RANGE_KG_M3 = (30.0, 917.0)
#: Plausible critical shear stress (Pa).
TAU_STAR_RANGE_PA = (1.0, 1e5)
#: Plausible activation energy of eq. 5 (eV).
Q_RANGE_EV = (0.0, 5.0)


def is_number(v: object) -> bool:
    """An int or float that is not a bool."""
    return isinstance(v, int | float) and not isinstance(v, bool)


def finite(v: object) -> bool:
    """A finite number."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def within(low: float, high: float, *, open_low: bool = False, open_high: bool = False) -> Check:
    """A check: a finite number in the range (ends closed unless said open)."""

    def check(v: object) -> bool:
        if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
            return False
        return (v > low if open_low else v >= low) and (v < high if open_high else v <= high)

    return check


def positive(v: object) -> bool:
    """A finite number > 0."""
    return finite(v) and float(typing.cast(float, v)) > 0


def non_negative(v: object) -> bool:
    """A finite number >= 0."""
    return finite(v) and float(typing.cast(float, v)) >= 0


def _path(v: object) -> bool:
    return isinstance(v, str) and bool(v.strip()) and "\x00" not in v


def _paths(v: object) -> bool:
    if isinstance(v, str):
        return _path(v)
    return isinstance(v, list) and bool(v) and all(_path(p) for p in v)


@dataclass(frozen=True)
class Bound:
    """The range check and description of one key, and its TOML types if not derivable."""

    check: Check | None
    expect: str
    types: tuple[type, ...] | None = None


@dataclass(frozen=True)
class Key:
    """One allowed key: accepted types, an optional range check, its description, default."""

    types: tuple[type, ...]
    check: Check | None = None
    expect: str = ""
    #: The field's default (``dataclasses.MISSING`` for a required key), for documentation.
    default: object = None


NUM: tuple[type, ...] = (int, float)
PATH = Key((str,), _path, "a file path")
TABLE = Key((dict,), None, "a table")
ANGLE = Bound(within(0.0, 90.0, open_high=True), "a slope in [0, 90) degrees")
DENSITY = Bound(
    within(*DENSITY_RANGE_KG_M3),
    "a slab density in [30, 917] kg/m3 (fresh snow to ice; 0.3 looks like g/cm3: give 300)",
)
TAU_STAR = Bound(
    within(*TAU_STAR_RANGE_PA),
    "a critical stress in [1, 1e5] Pa (the paper's calibration is 480 Pa)",
)
KELVIN = Bound(positive, "a temperature > 0 K (kelvin: -10 degC is 263.15 K)")
ELEVATION = Bound(finite, "a finite elevation in m")


def _literal_key(args: tuple[object, ...]) -> Key:
    kinds = tuple(dict.fromkeys(type(a) for a in args))
    names = [repr(a) for a in args]
    return Key(kinds, lambda v: v in args, " or ".join([", ".join(names[:-1]), names[-1]]))


def _annotation_key(tp: object) -> Key:
    """The TOML types and membership check an annotation implies (``X | None`` -> X)."""
    if get_origin(tp) in (typing.Union, types.UnionType):
        inner = [a for a in get_args(tp) if a is not type(None)]
        if len(inner) == 1:
            return _annotation_key(inner[0])
    if get_origin(tp) is Literal:
        return _literal_key(get_args(tp))
    if get_origin(tp) is tuple:
        item = get_args(tp)[0]
        if get_origin(item) is Literal:
            allowed = get_args(item)
            return Key(
                (list,),
                lambda v: isinstance(v, list) and all(x in allowed for x in v),
                f"a list from {allowed}",
            )
        return Key((list,))
    if dataclasses.is_dataclass(tp):
        return TABLE
    simple: dict[object, Key] = {bool: Key((bool,), None, "true or false"), str: Key((str,))}
    simple.update({int: Key((int,)), float: Key(NUM), Path: PATH})
    if tp in simple:
        return simple[tp]
    raise TypeError(f"no TOML type for annotation {tp!r}")


def derive(
    cls: type,
    bounds: Mapping[str, Bound],
    rename: Mapping[str, str] | None = None,
    skip: tuple[str, ...] = (),
) -> dict[str, Key]:
    """The key table of a dataclass: names, types and defaults from its fields.

    Args:
        cls: the dataclass of the table.
        bounds: range check and description per key (required for every numeric key).
        rename: TOML key of a field whose key differs from the field name.
        skip: fields that are not keys of the table (derived or nested elsewhere).
    """
    rename = rename or {}
    hints = typing.get_type_hints(cls)
    table: dict[str, Key] = {}
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        name = rename.get(f.name, f.name)
        key = _annotation_key(hints[f.name])
        bound = bounds.get(name)
        if bound is None and key.check is None and key.types in (NUM, (int,)):
            raise TypeError(f"{cls.__name__}.{f.name}: a numeric key needs a Bound")
        if bound is not None:
            key = Key(bound.types or key.types, bound.check, bound.expect)
        table[name] = dataclasses.replace(key, default=f.default)
    return table


DEM = derive(
    DemConfig,
    {
        "path": Bound(_paths, "a raster path, a glob, or a list of tile paths", (str, list)),
        "size": Bound(None, "an integer or [rows, cols]", (int, list)),
        "cell_size_m": Bound(
            within(0.0, MAX_CELL_SIZE_M, open_low=True),
            f"a cell size in (0, {MAX_CELL_SIZE_M:g}] m",
        ),
        "slope_deg": Bound(
            within(0.0, MAX_SLOPE_DEG), f"a slope in [0, {MAX_SLOPE_DEG:g}] degrees"
        ),
        "aspect_deg": Bound(
            within(0.0, 360.0, open_high=True),
            "an aspect in [0, 360) degrees clockwise from north (360 is 0)",
        ),
        "band": Bound(positive, "a 1-based band number", (int,)),
        "crs": Bound(None, "a CRS string such as 'EPSG:31287'"),
        "attribution": Bound(None, "a data attribution / licence text"),
    },
    skip=("tiles",),
)
SLAB = derive(SlabSpec, {"density_kg_m3": DENSITY})
WEAK_LAYER = derive(WeakLayerSpec, {"tau_star_pa": TAU_STAR})
KINETICS = derive(
    Kinetics,
    {
        "eta0_pa_s": Bound(positive, "a finite viscosity > 0 Pa s"),
        "a": Bound(positive, "a finite constant A > 0 (dimensionless)"),
        "b_per_s2": Bound(positive, "a finite rate B > 0 s^-2"),
    },
)
TEMPERATURE = derive(
    TemperatureSpec,
    {
        "q_ev": Bound(within(*Q_RANGE_EV), "an activation energy in [0, 5] eV"),
        "t_ref_k": KELVIN,
        "t_k": KELVIN,
        "t_at_elevation_k": KELVIN,
        "reference_elevation_m": ELEVATION,
        "lapse_k_per_m": Bound(
            within(-0.1, 0.1, open_low=True, open_high=True),
            "a lapse rate in (-0.1, 0.1) K/m, e.g. -0.0065",
        ),
    },
)
WIND = derive(
    WindSpec,
    {
        "from_deg": Bound(within(0.0, 360.0), "a direction in [0, 360] degrees (from)"),
        "dmax_m": Bound(
            within(0.0, MAX_WIND_DMAX_M, open_low=True),
            f"a ray length in (0, {MAX_WIND_DMAX_M:g}] m (typically 100-300 m)",
        ),
        "sector_deg": Bound(
            within(0.0, 360.0, open_low=True), "a sector width in (0, 360] degrees"
        ),
        "step_deg": Bound(
            within(MIN_WIND_STEP_DEG, 360.0),
            f"a step in [{MIN_WIND_STEP_DEG:g}, sector_deg] degrees (smaller steps cost "
            "memory and time without changing Sx)",
        ),
        "strength": Bound(within(0.0, 100.0), "a strength in [0, 100] (dimensionless, e.g. 1)"),
        "max_factor": Bound(within(1.0, 100.0), "a factor in [1, 100]"),
        "max_depth_m": Bound(
            within(0.0, 100.0, open_low=True), "a depth in (0, 100] m (more: centimetres?)"
        ),
    },
)
CONNECTIVITY = derive(
    ConnectivityParams,
    {
        "min_depth_m": Bound(non_negative, "a depth >= 0 m"),
        "flat_slope_max_deg": ANGLE,
        "max_propagation_m": Bound(positive, "a distance > 0 m"),
        # issue 15
        "min_release_area_m2": Bound(non_negative, "an area >= 0 m2 (0: every cell counts)"),
    },
)
# issue 16: [runout] (Flow-Py parameters, com4FlowPy's defaults; present = on)
RUNOUT = derive(
    RunoutParams,
    {
        "alpha_deg": Bound(
            within(0.0, 90.0, open_low=True, open_high=True),
            "a travel angle in (0, 90) degrees (com4FlowPy's default is 25)",
        ),
        "exponent": Bound(
            lambda v: isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 1000,
            "an integer Holmgren exponent in [1, 1000] (com4FlowPy's default is 8)",
            (int,),
        ),
        "flux_threshold": Bound(
            within(0.0, 1.0, open_low=True), "a flux threshold in (0, 1] (default 3e-4)"
        ),
        "max_z_delta_m": Bound(
            within(0.0, 1e5, open_low=True), "an energy-line height cap in (0, 1e5] m"
        ),
        "release_stride": Bound(
            lambda v: isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 10_000,
            "an integer stride in [1, 10000] (1 routes every release cell)",
            (int,),
        ),
        "max_release_cells": Bound(
            lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1,
            "an integer number of release cells >= 1",
            (int,),
        ),
        # issue 16, session 3: skip dominated release cells; threads of the routing
        "dominance_flux": Bound(within(0.0, 1.0), "a flux in [0, 1] (0 routes every release cell)"),
        "threads": Bound(
            lambda v: isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 1024,
            "an integer number of threads in [0, 1024] (0: all cores)",
            (int,),
        ),
    },
)
OUTPUT = derive(
    OutputConfig,
    {
        "memory_gb": Bound(positive, "a memory budget > 0 GiB"),
        "min_zone_area_m2": Bound(non_negative, "an area >= 0 m² (0 keeps every zone)"),
    },
)
DEPTH = derive(
    DepthSpec,
    {
        "depth_m": Bound(non_negative, "a vertical depth >= 0 m"),
        "depth_scale": Bound(non_negative, "a factor >= 0"),
        "base_depth_m": Bound(non_negative, "a vertical depth >= 0 m"),
        "new_snow_m": Bound(non_negative, "a new-snow depth >= 0 m"),
        "reference_elevation_m": ELEVATION,
        "gradient_m_per_100m": Bound(finite, "a gradient in m per 100 m"),
        "max_depth_m": Bound(positive, "a depth > 0 m"),
    },
    rename={"raster": "depth_raster", "scale": "depth_scale"},
    skip=("kind", "series"),
)
SCENARIO = {
    **derive(
        Scenario,
        {
            "name": Bound(
                lambda v: isinstance(v, str) and bool(SCENARIO_NAME.fullmatch(v)),
                "letters, digits, _ . -",
            ),
            "density_kg_m3": DENSITY,
        },
        skip=("depth",),
    ),
    **DEPTH,
    "tau_star_pa": Key(NUM, TAU_STAR.check, TAU_STAR.expect),
}
# --- issue 17: the keys of a depth time series (a depth_raster that is a CF NetCDF/Zarr) ---


def _series_time(v: object) -> bool:
    if isinstance(v, str):
        return bool(v.strip())
    return isinstance(v, list) and len(v) == 2 and all(isinstance(t, str) and t for t in v)


SERIES = derive(
    SeriesSpec,
    {
        "variable": Bound(None, "the name of the snow-depth variable in the file"),
        "time": Bound(
            _series_time,
            '"all", one time "2026-01-05" or a range ["2026-01-01", "2026-01-31"]',
            (str, list),
        ),
        "every": Bound(None, "a pandas frequency such as '1D' or '6h'"),
        "crs": Bound(None, "a CRS string such as 'EPSG:32632'"),
        "new_snow_days": Bound(
            within(0.0, 366.0, open_low=True), "a number of days in (0, 366], e.g. 1 or 3"
        ),
    },
)
SCENARIO.update(SERIES)
# --- end issue 17 ----------------------------------------------------------------------------
SCHEMA: dict[str, dict[str, Key]] = {
    "dem": DEM,
    "slab": SLAB,
    "weak_layer": WEAK_LAYER,
    "kinetics": KINETICS,
    "temperature": TEMPERATURE,
    "connectivity": CONNECTIVITY,
    "scenario": SCENARIO,
    "wind": WIND,
    "sweep": {
        "depth_m": Key(
            (list,),
            lambda v: isinstance(v, list) and bool(v) and all(within(0, 100)(d) for d in v),
            "a non-empty list of depths in [0, 100] m",
        ),
        "prefix": Key(
            (str,),
            lambda v: isinstance(v, str) and bool(SCENARIO_NAME.fullmatch(v + "0")),
            "a name prefix",
        ),
        "wind": TABLE,
    },
    "compare": {
        "base": Key((str,), None, "a scenario name"),
        "pairs": Key(
            (list,),
            lambda v: isinstance(v, list) and all(isinstance(p, list) and len(p) == 2 for p in v),
            "a list of [base, other] scenario-name pairs",
        ),
    },
    "uncertainty": {
        "density_sd_kg_m3": Key(NUM, within(0.0, 500.0), "a standard deviation in [0, 500] kg/m3"),
        "tau_star_log_sd": Key(NUM, within(0.0, 5.0), "a log-space standard deviation in [0, 5]"),
    },
    "output": OUTPUT,
    "runout": RUNOUT,  # issue 16
}
#: Tables that may appear at the top level of a workflow (the others are nested).
TOP_LEVEL = tuple(k for k in SCHEMA if k not in ("kinetics", "temperature", "wind"))


# issue 15: where the weak layer is ([weak_layer.extent], [terrain], [terrain.roughness])
EXTENT = derive(
    ExtentConfig,
    {
        "aspects": Bound(
            lambda v: isinstance(v, list) and all(isinstance(a, str) for a in v),
            "a list of EAWS aspects, e.g. ['NW', 'N', 'NE', 'E']",
            (list,),
        ),
        "elevation_min_m": ELEVATION,
        "elevation_max_m": ELEVATION,
        "flat_slope_max_deg": ANGLE,
    },
)
ROUGHNESS = derive(
    RoughnessConfig,
    {"max_vrm": Bound(within(0.0, 1.0), "a vector ruggedness in [0, 1] (default 0.01)")},
)
TERRAIN = derive(
    TerrainConfig,
    {
        "forest_cover_max_pct": Bound(
            within(0.0, 100.0), "a tree cover in [0, 100] % (default 40 %, AutoATES v2)"
        )
    },
)
SCHEMA.update({"extent": EXTENT, "roughness": ROUGHNESS, "terrain": TERRAIN})
TOP_LEVEL = (*TOP_LEVEL, "terrain")
# issue 14: [output.avaframe], nested in [output] (so not in TOP_LEVEL)
SCHEMA["output.avaframe"] = derive(
    AvaframeOptions,
    {
        "min_zone_area_m2": Bound(non_negative, "an area >= 0 m² (0 keeps every zone)"),
        "mesh_cell_size_m": Bound(
            within(0.0, MAX_CELL_SIZE_M, open_low=True),
            f"a cell size in (0, {MAX_CELL_SIZE_M:g}] m (AvaFrame's default mesh is 5 m)",
        ),
    },
)
