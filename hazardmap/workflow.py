"""Workflow files: one TOML file read in one place into typed, frozen objects.

Unknown keys are an error that names the key (with a "did you mean" hint), values are
type- and range-checked, and paths are resolved relative to the workflow file. Nothing in a
workflow is ever executed. ``hazardmap template`` prints a commented template
(:data:`TEMPLATE`).
"""

from __future__ import annotations

import difflib
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast, get_args

from hazardmap.exceptions import WorkflowError
from hazardmap.fields.hazard import ConnectivityParams
from hazardmap.synthetic import KINDS

OutputFormat = Literal["netcdf", "geotiff", "png"]
FORMATS: tuple[str, ...] = get_args(OutputFormat)
SCENARIO_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class DemConfig:
    """``[dem]``: a raster path, or a synthetic terrain."""

    path: Path | None = None
    synthetic: str | None = None
    size: tuple[int, int] = (200, 200)
    cell_size_m: float = 5.0
    slope_deg: float = 35.0
    aspect_deg: float = 0.0
    crs: str | None = None
    band: int | None = None
    attribution: str | None = None


@dataclass(frozen=True)
class Scenario:
    """``[[scenario]]``: a named vertical snow depth, uniform or from a raster."""

    name: str
    depth_m: float | None = None
    depth_raster: Path | None = None


@dataclass(frozen=True)
class OutputConfig:
    """``[output]``."""

    dir: Path
    formats: tuple[str, ...] = FORMATS
    overwrite: bool = False


@dataclass(frozen=True)
class Workflow:
    """A whole, validated workflow."""

    dem: DemConfig
    scenarios: tuple[Scenario, ...]
    output: OutputConfig
    density_kg_m3: float = 300.0
    tau_star_pa: float = 480.0
    connectivity: ConnectivityParams = field(default_factory=ConnectivityParams)
    source: Path | None = None
    raw: Mapping[str, Any] = field(default_factory=dict)


Check = Callable[[Any], bool]


def _positive(v: Any) -> bool:
    return bool(v > 0)


def _non_negative(v: Any) -> bool:
    return bool(v >= 0)


def _angle(v: Any) -> bool:
    return bool(0 <= v < 90)


@dataclass(frozen=True)
class Key:
    """One allowed key: accepted types, an optional range check and its description."""

    types: tuple[type, ...]
    check: Check | None = None
    expect: str = ""


NUM = (int, float)
SCHEMA: dict[str, dict[str, Key]] = {
    "dem": {
        "path": Key((str,), None, "a raster file path"),
        "synthetic": Key((str,), lambda v: v in KINDS, f"one of {', '.join(KINDS)}"),
        "size": Key((int, list), None, "an integer or [rows, cols]"),
        "cell_size_m": Key(NUM, _positive, "a cell size > 0 m"),
        "slope_deg": Key(NUM, _angle, "a slope in [0, 90) degrees"),
        "aspect_deg": Key(NUM, lambda v: 0 <= v <= 360, "an aspect in [0, 360] degrees"),
        "crs": Key((str,), None, "a CRS string such as 'EPSG:31287'"),
        "band": Key((int,), _positive, "a 1-based band number"),
        "attribution": Key((str,), None, "a data attribution / licence text"),
    },
    "slab": {"density_kg_m3": Key(NUM, _positive, "a density > 0 kg/m3")},
    "weak_layer": {"tau_star_pa": Key(NUM, _positive, "a critical stress > 0 Pa")},
    "connectivity": {
        "min_depth_m": Key(NUM, _non_negative, "a depth >= 0 m"),
        "flat_slope_max_deg": Key(NUM, _angle, "a slope in [0, 90) degrees"),
        "connectivity": Key((int,), lambda v: v in (4, 8), "4 or 8"),
        "max_propagation_m": Key(NUM, _positive, "a distance > 0 m"),
        "trigger_distance": Key((bool,), None, "true or false"),
    },
    "scenario": {
        "name": Key((str,), lambda v: bool(SCENARIO_NAME.match(v)), "letters, digits, _ . -"),
        "depth_m": Key(NUM, _non_negative, "a vertical depth >= 0 m"),
        "depth_raster": Key((str,), None, "a raster file path"),
    },
    "output": {
        "dir": Key((str,), None, "a directory path"),
        "formats": Key((list,), lambda v: all(f in FORMATS for f in v), f"a list from {FORMATS}"),
        "overwrite": Key((bool,), None, "true or false"),
    },
}


def _unknown(key: str, allowed: Mapping[str, Any], where: str, source: str) -> WorkflowError:
    hint = difflib.get_close_matches(key, list(allowed), n=1)
    did = f" (did you mean {hint[0]!r}?)" if hint else ""
    return WorkflowError(
        f"{source}: unknown key {key!r} in {where}{did}; allowed keys: {', '.join(allowed)}"
    )


def _section(table: Any, name: str, source: str, where: str | None = None) -> dict[str, Any]:
    """Validate one table against :data:`SCHEMA` and return its values."""
    where = where or f"[{name}]"
    if not isinstance(table, dict):
        raise WorkflowError(f"{source}: {where} must be a table, got {type(table).__name__}")
    schema = SCHEMA[name]
    for key, value in table.items():
        if key not in schema:
            raise _unknown(key, schema, where, source)
        spec = schema[key]
        bad_type = not isinstance(value, spec.types) or (
            isinstance(value, bool) and bool not in spec.types
        )
        if bad_type or (spec.check is not None and not spec.check(value)):
            raise WorkflowError(f"{source}: {where} {key} = {value!r}; expected {spec.expect}")
    return dict(table)


def _resolve(base: Path, value: str | None) -> Path | None:
    return None if value is None else (base / value).resolve()


def _size(value: Any, source: str) -> tuple[int, int]:
    if isinstance(value, int):
        value = [value, value]
    if len(value) != 2 or not all(isinstance(v, int) and v >= 3 for v in value):
        raise WorkflowError(f"{source}: [dem] size = {value!r}; expected n or [rows, cols], >= 3")
    return int(value[0]), int(value[1])


def _dem(table: dict[str, Any], base: Path, source: str) -> DemConfig:
    d = _section(table, "dem", source)
    if ("path" in d) == ("synthetic" in d):
        raise WorkflowError(
            f"{source}: [dem] needs exactly one of path = '...' or synthetic = '...'"
        )
    return DemConfig(
        path=_resolve(base, d.get("path")),
        synthetic=d.get("synthetic"),
        size=_size(d.get("size", 200), source),
        cell_size_m=float(d.get("cell_size_m", 5.0)),
        slope_deg=float(d.get("slope_deg", 35.0)),
        aspect_deg=float(d.get("aspect_deg", 0.0)),
        crs=d.get("crs"),
        band=d.get("band"),
        attribution=d.get("attribution"),
    )


def _scenarios(items: Any, base: Path, source: str) -> tuple[Scenario, ...]:
    if not isinstance(items, list) or not items:
        raise WorkflowError(f"{source}: give at least one [[scenario]] with a name and a depth")
    out: list[Scenario] = []
    for i, item in enumerate(items, start=1):
        s = _section(item, "scenario", source, f"[[scenario]] #{i}")
        if "name" not in s:
            raise WorkflowError(f"{source}: [[scenario]] #{i} has no name")
        if ("depth_m" in s) == ("depth_raster" in s):
            raise WorkflowError(
                f"{source}: scenario {s['name']!r} needs exactly one of depth_m or depth_raster"
            )
        if any(o.name == s["name"] for o in out):
            raise WorkflowError(f"{source}: scenario name {s['name']!r} is used twice")
        depth = s.get("depth_m")
        out.append(
            Scenario(
                name=s["name"],
                depth_m=None if depth is None else float(depth),
                depth_raster=_resolve(base, s.get("depth_raster")),
            )
        )
    return tuple(out)


def parse_workflow(
    data: Mapping[str, Any], source: str = "<workflow>", base: Path | None = None
) -> Workflow:
    """Validate a parsed TOML mapping into a :class:`Workflow`.

    Args:
        data: the TOML document as a mapping.
        source: the file name, used in error messages.
        base: directory that relative paths are resolved against.
    """
    base = base or Path.cwd()
    allowed = {**{k: None for k in SCHEMA if k != "scenario"}, "scenario": None}
    for key in data:
        if key not in allowed:
            raise _unknown(key, allowed, "the top level", source)
    if "dem" not in data:
        raise WorkflowError(f"{source}: missing [dem] table (path = '...' or synthetic = '...')")
    slab = _section(data.get("slab", {}), "slab", source)
    weak = _section(data.get("weak_layer", {}), "weak_layer", source)
    conn = _section(data.get("connectivity", {}), "connectivity", source)
    out = _section(data.get("output", {}), "output", source)
    max_prop = conn.get("max_propagation_m")
    return Workflow(
        dem=_dem(data["dem"], base, source),
        scenarios=_scenarios(data.get("scenario"), base, source),
        output=OutputConfig(
            dir=cast(Path, _resolve(base, out.get("dir", "out"))),
            formats=tuple(dict.fromkeys(out.get("formats", FORMATS))),
            overwrite=bool(out.get("overwrite", False)),
        ),
        density_kg_m3=float(slab.get("density_kg_m3", 300.0)),
        tau_star_pa=float(weak.get("tau_star_pa", 480.0)),
        connectivity=ConnectivityParams(
            min_depth_m=float(conn.get("min_depth_m", 0.05)),
            flat_slope_max_deg=float(conn.get("flat_slope_max_deg", 20.0)),
            connectivity=conn.get("connectivity", 8),
            max_propagation_m=None if max_prop is None else float(max_prop),
            trigger_distance=bool(conn.get("trigger_distance", False)),
        ),
        source=Path(source) if source != "<workflow>" else None,
        raw=dict(data),
    )


def load_workflow(path: Path | str) -> Workflow:
    """Read and validate a TOML workflow file; paths inside are relative to it."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise WorkflowError(f"workflow {path}: file not found") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise WorkflowError(f"workflow {path}: cannot read it ({exc})") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise WorkflowError(f"workflow {path}: not valid TOML ({exc}); fix the syntax") from exc
    return parse_workflow(data, str(path), path.resolve().parent)


TEMPLATE = """\
# hazardmap workflow (TOML). Paths are relative to this file. Units are in the key names.

[dem]
path = "../data/tirol_wog_5m.tif"   # any raster GDAL reads (GeoTIFF, ESRI ASCII grid, ...)
# crs = "EPSG:31287"                # only if the file has no CRS (or a wrong one)
# band = 1                          # for multi-band files
# synthetic = "valley"              # instead of path: plane, cone, bowl, valley, ridge
# size = [200, 300]                 # synthetic grid rows, cols
# cell_size_m = 5.0
# slope_deg = 35.0
# aspect_deg = 0.0

[slab]
density_kg_m3 = 300.0               # slab density rho (paper: 300)

[weak_layer]
tau_star_pa = 480.0                 # critical shear stress tau* (paper calibration: 480 Pa)

[connectivity]
min_depth_m = 0.05                  # continuous weak layer (collapse domain) from this depth
flat_slope_max_deg = 20.0           # flat collapse zones are below this slope
connectivity = 8                    # 8 or 4 neighbours
# max_propagation_m = 500.0         # remote triggering only this far (geodesic, through snow)
# trigger_distance = true           # also write the trigger_distance layer (m)

[[scenario]]                        # vertical snow depth h_parallel, uniform ...
name = "hs40"
depth_m = 0.40

# [[scenario]]                      # ... or a raster (reprojected onto the DEM if needed)
# name = "lidar"
# depth_raster = "depth.tif"

[output]
dir = "../out/demo"
formats = ["netcdf", "geotiff", "png"]
# overwrite = false                 # or hazardmap run --overwrite
"""
