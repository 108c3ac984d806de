"""The house rules of docs/architecture.md, checked on the source (ast, no imports).

- imports point downward only (kernels ← fields ← synthetic ← io ← workflow ← mapping/statistics/
  reports ← outputs ← pipeline ← cli), including imports inside functions;
- no import cycle between modules, including imports inside functions;
- no function longer than 60 lines, no module longer than 500 lines.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hazardmap"

#: Floor of each part of the package: a module may import only from its own part or from
#: parts on a lower floor.
FLOORS: dict[str, int] = {
    "hazardmap": 0,  # the package face (__init__): lazy exports only, checked separately
    "hazardmap.constants": 0,
    "hazardmap.exceptions": 0,
    "hazardmap.version": 0,
    "hazardmap.progress": 0,
    "hazardmap.kernels": 1,
    "hazardmap.fields": 2,
    "hazardmap.synthetic": 3,
    "hazardmap.io": 4,
    "hazardmap.workflow": 5,
    "hazardmap.mapping": 6,
    "hazardmap.statistics": 6,
    "hazardmap.reports": 6,
    "hazardmap.outputs": 7,
    "hazardmap.results": 7,
    "hazardmap.stream_run": 7,  # issue 13: the streamed in-memory run (imports mapping, outputs)
    "hazardmap.run_memory": 7,  # issue 13, session 4: memory estimate, in memory or chunked
    "hazardmap.series_run": 7,  # issue 17: a time series as a scenario set (imports mapping)
    "hazardmap.pipeline": 8,
    "hazardmap.cli": 9,
}

MAX_FUNCTION_LINES = 60
MAX_MODULE_LINES = 500


def _modules() -> Iterator[tuple[str, Path]]:
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts.pop()
        yield ".".join(parts), path


def _part(module: str) -> str:
    """The FLOORS key a module belongs to (longest matching prefix)."""
    best = ""
    for key in FLOORS:
        inside = module == key or (key != "hazardmap" and module.startswith(key + "."))
        if inside and len(key) > len(best):
            best = key
    return best


def _imports(module: str, path: Path) -> set[str]:
    """hazardmap modules imported anywhere in the file (top level and inside functions)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("hazardmap"))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = module.split(".") if is_pkg else module.split(".")[:-1]
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join([*pkg, base] if base else pkg)
            if base.startswith("hazardmap"):
                found.add(base)
                found.update(f"{base}.{a.name}" for a in node.names)
    return found


def _graph() -> dict[str, set[str]]:
    modules = dict(_modules())
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        graph[name] = {m for m in _imports(name, path) if m in modules and m != name}
    # The package face only imports lazily (module __getattr__) what it exports; every
    # module may take ``__version__`` from it.
    graph["hazardmap"] = set()
    return graph


def test_imports_point_downward() -> None:
    upward = []
    for name, deps in _graph().items():
        if name == "hazardmap" or not _part(name):
            continue  # unfloored modules are reported by test_every_module_has_a_floor
        floor = FLOORS[_part(name)]
        for dep in deps:
            if _part(dep) and _part(dep) != _part(name) and FLOORS[_part(dep)] >= floor:
                upward.append(f"{name} (floor {floor}) imports {dep} (floor {FLOORS[_part(dep)]})")
    assert not upward, "\n".join(sorted(upward))


def test_no_import_cycles() -> None:
    graph = _graph()
    # a package's __init__ re-exporting its own modules is not a cycle of code
    for name in graph:
        graph[name] = {d for d in graph[name] if not name.startswith(d + ".")}
    cycles: list[list[str]] = []
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                cycles.append([*stack[stack.index(dep) :], dep])
            elif dep not in state:
                visit(dep, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_every_module_has_a_floor() -> None:
    missing = [name for name, _ in _modules() if not _part(name)]
    assert not missing, f"add these modules to FLOORS (docs/architecture.md): {missing}"


def test_package_face_is_light() -> None:
    """``import hazardmap`` (and so ``hazardmap --help``) imports no module of the package at
    import time: the public API is exported lazily."""
    tree = ast.parse((PACKAGE / "__init__.py").read_text(encoding="utf-8"))
    top = [
        n
        for n in tree.body
        if isinstance(n, ast.ImportFrom) and (n.module or "").startswith("hazardmap")
    ]
    assert not top


@pytest.mark.parametrize("name,path", list(_modules()), ids=lambda v: str(v))
def test_size_limits(name: str, path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_MODULE_LINES, f"{name}: over {MAX_MODULE_LINES} lines"
    long = [
        f"{node.name} ({node.end_lineno - node.lineno + 1} lines)"
        for node in ast.walk(ast.parse(text))
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
        and node.end_lineno is not None
        and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES
    ]
    assert not long, f"{name}: functions over {MAX_FUNCTION_LINES} lines: {long}"
