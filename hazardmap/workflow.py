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
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, cast, get_args

from hazardmap.exceptions import WorkflowError
from hazardmap.fields.hazard import ConnectivityParams
from hazardmap.synthetic import KINDS

OutputFormat = Literal["netcdf", "geotiff", "png", "gpkg", "avaframe"]
FORMATS: tuple[str, ...] = get_args(OutputFormat)
SCENARIO_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
#: Names a scenario directory may not take: they are the run's own outputs.
RESERVED_NAMES = frozenset(
    {
        "terrain",
        "changes",
        "avaframe",
        "hazard.nc",
        "summary.json",
        "comparison.csv",
        "zones.gpkg",
        ".hazardmap-output",
    }
)
#: A uniform depth above this (m) is probably centimetres.
MAX_PLAUSIBLE_DEPTH_M = 20.0


@dataclass(frozen=True)
class DemConfig:
    """``[dem]``: a raster path, or a synthetic terrain."""

    path: Path | None = None
    tiles: tuple[Path, ...] = ()
    synthetic: str | None = None
    size: tuple[int, int] = (200, 200)
    cell_size_m: float = 5.0
    slope_deg: float = 35.0
    aspect_deg: float = 0.0
    crs: str | None = None
    band: int | None = None
    attribution: str | None = None
    allow_any_elevation: bool = False


@dataclass(frozen=True)
class Kinetics:
    """``[weak_layer.kinetics]``: η0 (Pa s), A (dimensionless), B at T_ref (s⁻²), eq. 11."""

    eta0_pa_s: float
    a: float
    b_per_s2: float


@dataclass(frozen=True)
class TemperatureSpec:
    """``[weak_layer.temperature]``: eq. 5 shift of τ* from T_ref to T (uniform or lapse rate)."""

    q_ev: float
    t_ref_k: float
    t_k: float | None = None
    t_at_elevation_k: float | None = None
    reference_elevation_m: float | None = None
    lapse_k_per_m: float | None = None


@dataclass(frozen=True)
class WeakLayerSpec:
    """``[weak_layer]``: τ* given directly, or from the kinetic model, optionally at T."""

    tau_star_pa: float = 480.0
    kinetics: Kinetics | None = None
    temperature: TemperatureSpec | None = None


@dataclass(frozen=True)
class WindSpec:
    """``[scenario.wind]``: wind loading (direction the wind comes FROM, clockwise from N)."""

    from_deg: float
    dmax_m: float = 100.0
    sector_deg: float = 30.0
    step_deg: float = 5.0
    strength: float = 1.0
    max_factor: float | None = None
    max_depth_m: float | None = None

    @property
    def exposure_key(self) -> tuple[float, float, float, float]:
        """Settings that determine Sx: scenarios sharing them share one Sx field."""
        return (self.from_deg, self.dmax_m, self.sector_deg, self.step_deg)


DepthKind = Literal["uniform", "raster", "increment", "gradient"]


@dataclass(frozen=True)
class DepthSpec:
    """Where a scenario's vertical depth comes from (all depths in m)."""

    kind: DepthKind
    depth_m: float | None = None
    raster: Path | None = None
    scale: float = 1.0
    base_depth_m: float | None = None
    base_raster: Path | None = None
    new_snow_m: float | None = None
    new_snow_raster: Path | None = None
    reference_elevation_m: float | None = None
    gradient_m_per_100m: float | None = None
    max_depth_m: float | None = None

    def describe(self) -> str:
        """A one-line description of the depth source."""
        if self.kind == "uniform":
            return f"uniform {self.depth_m} m"
        if self.kind == "raster":
            return f"raster {self.raster}" + (f" x {self.scale}" if self.scale != 1.0 else "")
        if self.kind == "increment":
            base = self.base_raster or f"{self.base_depth_m} m"
            new = self.new_snow_raster or f"{self.new_snow_m} m"
            return f"base {base} + new snow {new}"
        return (
            f"{self.depth_m} m at {self.reference_elevation_m} m "
            f"{self.gradient_m_per_100m:+} m/100 m"
            + (f", max {self.max_depth_m} m" if self.max_depth_m is not None else "")
        )


@dataclass(frozen=True)
class Scenario:
    """``[[scenario]]``: a named vertical snow depth with its slab and weak-layer settings."""

    name: str
    depth: DepthSpec
    density_kg_m3: float = 300.0
    weak_layer: WeakLayerSpec = field(default_factory=WeakLayerSpec)
    wind: WindSpec | None = None

    @property
    def depth_m(self) -> float | None:
        """The uniform depth (m) of a uniform scenario, else None."""
        return self.depth.depth_m if self.depth.kind == "uniform" else None


@dataclass(frozen=True)
class OutputConfig:
    """``[output]``."""

    dir: Path
    formats: tuple[str, ...] = FORMATS
    overwrite: bool = False
    layers: str = "standard"
    geotiff_layers: str = "standard"
    netcdf_compression: str = "zlib"
    per_tile: bool = False
    memory_gb: float | None = None


@dataclass(frozen=True)
class Workflow:
    """A whole, validated workflow."""

    dem: DemConfig
    scenarios: tuple[Scenario, ...]
    output: OutputConfig
    density_kg_m3: float = 300.0
    weak_layer: WeakLayerSpec = field(default_factory=WeakLayerSpec)
    connectivity: ConnectivityParams = field(default_factory=ConnectivityParams)
    compare_pairs: tuple[tuple[str, str], ...] = ()
    uncertainty: Mapping[str, float] = field(default_factory=dict)
    source: Path | None = None
    raw: Mapping[str, Any] = field(default_factory=dict)

    @property
    def tau_star_pa(self) -> float:
        """The workflow-level τ* given directly (Pa)."""
        return self.weak_layer.tau_star_pa


Check = Callable[[Any], bool]


def _positive(v: Any) -> bool:
    return _finite(v) and bool(v > 0)


def _non_negative(v: Any) -> bool:
    return _finite(v) and bool(v >= 0)


def _angle(v: Any) -> bool:
    return bool(0 <= v < 90)


@dataclass(frozen=True)
class Key:
    """One allowed key: accepted types, an optional range check and its description."""

    types: tuple[type, ...]
    check: Check | None = None
    expect: str = ""


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _finite(v: Any) -> bool:
    return _is_number(v) and v == v and abs(v) != float("inf")


NUM = (int, float)
PATH = Key((str,), lambda v: bool(v.strip()) and "\x00" not in v, "a file path")
WEAK_LAYER = {
    "tau_star_pa": Key(NUM, _positive, "a critical stress > 0 Pa"),
    "kinetics": Key((dict,), None, "a table"),
    "temperature": Key((dict,), None, "a table"),
}
WIND = {
    "from_deg": Key(NUM, lambda v: 0 <= v <= 360, "a direction in [0, 360] degrees (from)"),
    "dmax_m": Key(NUM, _positive, "a distance > 0 m"),
    "sector_deg": Key(NUM, lambda v: 0 <= v < 360, "a sector width in [0, 360) degrees"),
    "step_deg": Key(NUM, _positive, "a step > 0 degrees"),
    "strength": Key(NUM, _non_negative, "a strength >= 0 (dimensionless)"),
    "max_factor": Key(NUM, lambda v: v >= 1, "a factor >= 1"),
    "max_depth_m": Key(NUM, _positive, "a depth > 0 m"),
}
SCHEMA: dict[str, dict[str, Key]] = {
    "dem": {
        "path": Key(
            (str, list),
            lambda v: bool(v) and (isinstance(v, str) or all(isinstance(p, str) for p in v)),
            "a raster path, a glob, or a list of tile paths",
        ),
        "synthetic": Key((str,), lambda v: v in KINDS, f"one of {', '.join(KINDS)}"),
        "size": Key((int, list), None, "an integer or [rows, cols]"),
        "cell_size_m": Key(NUM, _positive, "a cell size > 0 m"),
        "slope_deg": Key(NUM, _angle, "a slope in [0, 90) degrees"),
        "aspect_deg": Key(NUM, lambda v: 0 <= v <= 360, "an aspect in [0, 360] degrees"),
        "crs": Key((str,), None, "a CRS string such as 'EPSG:31287'"),
        "band": Key((int,), _positive, "a 1-based band number"),
        "attribution": Key((str,), None, "a data attribution / licence text"),
        "allow_any_elevation": Key((bool,), None, "true or false"),
    },
    "slab": {"density_kg_m3": Key(NUM, _positive, "a density > 0 kg/m3")},
    "weak_layer": WEAK_LAYER,
    "kinetics": {
        "eta0_pa_s": Key(NUM, _positive, "a viscosity > 0 Pa s"),
        "a": Key(NUM, _positive, "a constant A > 0 (dimensionless)"),
        "b_per_s2": Key(NUM, _positive, "a rate B > 0 s^-2"),
    },
    "temperature": {
        "q_ev": Key(NUM, _non_negative, "an activation energy >= 0 eV"),
        "t_ref_k": Key(NUM, _positive, "a temperature > 0 K"),
        "t_k": Key(NUM, _positive, "a temperature > 0 K"),
        "t_at_elevation_k": Key(NUM, _positive, "a temperature > 0 K"),
        "reference_elevation_m": Key(NUM, _finite, "an elevation in m"),
        "lapse_k_per_m": Key(NUM, lambda v: abs(v) < 0.1, "a lapse rate in K/m, e.g. -0.0065"),
    },
    "connectivity": {
        "min_depth_m": Key(NUM, _non_negative, "a depth >= 0 m"),
        "flat_slope_max_deg": Key(NUM, _angle, "a slope in [0, 90) degrees"),
        "connectivity": Key((int,), lambda v: v in (4, 8), "4 or 8"),
        "max_propagation_m": Key(NUM, _positive, "a distance > 0 m"),
        "trigger_distance": Key((bool,), None, "true or false"),
    },
    "scenario": {
        "name": Key((str,), lambda v: bool(SCENARIO_NAME.fullmatch(v)), "letters, digits, _ . -"),
        "depth_m": Key(NUM, _non_negative, "a vertical depth >= 0 m"),
        "depth_raster": PATH,
        "depth_scale": Key(NUM, _non_negative, "a factor >= 0"),
        "base_depth_m": Key(NUM, _non_negative, "a vertical depth >= 0 m"),
        "base_raster": PATH,
        "new_snow_m": Key(NUM, _non_negative, "a new-snow depth >= 0 m"),
        "new_snow_raster": PATH,
        "reference_elevation_m": Key(NUM, _finite, "an elevation in m"),
        "gradient_m_per_100m": Key(NUM, _finite, "a gradient in m per 100 m"),
        "max_depth_m": Key(NUM, _positive, "a depth > 0 m"),
        "density_kg_m3": Key(NUM, _positive, "a density > 0 kg/m3"),
        "tau_star_pa": Key(NUM, _positive, "a critical stress > 0 Pa"),
        "weak_layer": Key((dict,), None, "a table"),
        "wind": Key((dict,), None, "a table"),
    },
    "wind": WIND,
    "sweep": {
        "depth_m": Key(
            (list,),
            lambda v: bool(v) and all(_finite(d) and 0 <= d <= 100 for d in v),
            "a non-empty list of depths >= 0 m",
        ),
        "prefix": Key((str,), lambda v: bool(SCENARIO_NAME.fullmatch(v + "0")), "a name prefix"),
        "wind": Key((dict,), None, "a table"),
    },
    "compare": {
        "base": Key((str,), None, "a scenario name"),
        "pairs": Key(
            (list,),
            lambda v: all(isinstance(p, list) and len(p) == 2 for p in v),
            "a list of [base, other] scenario-name pairs",
        ),
    },
    "uncertainty": {
        "density_sd_kg_m3": Key(NUM, _non_negative, "a standard deviation >= 0 kg/m3"),
        "tau_star_log_sd": Key(NUM, _non_negative, "a log-space standard deviation >= 0"),
    },
    "output": {
        "dir": PATH,
        "formats": Key((list,), lambda v: all(f in FORMATS for f in v), f"a list from {FORMATS}"),
        "overwrite": Key((bool,), None, "true or false"),
        "layers": Key((str,), lambda v: v in ("standard", "all"), "'standard' or 'all'"),
        "geotiff_layers": Key((str,), lambda v: v in ("standard", "all"), "'standard' or 'all'"),
        "per_tile": Key((bool,), None, "true or false"),
        "memory_gb": Key(NUM, _positive, "a memory budget > 0 GiB"),
        "netcdf_compression": Key(
            (str,), lambda v: v in ("zlib", "zstd", "none"), "'zlib', 'zstd' or 'none'"
        ),
    },
}


def _unknown(key: str, allowed: Mapping[str, Any], where: str, source: str) -> WorkflowError:
    hint = difflib.get_close_matches(str(key), [str(k) for k in allowed], n=1)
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
        try:
            bad_value = not bad_type and spec.check is not None and not spec.check(value)
        except TypeError:  # e.g. a list check meeting a list of tables
            bad_value = True
        if bad_type or bad_value:
            raise WorkflowError(f"{source}: {where} {key} = {value!r}; expected {spec.expect}")
    return dict(table)


def _resolve(base: Path, value: str | None) -> Path | None:
    return None if value is None else (base / value).resolve()


def _size(value: Any, source: str) -> tuple[int, int]:
    if isinstance(value, int):
        value = [value, value]
    if len(value) != 2 or not all(isinstance(v, int) and 3 <= v <= 100_000 for v in value):
        raise WorkflowError(f"{source}: [dem] size = {value!r}; expected n or [rows, cols], >= 3")
    return int(value[0]), int(value[1])


def _dem(table: Any, base: Path, source: str) -> DemConfig:
    d = _section(table, "dem", source)
    if ("path" in d) == ("synthetic" in d):
        raise WorkflowError(
            f"{source}: [dem] needs exactly one of path = '...' or synthetic = '...'"
        )
    tiles: tuple[Path, ...] = ()
    path = d.get("path")
    if isinstance(path, list) or (isinstance(path, str) and any(c in path for c in "*?[")):
        from hazardmap.io.mosaic import expand_tiles

        tiles = tuple(expand_tiles(path, base))
        path = None
    return DemConfig(
        path=_resolve(base, path),
        tiles=tiles,
        synthetic=d.get("synthetic"),
        size=_size(d.get("size", 200), source),
        cell_size_m=float(d.get("cell_size_m", 5.0)),
        slope_deg=float(d.get("slope_deg", 35.0)),
        aspect_deg=float(d.get("aspect_deg", 0.0)),
        crs=d.get("crs"),
        band=d.get("band"),
        attribution=d.get("attribution"),
        allow_any_elevation=bool(d.get("allow_any_elevation", False)),
    )


def _weak_layer(table: Any, source: str, where: str, default: WeakLayerSpec) -> WeakLayerSpec:
    w = _section(table, "weak_layer", source, where)
    kinetics = default.kinetics
    if "kinetics" in w:
        k = _section(w["kinetics"], "kinetics", source, f"{where}.kinetics")
        missing = [key for key in SCHEMA["kinetics"] if key not in k]
        if missing:
            raise WorkflowError(f"{source}: {where}.kinetics needs {', '.join(missing)}")
        kinetics = Kinetics(float(k["eta0_pa_s"]), float(k["a"]), float(k["b_per_s2"]))
    if "kinetics" in w and "tau_star_pa" in w:
        raise WorkflowError(
            f"{source}: {where} gives both tau_star_pa and kinetics; give one (τ* directly, or "
            "from the model's kinetic constants)"
        )
    temperature = default.temperature
    if "temperature" in w:
        temperature = _temperature(w["temperature"], source, f"{where}.temperature")
    tau = float(w["tau_star_pa"]) if "tau_star_pa" in w else default.tau_star_pa
    if "tau_star_pa" in w:
        kinetics = None
    return WeakLayerSpec(tau, kinetics, temperature)


def _temperature(table: Any, source: str, where: str) -> TemperatureSpec:
    t = _section(table, "temperature", source, where)
    lapse_keys = ("t_at_elevation_k", "reference_elevation_m", "lapse_k_per_m")
    has_lapse = [k in t for k in lapse_keys]
    if "q_ev" not in t or "t_ref_k" not in t:
        raise WorkflowError(f"{source}: {where} needs q_ev and t_ref_k")
    if ("t_k" in t) == any(has_lapse) or (any(has_lapse) and not all(has_lapse)):
        raise WorkflowError(
            f"{source}: {where} needs either t_k (uniform) or all of {', '.join(lapse_keys)}"
        )
    return TemperatureSpec(**{k: float(v) for k, v in t.items()})


def _wind(table: Any, source: str, where: str) -> WindSpec:
    w = _section(table, "wind", source, where)
    if "from_deg" not in w:
        raise WorkflowError(f"{source}: {where} needs from_deg (where the wind comes from)")
    return WindSpec(**{k: float(v) for k, v in w.items()})


DEPTH_KEYS = {
    "uniform": ("depth_m",),
    "raster": ("depth_raster", "depth_scale"),
    "increment": ("base_depth_m", "base_raster", "new_snow_m", "new_snow_raster"),
    "gradient": ("depth_m", "reference_elevation_m", "gradient_m_per_100m", "max_depth_m"),
}


def _depth(s: dict[str, Any], base: Path, source: str, where: str) -> DepthSpec:
    given = {k for k in s if any(k in keys for keys in DEPTH_KEYS.values())}
    if "depth_raster" in given:
        kind: DepthKind = "raster"
    elif given & {"base_depth_m", "base_raster", "new_snow_m", "new_snow_raster"}:
        kind = "increment"
        if ("base_depth_m" in s) == ("base_raster" in s) or (
            ("new_snow_m" in s) == ("new_snow_raster" in s)
        ):
            raise WorkflowError(
                f"{source}: {where} needs one of base_depth_m/base_raster and one of "
                "new_snow_m/new_snow_raster"
            )
    elif "gradient_m_per_100m" in given or "reference_elevation_m" in given:
        kind = "gradient"
        if not {"depth_m", "reference_elevation_m", "gradient_m_per_100m"} <= given:
            raise WorkflowError(
                f"{source}: {where} elevation-gradient depth needs depth_m, "
                "reference_elevation_m and gradient_m_per_100m"
            )
    elif "depth_m" in given:
        kind = "uniform"
    else:
        raise WorkflowError(
            f"{source}: {where} has no depth: give depth_m, depth_raster, base_* + new_snow_*, "
            "or depth_m + reference_elevation_m + gradient_m_per_100m"
        )
    extra = sorted(given - set(DEPTH_KEYS[kind]))
    if extra:
        raise WorkflowError(
            f"{source}: {where} mixes depth sources: {', '.join(extra)} "
            f"cannot go with a {kind} depth"
        )
    return DepthSpec(
        kind=kind,
        depth_m=_float(s.get("depth_m")),
        raster=_resolve(base, s.get("depth_raster")),
        scale=float(s.get("depth_scale", 1.0)),
        base_depth_m=_float(s.get("base_depth_m")),
        base_raster=_resolve(base, s.get("base_raster")),
        new_snow_m=_float(s.get("new_snow_m")),
        new_snow_raster=_resolve(base, s.get("new_snow_raster")),
        reference_elevation_m=_float(s.get("reference_elevation_m")),
        gradient_m_per_100m=_float(s.get("gradient_m_per_100m")),
        max_depth_m=_float(s.get("max_depth_m")),
    )


def _float(v: Any) -> float | None:
    return None if v is None else float(v)


def _scenario(
    s: dict[str, Any], base: Path, source: str, where: str, defaults: Workflow
) -> Scenario:
    weak = defaults.weak_layer
    if "weak_layer" in s:
        weak = _weak_layer(s["weak_layer"], source, f"{where}.weak_layer", weak)
    if "tau_star_pa" in s:
        weak = WeakLayerSpec(float(s["tau_star_pa"]), None, weak.temperature)
    return Scenario(
        name=s["name"],
        depth=_depth(s, base, source, where),
        density_kg_m3=float(s.get("density_kg_m3", defaults.density_kg_m3)),
        weak_layer=weak,
        wind=_wind(s["wind"], source, f"{where}.wind") if "wind" in s else None,
    )


def sweep_name(prefix: str, depth_m: float) -> str:
    """Scenario name of a sweep depth: ``hs40`` for 0.40 m, ``hs12.5`` for 0.125 m."""
    cm = round(depth_m * 100.0, 6)
    return f"{prefix}{int(cm)}" if cm == int(cm) else f"{prefix}{cm:g}"


def _scenarios(
    data: Mapping[str, Any], base: Path, source: str, defaults: Workflow
) -> tuple[Scenario, ...]:
    items = data.get("scenario", [])
    if not isinstance(items, list):
        raise WorkflowError(f"{source}: scenarios are given as [[scenario]] tables")
    tables: list[tuple[dict[str, Any], str]] = []
    for i, item in enumerate(items, start=1):
        where = f"[[scenario]] #{i}"
        s = _section(item, "scenario", source, where)
        if "name" not in s:
            raise WorkflowError(f"{source}: {where} has no name")
        tables.append((s, f"scenario {s['name']!r}"))
    if "sweep" in data:
        sw = _section(data["sweep"], "sweep", source)
        if "depth_m" not in sw:
            raise WorkflowError(f"{source}: [sweep] needs depth_m = [...]")
        for d in sw["depth_m"]:
            entry = {"name": sweep_name(sw.get("prefix", "hs"), float(d)), "depth_m": d}
            if "wind" in sw:
                entry["wind"] = sw["wind"]
            tables.append((entry, f"[sweep] depth {d}"))
    if not tables:
        raise WorkflowError(f"{source}: give at least one [[scenario]] or a [sweep]")
    out: list[Scenario] = []
    for s, where in tables:
        name = str(s["name"])
        if any(o.name.casefold() == name.casefold() for o in out):
            raise WorkflowError(
                f"{source}: scenario name {name!r} is used twice (names are "
                "directories: they must differ in more than letter case)"
            )
        if name.casefold() in RESERVED_NAMES or len(name) > 64:
            raise WorkflowError(
                f"{source}: scenario name {name!r} is reserved for the run's own "
                "outputs (or too long); choose another name"
            )
        depth = s.get("depth_m")
        if depth is not None and depth > MAX_PLAUSIBLE_DEPTH_M:
            raise WorkflowError(
                f"{source}: scenario {name!r} depth_m = {depth}; depths are in "
                f"metres (more than {MAX_PLAUSIBLE_DEPTH_M:g} m: centimetres?)"
            )
        out.append(_scenario(s, base, source, where, defaults))
    return tuple(out)


def _compare(data: Any, names: list[str], source: str) -> tuple[tuple[str, str], ...]:
    c = _section(data if data is not None else {}, "compare", source)
    if "pairs" in c and "base" in c:
        raise WorkflowError(f"{source}: [compare] takes base or pairs, not both")
    if "pairs" in c:
        pairs = [(str(a), str(b)) for a, b in c["pairs"]]
    else:
        base_name = c.get("base", names[0])
        pairs = [(base_name, n) for n in names if n != base_name]
    for a, b in pairs:
        for n in (a, b):
            if n not in names:
                raise WorkflowError(
                    f"{source}: [compare] names scenario {n!r}, which does not exist; "
                    f"scenarios: {', '.join(names)}"
                )
        if a == b:
            raise WorkflowError(f"{source}: [compare] pair compares {a!r} with itself")
    return tuple(pairs)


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
    allowed = [k for k in SCHEMA if k not in ("kinetics", "temperature", "wind")]
    if not isinstance(data, Mapping):
        raise WorkflowError(f"{source}: a workflow is a TOML document of tables")
    for key in data:
        if key not in allowed:
            raise _unknown(key, dict.fromkeys(allowed), "the top level", source)
    if "dem" not in data:
        raise WorkflowError(f"{source}: missing [dem] table (path = '...' or synthetic = '...')")
    slab = _section(data.get("slab", {}), "slab", source)
    weak = _weak_layer(data.get("weak_layer", {}), source, "[weak_layer]", WeakLayerSpec())
    conn = _section(data.get("connectivity", {}), "connectivity", source)
    out = _section(data.get("output", {}), "output", source)
    unc = _section(data.get("uncertainty", {}), "uncertainty", source)
    max_prop = conn.get("max_propagation_m")
    defaults = Workflow(
        dem=_dem(data["dem"], base, source),
        scenarios=(),
        output=OutputConfig(
            dir=cast(Path, _resolve(base, out.get("dir", "out"))),
            formats=tuple(dict.fromkeys(out.get("formats", FORMATS))),
            overwrite=bool(out.get("overwrite", False)),
            layers=str(out.get("layers", "standard")),
            geotiff_layers=str(out.get("geotiff_layers", "standard")),
            netcdf_compression=str(out.get("netcdf_compression", "zlib")),
            per_tile=bool(out.get("per_tile", False)),
            memory_gb=None if "memory_gb" not in out else float(out["memory_gb"]),
        ),
        density_kg_m3=float(slab.get("density_kg_m3", 300.0)),
        weak_layer=weak,
        connectivity=ConnectivityParams(
            min_depth_m=float(conn.get("min_depth_m", 0.05)),
            flat_slope_max_deg=float(conn.get("flat_slope_max_deg", 20.0)),
            connectivity=conn.get("connectivity", 8),
            max_propagation_m=None if max_prop is None else float(max_prop),
            trigger_distance=bool(conn.get("trigger_distance", False)),
        ),
        uncertainty={k: float(v) for k, v in unc.items()},
        source=Path(source) if source != "<workflow>" else None,
        raw=dict(data),
    )
    scenarios = _scenarios(data, base, source, defaults)
    pairs = _compare(data.get("compare"), [s.name for s in scenarios], source)
    return replace(defaults, scenarios=scenarios, compare_pairs=pairs)


def _plain(obj: Any) -> Any:
    """Plain JSON-able data of workflow dataclasses (paths as strings)."""
    if hasattr(obj, "__dataclass_fields__"):
        return {k: _plain(v) for k, v in vars(obj).items()}
    if isinstance(obj, tuple | list):
        return [_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    return obj


def resolved_workflow(wf: Workflow) -> dict[str, Any]:
    """The full resolved workflow as plain data (recorded in every output)."""
    resolved: dict[str, Any] = _plain(wf)
    resolved.pop("raw", None)
    return resolved


def scenario_parameters(s: Scenario) -> dict[str, Any]:
    """A scenario's resolved parameters (plain data)."""
    params: dict[str, Any] = _plain(s)
    params["depth_source"] = s.depth.describe()
    return params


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
# Angles in degrees; snow depths are VERTICAL (h_parallel, as lidar and snow models give).

[dem]
path = "../data/tirol_wog_5m.tif"   # any GDAL raster; a list of tiles or a glob ("tiles/*.tif")
# attribution = "DEM: Land Tirol (CC BY 4.0)"   # recorded in every output
# crs = "EPSG:31287"                # only if the file has no CRS (or a wrong one)
# band = 1                          # for multi-band files
# allow_any_elevation = false       # true: skip the -500..9000 m plausibility check
# synthetic = "valley"              # instead of path: plane, cone, bowl, valley, ridge
# size = [200, 300]                 # synthetic grid rows, cols
# cell_size_m = 5.0
# slope_deg = 35.0
# aspect_deg = 0.0

[slab]
density_kg_m3 = 300.0               # slab density rho (paper: 300)

[weak_layer]
tau_star_pa = 480.0                 # critical shear stress tau* (paper calibration: 480 Pa)
# [weak_layer.kinetics]             # ... or tau* = eta0 sqrt(B Sigma*/(4A)) (eq. 11)
# eta0_pa_s = 10.0
# a = 1.0
# b_per_s2 = 1.35e3
# [weak_layer.temperature]          # optional, eq. 5: tau*(T) from tau* at T_ref
# q_ev = 0.5
# t_ref_k = 263.15
# t_k = 258.15                      # uniform, or a lapse rate (tau* becomes a raster):
# t_at_elevation_k = 263.15
# reference_elevation_m = 2000.0
# lapse_k_per_m = -0.0065

[connectivity]
min_depth_m = 0.05                  # continuous weak layer (collapse domain) from this depth
flat_slope_max_deg = 20.0           # flat collapse zones are below this slope
connectivity = 8                    # 8 or 4 neighbours
# max_propagation_m = 500.0         # remote triggering only this far (geodesic, through snow)
# trigger_distance = true           # also write the trigger_distance layer (m)

# [uncertainty]                     # adds trigger_probability = P(tau > tau*)
# density_sd_kg_m3 = 50.0           # normal slab density (truncated at 0)
# tau_star_log_sd = 0.2             # lognormal tau*

[[scenario]]                        # a vertical depth: uniform ...
name = "hs40"
depth_m = 0.40

# [[scenario]]                      # ... a raster (reprojected onto the DEM if needed) ...
# name = "lidar"
# depth_raster = "depth.tif"
# depth_scale = 1.0

# [[scenario]]                      # ... an old snowpack plus new snow ...
# name = "new20"
# base_raster = "depth.tif"         # or base_depth_m = 0.3
# new_snow_m = 0.20                 # or new_snow_raster = "new.tif"

# [[scenario]]                      # ... or a depth that grows with elevation
# name = "elev"
# depth_m = 0.4
# reference_elevation_m = 2000.0
# gradient_m_per_100m = 0.1
# max_depth_m = 1.5
# density_kg_m3 = 250.0             # per-scenario overrides: density_kg_m3, tau_star_pa,
#                                   # [scenario.weak_layer] (as [weak_layer])
# [scenario.wind]                   # wind loading (mass-conserving redistribution)
# from_deg = 315.0                  # where the wind comes FROM, clockwise from north
# dmax_m = 100.0
# sector_deg = 30.0
# step_deg = 5.0
# strength = 1.0                    # scour strength k (dimensionless)

# [sweep]                           # shorthand: scenarios hs20, hs30, ... (uniform depths)
# depth_m = [0.2, 0.3, 0.4, 0.5]

# [compare]                         # change layers (default: every scenario vs the first)
# base = "hs40"                     # or pairs = [["hs40", "new20"]]

[output]
dir = "../out/demo"
formats = ["netcdf", "geotiff", "png", "gpkg", "avaframe"]
# layers = "standard"               # "all": also the weak-layer model layers
# geotiff_layers = "standard"       # "all": a GeoTIFF of every layer (NetCDF has them all)
# per_tile = false                  # tiled DEM: also cut every GeoTIFF back per input tile
# memory_gb = 8.0                   # run chunked (dask) when the in-memory run would need more
# netcdf_compression = "zlib"       # "zstd": 6x faster to write, but GDAL/QGIS without
#                                   # HDF5's zstd plugin cannot read it; "none"
# overwrite = false                 # or hazardmap run --overwrite
"""
