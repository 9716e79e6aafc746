"""The module graph of src/stlcontrol: no import cycles, and the layers point one way.

Static: each module's imports are read with :mod:`ast`, function-level (lazy) imports
included, since a lazy import is still a dependency (it only hides a cycle from the
interpreter). Layers, lowest first::

    errors, interrupt, small leaf helpers  ->  stl  ->  dynamics  ->  control  ->  sim
        ->  report  ->  scenario, runner  ->  sweeps  ->  cli, the package itself

A module may import its own layer and lower layers, never a higher one. A new top-level
module or subpackage must be given a layer here (the test says so).
"""

from __future__ import annotations

import ast
import functools
from collections.abc import Mapping, Set
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "stlcontrol"

#: Layer of each top-level part of the package (module or subpackage).
LAYERS = {
    # leaves: import nothing of the package but errors (jsonsafe, outputs and traceio are
    # added by other branches of this session)
    "errors": 0, "interrupt": 0, "stats": 0, "jsonsafe": 0, "outputs": 0, "traceio": 0,
    "stl": 1,
    "monitor": 2,  # online monitoring: stl only
    "dynamics": 2,
    "control": 3,
    "sim": 4,
    "report": 5,
    "scenario": 6, "runner": 6,
    # teams (issue 18): reads scenario files (scenario.read_scenario_table) and draws with
    # matplotlib; only the CLI imports it
    "team": 6,
    "sweeps": 7, "scenario_schema": 7, "problems": 7,
    "cli": 8, "cli_sweep": 8, "cli_monitor": 8, "cli_team": 8,
    "": 8,  # "" is stlcontrol/__init__.py, the public facade
}
LAYER_NAMES = ("errors/interrupt/leaves < stl < dynamics < control < sim < report"
               " < scenario/runner < sweeps < cli")


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted((SRC / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _resolve(module: str, is_package: bool, node: ast.ImportFrom | ast.Import) -> list[str]:
    """Absolute names of the stlcontrol modules an import statement depends on."""
    targets: list[str] = []
    if isinstance(node, ast.Import):
        targets = [a.name for a in node.names]
    else:
        if node.level:
            base = module.split(".")
            if not is_package:
                base = base[:-1]
            base = base[: len(base) - (node.level - 1)]
            prefix = ".".join(base + ([node.module] if node.module else []))
        else:
            prefix = node.module or ""
        # `from pkg import name`: name may be a submodule, else it is an attribute of pkg.
        for a in node.names:
            sub = f"{prefix}.{a.name}"
            targets.append(sub if sub in MODULES else prefix)
    out = []
    for t in targets:
        if t != PACKAGE and not t.startswith(PACKAGE + "."):
            continue
        while t not in MODULES:  # `import stlcontrol.stl.ast.Formula`-like names
            t = t.rsplit(".", 1)[0]
        out.append(t)
    return out


@functools.cache
def import_graph() -> dict[str, frozenset[str]]:
    graph: dict[str, frozenset[str]] = {}
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        deps: set[str] = set()
        for node in ast.walk(tree):  # every level: module, class and function bodies
            if isinstance(node, ast.Import | ast.ImportFrom):
                deps.update(_resolve(name, path.name == "__init__.py", node))
        deps.discard(name)
        graph[name] = frozenset(deps)
    return graph


def _cycles(graph: Mapping[str, Set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _layer(module: str) -> int:
    part = module.split(".")[1] if "." in module else ""
    assert part in LAYERS, f"{module}: no layer assigned in tests/test_imports.py"
    return LAYERS[part]


def test_the_graph_sees_lazy_imports():
    # The reader must find imports inside functions, or it would miss the cycles they hide.
    graph = import_graph()
    assert "stlcontrol.sim.simulate" in graph["stlcontrol"]  # stlcontrol.simulate imports lazily
    assert "stlcontrol.stl.ast" in graph["stlcontrol.stl.printer"]


def test_no_import_cycles():
    cycles = _cycles(import_graph())
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


#: Upward edges that are allowed, each with its reason. Keep this list short.
ALLOWED_UPWARD = {
    # The convenience ``result.plot(kind)`` (python-control style) draws with the report
    # layer, imported inside the method at call time; report never imports sim, so this is
    # not a cycle (test_no_import_cycles checks that).
    ("stlcontrol.sim.result", "stlcontrol.report.plots"),
    # ``result.animate()`` likewise (stlcontrol.report.animate)
    ("stlcontrol.sim.result", "stlcontrol.report.animate"),
}


def test_layers_point_one_way():
    graph = import_graph()
    bad = sorted(
        f"{m} imports {d}"
        for m, deps in graph.items()
        for d in deps
        if _layer(d) > _layer(m) and (m, d) not in ALLOWED_UPWARD
    )
    assert not bad, f"imports against the layer order ({LAYER_NAMES}):\n  " + "\n  ".join(bad)


@pytest.mark.parametrize("edges, expected", [
    ({"a": {"b"}, "b": {"a"}, "c": set()}, [["a", "b"]]),
    ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}, [["a", "b", "c"]]),
])
def test_cycle_finder(edges, expected):
    assert _cycles(edges) == expected
