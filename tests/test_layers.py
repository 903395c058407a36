"""The package's house: stages import only from their own stage or below, and no module imports itself round.

The layers, bottom to top, are those of the README ("What is here"): the root utilities, ``lie``,
``data``, ``phase``, ``models``, ``systems``, ``sources``, ``optimize``, ``viz``, ``coverage`` and
``geometry``, ``experiments``, ``cli``. Every ``import`` statement counts, also one inside a
function (it is an arrow of the import graph all the same). The registry's lazy
``"module:attribute"`` strings are how a lower stage names a higher one's objects.
"""

import ast
import functools
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "geogait"

#: Stage -> layer (higher imports lower). Root modules are stage "".
LAYERS = {"": 0, "lie": 1, "data": 2, "phase": 3, "models": 4, "systems": 5, "sources": 6, "optimize": 7,
          "viz": 8, "coverage": 9, "geometry": 9, "experiments": 10, "cli": 11}
#: Root modules that belong to a higher stage than the root utilities.
ROOT_MODULES_ABOVE = {"geogait.__main__": "cli"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """Every geogait module ``path`` imports (absolute names; relative imports resolved)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    return _imports_of(path.read_text(encoding="utf-8"), package)


def _imports_of(text: str, package: str) -> set[str]:
    """The geogait names the source ``text`` of a module of ``package`` imports, at any depth."""
    found = set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "geogait":  # from geogait import x: x may be a module
                found.update(f"geogait.{a.name}" for a in node.names)
            elif target.startswith("geogait."):
                found.add(target)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("geogait"))
    return found


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(target: str, modules) -> str | None:
    """The module a dotted import names (``geogait.a.b.name`` -> ``geogait.a.b`` when name is not a module)."""
    while target and target not in modules:
        target = target.rpartition(".")[0]
    return target or None


def _stage(module: str) -> str:
    if module in ROOT_MODULES_ABOVE:
        return ROOT_MODULES_ABOVE[module]
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in LAYERS) else ""


@functools.lru_cache(maxsize=1)
def _graph():
    modules = _modules()
    return modules, {m: {t for t in (_resolve(x, modules) for x in _imports(p)) if t and t != m}
                     for m, p in modules.items()}


@pytest.mark.slow
def test_every_stage_of_the_package_has_a_layer():
    modules, _ = _graph()
    stages = {_stage(m) for m in modules}
    assert stages <= set(LAYERS), sorted(stages - set(LAYERS))


def test_no_module_imports_from_a_higher_stage():
    _, graph = _graph()
    upward = [f"{a} -> {b}" for a, targets in graph.items() for b in targets
              if LAYERS[_stage(b)] > LAYERS[_stage(a)]]
    assert not upward, "imports that run back up:\n" + "\n".join(sorted(upward))


def test_the_import_graph_has_no_circles():
    _, graph = _graph()
    # Tarjan's strongly connected components; a component of more than one module is a circle
    index, low, stack, on_stack, circles, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    import sys

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10_000))
    try:
        for v in graph:
            if v not in index:
                visit(v)
    finally:
        sys.setrecursionlimit(limit)
    assert not circles, "import circles:\n" + "\n".join(" <-> ".join(c) for c in circles)


@pytest.mark.parametrize("source, expected", [
    ("from geogait.data.trajectory import Trajectory\n", {"geogait.data.trajectory"}),
    ("def f():\n    from geogait.optimize import optimizer\n", {"geogait.optimize"}),
    ("import geogait.lie.se2 as s\n", {"geogait.lie.se2"}),
    ("from .trajectory import Trajectory\n", {"geogait.data.trajectory"}),
    ("from ..lie import se2\n", {"geogait.lie"}),
    ("from geogait import registry\nimport numpy\n", {"geogait.registry"}),
])
def test_the_import_reader_sees_function_level_relative_and_aliased_imports(source, expected):
    assert _imports_of(source, "geogait.data") == expected


def test_the_stages_and_an_upward_arrow_are_judged_as_the_readme_says():
    assert _stage("geogait.data.trajectory") == "data" and _stage("geogait.errors") == ""
    assert _stage("geogait.sources.hardware.limits") == "sources" and _stage("geogait.__main__") == "cli"
    assert LAYERS[_stage("geogait.optimize.optimizer")] > LAYERS[_stage("geogait.data.recording")]
    assert LAYERS[_stage("geogait.coverage.cost")] == LAYERS[_stage("geogait.geometry.frames")]
