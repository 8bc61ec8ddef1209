"""The package's structure: the module-level import graph has no cycles, and the truth side
(plants) and the belief side (observers, controllers, references) do not import each other.

The graph is read from the source with :mod:`ast`, not by importing: an edge is an import
that runs when the module is imported (module level and class bodies, including under
``if``/``try``), not one inside a function (lazy) or under ``if TYPE_CHECKING:``.
``from pkg import name`` is an edge to ``pkg.name`` when that is a module, else to
``pkg``. The implicit import of a module's parent packages is not an edge (it would put
every module on a cycle through ``mjdob/__init__``).
"""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import mjdob

PKG_ROOT = Path(mjdob.__file__).parent
PLANTS = ("mjdob.plants",)
BELIEF = ("mjdob.observers", "mjdob.controllers", "mjdob.references")
#: what the belief side must never import (directly or through the modules it imports)
BELIEF_MUST_NOT_REACH = ("mjdob.plants", "mjdob.scenario", "mujoco", "mjdob.disturbances")
PLANTS_MUST_NOT_IMPORT = ("mjdob.observers", "mjdob.controllers", "mjdob.viz")


# ---- the graph ------------------------------------------------------------------------
def package_modules(root: Path = PKG_ROOT, name: str = "mjdob") -> dict[str, Path]:
    """Dotted module name -> source file, for every .py file of the package."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join([name, *parts])] = path
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _import_time_nodes(body: list[ast.stmt]):
    """Import statements that run at import time: skip functions and TYPE_CHECKING blocks."""
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        elif isinstance(node, ast.If):
            if not _is_type_checking(node.test):
                yield from _import_time_nodes(node.body)
            yield from _import_time_nodes(node.orelse)
        elif isinstance(node, ast.ClassDef):
            yield from _import_time_nodes(node.body)
        else:
            for field in ("body", "orelse", "finalbody", "handlers"):
                yield from _import_time_nodes(getattr(node, field, []))


def _all_import_nodes(body: list[ast.stmt]):
    """Every import statement, lazy ones inside functions included."""
    for node in body:
        yield from (n for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom)))


def imports_of(source: str, module: str, is_package: bool, known: set[str],
               lazy: bool = False) -> set[str]:
    """Modules that ``module`` imports when it is imported (see the module docstring);
    ``lazy=True``: every import anywhere in the module."""
    package = module if is_package else module.rpartition(".")[0]
    out = set()
    nodes = _all_import_nodes if lazy else _import_time_nodes
    for node in nodes(ast.parse(source).body):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
            continue
        base = package.split(".")
        if node.level:
            base = base[: len(base) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
        else:
            target = node.module
        for alias in node.names:
            sub = f"{target}.{alias.name}"
            out.add(sub if sub in known else target)
    return out


def import_graph(lazy: bool = False) -> dict[str, set[str]]:
    mods = package_modules()
    known = set(mods)
    return {m: imports_of(p.read_text(), m, p.name == "__init__.py", known, lazy)
            for m, p in mods.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle ``[a, b, ..., a]`` among the graph's own nodes, or None (iterative DFS)."""
    WHITE, GREY, BLACK = 0, 1, 2
    colour = {n: WHITE for n in graph}
    for start in sorted(graph):
        if colour[start] != WHITE:
            continue
        path, stack = [start], [iter(sorted(graph[start]))]
        colour[start] = GREY
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                colour[path.pop()] = BLACK
                stack.pop()
            elif nxt in colour and colour[nxt] == GREY:
                return path[path.index(nxt):] + [nxt]
            elif nxt in colour and colour[nxt] == WHITE:
                colour[nxt] = GREY
                path.append(nxt)
                stack.append(iter(sorted(graph[nxt])))
    return None


def reach(graph: dict[str, set[str]], start: str) -> set[str]:
    """Everything ``start`` imports, directly or through other package modules."""
    seen, todo = set(), [start]
    while todo:
        for dep in graph.get(todo.pop(), ()):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return seen


def _under(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def violations(graph, sources, forbidden, transitive: bool) -> list[str]:
    """``module -> import`` pairs where a module under ``sources`` reaches ``forbidden``."""
    bad = []
    for mod in sorted(m for m in graph if _under(m, sources)):
        deps = reach(graph, mod) if transitive else graph[mod]
        bad += [f"{mod} -> {d}" for d in sorted(deps) if _under(d, forbidden)]
    return bad


# ---- the checks work ----------------------------------------------------------------------
def test_cycle_finder_finds_a_cycle_and_accepts_a_dag():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"a"}}) == ["a", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c", "numpy"}, "c": set()}) is None


def test_import_parser_sees_import_time_edges_only():
    src = """
from __future__ import annotations
from typing import TYPE_CHECKING
import mujoco
from ..observers import bdo
from .base import Plant
from . import helper
try:
    import scipy.signal
except ImportError:
    pass
if TYPE_CHECKING:
    from ..controllers.base import Controller
else:
    from ..errors import ConfigError
class K:
    from ..viz import view
def lazy():
    from ..controllers import flatness
"""
    known = {"mjdob.observers", "mjdob.observers.bdo", "mjdob.plants.base",
             "mjdob.plants", "mjdob.errors", "mjdob.viz", "mjdob.viz.view"}
    got = imports_of(src, "mjdob.plants.fake", False, known)
    assert got == {"__future__", "typing", "mujoco", "mjdob.observers.bdo",
                   "mjdob.plants.base", "mjdob.plants", "scipy.signal", "mjdob.errors",
                   "mjdob.viz.view"}
    assert "mjdob.controllers.flatness" in imports_of(src, "mjdob.plants.fake", False,
                                                      known | {"mjdob.controllers.flatness"},
                                                      lazy=True)
    graph = {"mjdob.plants.fake": got, "mjdob.observers.bdo": {"mjdob.plants.base"}}
    assert violations(graph, PLANTS, PLANTS_MUST_NOT_IMPORT, False) == [
        "mjdob.plants.fake -> mjdob.observers.bdo", "mjdob.plants.fake -> mjdob.viz.view"]
    assert violations(graph, BELIEF, BELIEF_MUST_NOT_REACH, True) == [
        "mjdob.observers.bdo -> mjdob.plants.base"]


def test_the_graph_covers_the_package():
    graph = import_graph()
    for mod in ("mjdob.signals", "mjdob.registry", "mjdob.plants.amb", "mjdob.observers.spec",
                "mjdob.viz.view", "mjdob.scenarios.catalog"):
        assert mod in graph
    assert "mjdob.signals" in graph["mjdob.plants.ucat"]
    assert "mjdob.observers.spec" in graph["mjdob.scenario"]


# ---- the package ------------------------------------------------------------------------
def test_module_level_imports_have_no_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


#: import cycles that exist only through imports inside functions, each with its reason
#: (none left: issue 24 removed the last ones)
LAZY_CYCLES_ALLOWED: dict[frozenset, str] = {}


def strongly_connected(graph: dict[str, set[str]]) -> list[frozenset]:
    """The graph's cycles as strongly connected components of more than one module (or a
    module importing itself), among the graph's own nodes (Tarjan, iterative)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            node, it = work[-1]
            nxt = next((w for w in it if w in graph), None)
            if nxt is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = set()
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.add(w)
                        if w == node:
                            break
                    if len(comp) > 1 or node in graph[node]:
                        out.append(frozenset(comp))
            elif nxt not in index:
                index[nxt] = low[nxt] = counter[0]
                counter[0] += 1
                stack.append(nxt)
                on.add(nxt)
                work.append((nxt, iter(sorted(graph[nxt]))))
            elif nxt in on:
                low[node] = min(low[node], index[nxt])
    return out


def test_strongly_connected_finds_every_cycle():
    g = {"a": {"b"}, "b": {"a", "c"}, "c": {"d"}, "d": {"c"}, "e": {"e"}, "f": {"a"}}
    assert set(strongly_connected(g)) == {frozenset("ab"), frozenset("cd"), frozenset("e")}
    assert strongly_connected({"a": {"b"}, "b": {"numpy"}}) == []


def test_no_import_cycle_even_counting_imports_inside_functions():
    """A lazy import hides a cycle from the interpreter, not from the reader: the modules
    still depend on each other. Only the named exceptions above may remain."""
    found = set(strongly_connected(import_graph(lazy=True)))
    unexpected = [sorted(c) for c in found if c not in LAZY_CYCLES_ALLOWED]
    assert not unexpected, f"import cycles through lazy imports: {unexpected}"
    gone = [sorted(c) for c in LAZY_CYCLES_ALLOWED if c not in found]
    assert not gone, f"allowed cycles that no longer exist (remove them): {gone}"


def test_plant_modules_import_no_observer_controller_or_viz_module():
    assert violations(import_graph(), PLANTS, PLANTS_MUST_NOT_IMPORT, transitive=False) == []


def test_belief_side_reaches_no_plant_scenario_mujoco_or_disturbance_module():
    # transitive: not even through a module in between (e.g. the registry)
    assert violations(import_graph(), BELIEF, BELIEF_MUST_NOT_REACH, transitive=True) == []


def _compared_strings(source: str) -> set[str]:
    """String constants a module compares something with (``x == "ucat"``, ``in (...)``)."""
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            for side in (node.left, *node.comparators):
                for c in ast.walk(side):
                    if isinstance(c, ast.Constant) and isinstance(c.value, str):
                        out.add(c.value)
    return out


def test_compared_strings_finds_name_checks():
    assert _compared_strings("if plant == 'ucat' or k in ('amb', 'x'): pass") == \
        {"ucat", "amb", "x"}


def test_no_shared_module_branches_on_a_plant_name():
    """Per-plant behaviour goes through PlantKind hooks, so adding a plant touches only its
    own modules: nothing else compares with a plant's name (identify.py is U-CAT's
    identification, a feature of that plant alone)."""
    from mjdob.registry import PLANTS
    plants = {k for k, v in PLANTS.items() if v.plant.__module__.startswith("mjdob.")}
    bad = []
    for mod, path in package_modules().items():
        own = {p for p in plants if mod.endswith(("." + p, "_" + p))}
        if mod == "mjdob.identify":
            own.add("ucat")
        names = _compared_strings(path.read_text()) & (plants - own)
        bad += [f"{mod} compares with {name!r}" for name in sorted(names)]
    assert not bad


def test_registry_is_a_leaf_even_counting_lazy_imports():
    """Every component registers into the registry, so it must import none of them, not even
    inside a function (it used to import the observers and scenarios to fill itself)."""
    graph = import_graph(lazy=True)
    assert {d for d in graph["mjdob.registry"] if _under(d, ("mjdob",))} <= \
        {"mjdob.errors", "mjdob.validation"}


@pytest.mark.parametrize("statement, heavy", [
    ("import mjdob", ("scipy.signal", "scipy.linalg", "matplotlib", "meshcat", "mujoco")),
    ("import mjdob; mjdob.get_scenario('ucat-paper')",
     ("scipy.signal", "matplotlib", "meshcat", "mujoco", "mjdob.viz")),
])
def test_import_does_not_load_heavy_modules(statement, heavy):
    """``import mjdob`` (and loading a scenario, which imports every plant module) stays
    light: scipy.signal, matplotlib, meshcat, mujoco and the viz package load when used."""
    code = f"{statement}; import sys; print(' '.join(sys.modules))"
    loaded = set(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                check=True).stdout.split())
    assert not [m for m in loaded if _under(m, heavy)]
