"""TOML -> workflow objects: :func:`load_workflow`, :func:`parse_workflow`, sweeps, pairs.

Unknown keys are an error that names the key (with a "did you mean" hint), values are
checked against :data:`~hazardmap.workflow.schema.SCHEMA`, and paths are resolved relative
to the workflow file (``~`` is expanded, and the log says so). Defaults are not written
here: a dataclass is built from the keys given and supplies the rest. Nothing in a workflow
is ever executed.
"""

from __future__ import annotations

import difflib
import logging
import os
import tomllib
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from hazardmap.exceptions import WorkflowError
from hazardmap.fields.hazard import ConnectivityParams
from hazardmap.fields.runout import RunoutParams  # issue 16
from hazardmap.io.avaframe_options import AvaframeOptions  # issue 14: [output.avaframe]
from hazardmap.io.small_file import (
    MAX_WORKFLOW_BYTES,
    FileTooLargeError,
    NotRegularFileError,
    read_small_file,
)
from hazardmap.synthetic import check_size
from hazardmap.workflow.extent import build_extent, build_terrain
from hazardmap.workflow.model import (
    DEFAULT_OUTPUT_DIR,
    DemConfig,
    DepthKind,
    DepthSpec,
    ExtentConfig,
    Kinetics,
    OutputConfig,
    Scenario,
    SlabSpec,
    TemperatureSpec,
    TerrainConfig,
    WeakLayerSpec,
    WindSpec,
    Workflow,
)
from hazardmap.workflow.schema import (
    MAX_PLAUSIBLE_DEPTH_M,
    NUM,
    RESERVED_NAMES,
    SCHEMA,
    TOP_LEVEL,
    Key,
)
from hazardmap.workflow.series import with_series

log = logging.getLogger(__name__)
GLOB_CHARS = frozenset("*?[")


def _unknown(key: str, allowed: Mapping[str, Any], where: str, source: str) -> WorkflowError:
    hint = difflib.get_close_matches(str(key), [str(k) for k in allowed], n=1)
    did = f" (did you mean {hint[0]!r}?)" if hint else ""
    return WorkflowError(
        f"{source}: unknown key {key!r} in {where}{did}; allowed keys: {', '.join(allowed)}"
    )


def _bad(spec: Key, value: object) -> bool:
    if not isinstance(value, spec.types) or (isinstance(value, bool) and bool not in spec.types):
        return True
    try:
        return spec.check is not None and not spec.check(value)
    except TypeError:  # e.g. a list check meeting a list of tables
        return True


def _section(table: object, name: str, source: str, where: str | None = None) -> dict[str, Any]:
    """Validate one table against :data:`SCHEMA`; numbers come back as float."""
    where = where or f"[{name}]"
    if not isinstance(table, dict):
        raise WorkflowError(f"{source}: {where} must be a table, got {type(table).__name__}")
    schema = SCHEMA[name]
    out: dict[str, Any] = {}
    for key, value in table.items():
        if key not in schema:
            raise _unknown(key, schema, where, source)
        spec = schema[key]
        if _bad(spec, value):
            raise WorkflowError(f"{source}: {where} {key} = {value!r}; expected {spec.expect}")
        out[key] = float(value) if spec.types == NUM else value
    return out


def expand_user(value: str, where: str, source: str) -> str:
    """``value`` with a leading ``~`` expanded to the home directory (logged)."""
    if not value.startswith("~"):
        return value
    expanded = os.path.expanduser(value)
    if expanded.startswith("~"):
        raise WorkflowError(
            f"{source}: {where} {value!r}: cannot expand {value.split('/')[0]!r} (no such "
            "user); give the full path"
        )
    log.info("%s: %s %r: expanded ~ to %s", source, where, value, expanded)
    return expanded


def _resolve(base: Path, value: str | None, where: str, source: str) -> Path | None:
    if value is None:
        return None
    return (base / expand_user(value, where, source)).resolve()


def check_glob(pattern: str, base: Path, source: str) -> None:
    """Refuse a ``[dem] path`` glob that would walk the whole file system or home.

    The fixed prefix of the pattern (the directory before the first ``*?[``) may not be
    ``/``; a recursive ``**`` may not start at the home directory or above it.
    """
    cut = min(pattern.index(c) for c in GLOB_CHARS if c in pattern)
    fixed = Path(os.path.abspath(base / os.path.dirname(pattern[:cut] + "x")))
    home = Path.home().resolve()
    too_wide = fixed == Path(fixed.anchor) or ("**" in pattern and fixed in (home, *home.parents))
    if too_wide:
        raise WorkflowError(
            f"{source}: [dem] path {pattern!r} would search all of {fixed}; give the "
            "directory of the tiles, e.g. '/data/tiles/*.tif' or 'tiles/**/*.tif'"
        )


def _tiles(path: str | list[str], base: Path, source: str) -> tuple[Path, ...]:
    from hazardmap.io.tiles import expand_tiles

    patterns = [path] if isinstance(path, str) else path
    patterns = [expand_user(p, "[dem] path", source) for p in patterns]
    for p in patterns:
        if GLOB_CHARS.intersection(p):
            check_glob(p, base, source)
    return tuple(expand_tiles(patterns if isinstance(path, list) else patterns[0], base))


def _size(value: int | list[Any], source: str) -> tuple[int, int]:
    sides = [value, value] if isinstance(value, int) else value
    problem = check_size(sides) if len(sides) == 2 else "expected n or [rows, cols]"
    if problem:
        raise WorkflowError(f"{source}: [dem] size = {value!r}: {problem}")
    return int(sides[0]), int(sides[1])


def _dem(table: object, base: Path, source: str) -> DemConfig:
    d = _section(table, "dem", source)
    if ("path" in d) == ("synthetic" in d):
        raise WorkflowError(
            f"{source}: [dem] needs exactly one of path = '...' or synthetic = '...'"
        )
    path = d.pop("path", None)
    if "size" in d:
        d["size"] = _size(d["size"], source)
    if isinstance(path, list) or (isinstance(path, str) and GLOB_CHARS.intersection(path)):
        d["tiles"] = _tiles(path, base, source)
    else:
        d["path"] = _resolve(base, path, "[dem] path", source)
    return DemConfig(**d)


def _weak_layer(
    table: object, source: str, where: str, default: WeakLayerSpec, base: Path | None = None
) -> WeakLayerSpec:
    w = _section(table, "weak_layer", source, where)
    if "kinetics" in w and "tau_star_pa" in w:
        raise WorkflowError(
            f"{source}: {where} gives both tau_star_pa and kinetics; give one (τ* directly, or "
            "from the model's kinetic constants)"
        )
    kinetics = None if "tau_star_pa" in w else default.kinetics
    if "kinetics" in w:
        k = _section(w["kinetics"], "kinetics", source, f"{where}.kinetics")
        missing = [key for key in SCHEMA["kinetics"] if key not in k]
        if missing:
            raise WorkflowError(f"{source}: {where}.kinetics needs {', '.join(missing)}")
        kinetics = Kinetics(**k)
    temperature = default.temperature
    if "temperature" in w:
        temperature = _temperature(w["temperature"], source, f"{where}.temperature")
    extent = default.extent  # issue 15: a scenario's extent replaces the workflow's
    if "extent" in w:
        extent = _extent(w["extent"], base or Path.cwd(), source, f"{where}.extent")
    return WeakLayerSpec(w.get("tau_star_pa", default.tau_star_pa), kinetics, temperature, extent)


def _extent(table: object, base: Path, source: str, where: str) -> ExtentConfig:
    """issue 15: ``[weak_layer.extent]`` (see :mod:`hazardmap.workflow.extent`)."""
    values = _section(table, "extent", source, where)
    return build_extent(values, lambda v, w: _resolve(base, v, w, source), source, where)


def _terrain(table: object, base: Path, source: str) -> TerrainConfig:
    """issue 15: ``[terrain]`` and ``[terrain.roughness]``."""
    t = _section(table, "terrain", source)
    rough = None
    if "roughness" in t:
        rough = _section(t["roughness"], "roughness", source, "[terrain.roughness]")
    return build_terrain(t, rough, lambda v, w: _resolve(base, v, w, source))


def _temperature(table: object, source: str, where: str) -> TemperatureSpec:
    t = _section(table, "temperature", source, where)
    lapse_keys = ("t_at_elevation_k", "reference_elevation_m", "lapse_k_per_m")
    has_lapse = [k in t for k in lapse_keys]
    if "q_ev" not in t or "t_ref_k" not in t:
        raise WorkflowError(f"{source}: {where} needs q_ev and t_ref_k")
    if ("t_k" in t) == any(has_lapse) or (any(has_lapse) and not all(has_lapse)):
        raise WorkflowError(
            f"{source}: {where} needs either t_k (uniform) or all of {', '.join(lapse_keys)}"
        )
    return TemperatureSpec(**t)


def _wind(table: object, source: str, where: str) -> WindSpec:
    w = _section(table, "wind", source, where)
    if "from_deg" not in w:
        raise WorkflowError(f"{source}: {where} needs from_deg (where the wind comes from)")
    wind = WindSpec(**w)
    if wind.step_deg > wind.sector_deg:
        raise WorkflowError(
            f"{source}: {where} step_deg = {wind.step_deg:g} is wider than sector_deg = "
            f"{wind.sector_deg:g}; give a step in [0.1, sector_deg] degrees"
        )
    return wind


DEPTH_KEYS: dict[DepthKind, tuple[str, ...]] = {
    "uniform": ("depth_m",),
    "raster": ("depth_raster", "depth_scale"),
    "increment": ("base_depth_m", "base_raster", "new_snow_m", "new_snow_raster"),
    "gradient": ("depth_m", "reference_elevation_m", "gradient_m_per_100m", "max_depth_m"),
}
INCREMENT_KEYS = frozenset(DEPTH_KEYS["increment"])
NO_DEPTH = (
    "has no depth: give depth_m, depth_raster, base_* + new_snow_*, "
    "or depth_m + reference_elevation_m + gradient_m_per_100m"
)


def _depth_kind(s: Mapping[str, Any], given: set[str], source: str, where: str) -> DepthKind:
    if "depth_raster" in given:
        return "raster"
    if given & INCREMENT_KEYS:
        if ("base_depth_m" in s) == ("base_raster" in s) or (
            ("new_snow_m" in s) == ("new_snow_raster" in s)
        ):
            raise WorkflowError(
                f"{source}: {where} needs one of base_depth_m/base_raster and one of "
                "new_snow_m/new_snow_raster"
            )
        return "increment"
    if "gradient_m_per_100m" in given or "reference_elevation_m" in given:
        if not {"depth_m", "reference_elevation_m", "gradient_m_per_100m"} <= given:
            raise WorkflowError(
                f"{source}: {where} elevation-gradient depth needs depth_m, "
                "reference_elevation_m and gradient_m_per_100m"
            )
        return "gradient"
    if "depth_m" in given:
        return "uniform"
    raise WorkflowError(f"{source}: {where} {NO_DEPTH}")


def _depth(s: Mapping[str, Any], base: Path, source: str, where: str) -> DepthSpec:
    given = {k for k in s if any(k in keys for keys in DEPTH_KEYS.values())}
    kind = _depth_kind(s, given, source, where)
    extra = sorted(given - set(DEPTH_KEYS[kind]))
    if extra:
        raise WorkflowError(
            f"{source}: {where} mixes depth sources: {', '.join(extra)} "
            f"cannot go with a {kind} depth"
        )
    fields: dict[str, Any] = {k: s[k] for k in given if not k.endswith("raster")}
    fields.update({k: _resolve(base, s[k], f"{where} {k}", source) for k in given - set(fields)})
    if "depth_raster" in fields:
        fields["raster"] = fields.pop("depth_raster")
    if "depth_scale" in fields:
        fields["scale"] = fields.pop("depth_scale")
    return with_series(DepthSpec(kind=kind, **fields), s, source, where)  # issue 17


def _scenario(
    s: dict[str, Any], base: Path, source: str, where: str, defaults: Workflow
) -> Scenario:
    weak = defaults.weak_layer
    if "weak_layer" in s:
        weak = _weak_layer(s["weak_layer"], source, f"{where}.weak_layer", weak, base)
    if "tau_star_pa" in s:
        weak = WeakLayerSpec(float(s["tau_star_pa"]), None, weak.temperature, weak.extent)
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


def _sweep(table: object, source: str) -> list[tuple[dict[str, Any], str]]:
    sw = _section(table, "sweep", source)
    if "depth_m" not in sw:
        raise WorkflowError(f"{source}: [sweep] needs depth_m = [...]")
    tables = []
    for d in sw["depth_m"]:
        entry = {"name": sweep_name(sw.get("prefix", "hs"), float(d)), "depth_m": float(d)}
        if "wind" in sw:
            entry["wind"] = sw["wind"]
        tables.append((entry, f"[sweep] depth {d}"))
    return tables


def _scenario_tables(data: Mapping[str, Any], source: str) -> list[tuple[dict[str, Any], str]]:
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
        tables += _sweep(data["sweep"], source)
    if not tables:
        raise WorkflowError(f"{source}: give at least one [[scenario]] or a [sweep]")
    return tables


def check_name(name: str, taken: list[str], source: str) -> None:
    """Refuse a scenario name used twice (ignoring case) or reserved for an output."""
    if any(o.casefold() == name.casefold() for o in taken):
        raise WorkflowError(
            f"{source}: scenario name {name!r} is used twice (names are "
            "directories: they must differ in more than letter case)"
        )
    if name.casefold() in RESERVED_NAMES or len(name) > 64:
        raise WorkflowError(
            f"{source}: scenario name {name!r} is reserved for the run's own "
            f"outputs (or too long); choose another name (reserved: "
            f"{', '.join(sorted(RESERVED_NAMES))})"
        )


def _scenarios(
    data: Mapping[str, Any], base: Path, source: str, defaults: Workflow
) -> tuple[Scenario, ...]:
    out: list[Scenario] = []
    for s, where in _scenario_tables(data, source):
        name = str(s["name"])
        check_name(name, [o.name for o in out], source)
        depth = s.get("depth_m")
        if depth is not None and depth > MAX_PLAUSIBLE_DEPTH_M:
            raise WorkflowError(
                f"{source}: scenario {name!r} depth_m = {depth:g}; depths are in "
                f"metres (more than {MAX_PLAUSIBLE_DEPTH_M:g} m: centimetres?)"
            )
        out.append(_scenario(s, base, source, where, defaults))
    return tuple(out)


def _compare(data: object, names: list[str], source: str) -> tuple[tuple[str, str], ...]:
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


def _output(table: object, base: Path, source: str) -> OutputConfig:
    out = _section(table, "output", source)
    out["dir"] = _resolve(base, out.get("dir", DEFAULT_OUTPUT_DIR), "[output] dir", source)
    if "formats" in out:
        out["formats"] = tuple(dict.fromkeys(out["formats"]))
    if "avaframe" in out:  # issue 14: [output.avaframe]
        ava = _section(out["avaframe"], "output.avaframe", source)
        out["avaframe"] = AvaframeOptions(**ava)
    return OutputConfig(**out)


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
    if not isinstance(data, Mapping):
        raise WorkflowError(f"{source}: a workflow is a TOML document of tables")
    for key in data:
        if key not in TOP_LEVEL:
            raise _unknown(key, dict.fromkeys(TOP_LEVEL), "the top level", source)
    if "dem" not in data:
        raise WorkflowError(f"{source}: missing [dem] table (path = '...' or synthetic = '...')")
    slab = SlabSpec(**_section(data.get("slab", {}), "slab", source))
    defaults = Workflow(
        dem=_dem(data["dem"], base, source),
        scenarios=(),
        output=_output(data.get("output", {}), base, source),
        density_kg_m3=slab.density_kg_m3,
        weak_layer=_weak_layer(
            data.get("weak_layer", {}), source, "[weak_layer]", WeakLayerSpec(), base
        ),
        connectivity=ConnectivityParams(
            **_section(data.get("connectivity", {}), "connectivity", source)
        ),
        uncertainty=_section(data.get("uncertainty", {}), "uncertainty", source),
        source=Path(source) if source != "<workflow>" else None,
        raw=dict(data),
        terrain=_terrain(data.get("terrain", {}), base, source),  # issue 15
    )
    scenarios = _scenarios(data, base, source, defaults)
    pairs = _compare(data.get("compare"), [s.name for s in scenarios], source)
    if "runout" in data:  # issue 16: [runout] present = runout on
        defaults = replace(
            defaults, runout=RunoutParams(**_section(data["runout"], "runout", source))
        )
    return replace(defaults, scenarios=scenarios, compare_pairs=pairs)


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        text = read_small_file(path, MAX_WORKFLOW_BYTES).decode("utf-8")
    except FileNotFoundError as exc:
        raise WorkflowError(f"workflow {path}: file not found") from exc
    except NotRegularFileError as exc:
        raise WorkflowError(f"workflow {path}: {exc}; name a .toml workflow file") from exc
    except FileTooLargeError as exc:
        raise WorkflowError(
            f"workflow {path}: larger than {MAX_WORKFLOW_BYTES // 1024} KiB, far more than a "
            "workflow needs (a few kB); is it the workflow file? Time series and depth grids "
            "go in their own files (depth_raster)"
        ) from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise WorkflowError(f"workflow {path}: cannot read it ({exc})") from exc
    if text.startswith("\ufeff"):
        raise WorkflowError(
            f"workflow {path}: starts with a UTF-8 byte-order mark (BOM); save it as UTF-8 "
            "without BOM"
        )
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise WorkflowError(f"workflow {path}: not valid TOML ({exc}); fix the syntax") from exc
    except RecursionError as exc:
        raise WorkflowError(
            f"workflow {path}: nested too deeply to read (arrays or tables inside each other "
            "thousands of levels deep); a workflow needs at most a few levels"
        ) from exc


def load_workflow(path: Path | str) -> Workflow:
    """Read and validate a TOML workflow file; paths inside are relative to it."""
    path = Path(path)
    return parse_workflow(_read_toml(path), str(path), path.resolve().parent)
