"""The core package's imports: no cycles among its modules, and no Blender modules anywhere.

Every core module is parsed with ``ast`` (nothing is imported), and every import statement in
it counts, at module level or inside a function: an import moved into a function to dodge a
cycle still closes the cycle here.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[2] / "core"
BLENDER_MODULES = {"bpy", "mathutils", "gpu", "bmesh"}


def core_modules() -> dict[str, ast.Module]:
    """Module name (``core.x``) -> parsed source, for every .py file of core."""
    modules = {}
    for path in sorted(CORE.rglob("*.py")):
        parts = path.relative_to(CORE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    return modules


def is_package(module: str) -> bool:
    """Whether ``core.x.y`` names a package (a folder with __init__.py) rather than a file."""
    return (CORE.parent / Path(*module.split(".")) / "__init__.py").exists()


def imported_names(module: str, tree: ast.Module) -> set[str]:
    """Absolute names of everything ``module`` imports; ``from . import x`` gives ``pkg.x``."""
    package = module if is_package(module) else module.rpartition(".")[0]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                if node.module:
                    base.append(node.module)
                prefix = ".".join(base)
            else:
                prefix = node.module
            names.add(prefix)
            names.update(f"{prefix}.{alias.name}" for alias in node.names)
    return names


def import_graph(modules: dict[str, ast.Module]) -> dict[str, set[str]]:
    """Module -> the core modules it imports (a submodule import also imports its package)."""
    graph = {}
    for name, tree in modules.items():
        targets = set()
        for imported in imported_names(name, tree):
            while imported and imported not in modules:
                imported = imported.rpartition(".")[0]
            if imported and imported != name:
                targets.add(imported)
        graph[name] = targets
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph as a list of modules (first = last), or None."""
    state = {}  # module -> "open" while on the path, "done" once explored
    path = []

    def visit(node):
        state[node] = "open"
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        path.pop()
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def package_is_initialised_first(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph without the edges into ``core`` itself: importing core.x runs core/__init__
    first whatever x imports, so a module naming its package is no cycle."""
    return {name: targets - {"core"} for name, targets in graph.items()}


def test_core_modules_import_each_other_without_a_cycle():
    graph = package_is_initialised_first(import_graph(core_modules()))
    assert len(graph) > 20
    assert graph["core.trace.intersect"] >= {
        "core.trace.grid",
        "core.trace.bundle",
        "core.trace.cubemap",
    }
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle in core: " + " -> ".join(cycle)


@pytest.mark.parametrize(
    "strategy", ["core.trace.grid", "core.trace.brute", "core.trace.bundle", "core.trace.cubemap"]
)
def test_strategies_do_not_import_the_query_module(strategy):
    assert "core.trace.intersect" not in import_graph(core_modules())[strategy]


def test_no_core_module_imports_blender():
    for name, tree in core_modules().items():
        for imported in imported_names(name, tree):
            top = imported.partition(".")[0]
            assert top not in BLENDER_MODULES, f"{name} imports {imported}"


def test_the_cycle_check_sees_imports_inside_functions():
    source = {
        "core.a": "from .b import f\n",
        "core.b": "def f():\n    from .a import g\n    return g\n",
        "core.c": "import numpy\nfrom . import a\n",
    }
    modules = {name: ast.parse(text) for name, text in source.items()}
    graph = import_graph(modules)
    assert graph == {"core.a": {"core.b"}, "core.b": {"core.a"}, "core.c": {"core.a"}}
    assert find_cycle(graph) == ["core.a", "core.b", "core.a"]
    del modules["core.b"]
    assert find_cycle(import_graph(modules)) is None
