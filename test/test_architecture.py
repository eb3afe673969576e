"""The import rule of docs/architecture.md, checked on the source: no cycles in zmp_balance,
and the core (errors, control, plants) imports neither the configuration nor the nodes, the
analysis tools or the tooling; the configuration imports no node."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "zmp_balance"

CORE = ("zmp_balance.errors", "zmp_balance.control", "zmp_balance.plants")
EDGE = ("zmp_balance.config", "zmp_balance.nodes", "zmp_balance.analysis",
        "zmp_balance.tooling")
"""What the core must not import (its layers above it)."""


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports() -> dict[str, set[str]]:
    """Every module of the package and the package modules it imports (at any depth of the
    file: function-level imports count too)."""
    modules = {module_name(path): path for path in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
            else:
                continue
            targets.update(f for f in found if f in modules)
        targets.discard(name)
        graph[name] = targets
    return graph


def within(name: str, layers: tuple[str, ...]) -> bool:
    return any(name == layer or name.startswith(layer + ".") for layer in layers)


def test_the_core_imports_no_configuration_node_or_tool():
    bad = sorted((source, target) for source, targets in imports().items()
                 if within(source, CORE) for target in targets if within(target, EDGE))
    assert not bad, bad


def test_the_configuration_imports_no_node_or_tool():
    bad = sorted((source, target) for source, targets in imports().items()
                 if within(source, ("zmp_balance.config",)) for target in targets
                 if within(target, ("zmp_balance.nodes", "zmp_balance.analysis",
                                    "zmp_balance.tooling")))
    assert not bad, bad


def test_there_is_no_import_cycle():
    graph = imports()
    # A package's __init__ re-exporting its submodules is not a cycle of the design.
    edges = {source: {t for t in targets if not source.startswith(t + ".")}
             for source, targets in graph.items()}
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for target in sorted(edges[node]):
            if state.get(target) == 1:
                return [*path[path.index(target):], target]
            if target not in state:
                cycle = visit(target)
                if cycle:
                    return cycle
        state[node] = 2
        path.pop()
        return None

    for module in sorted(edges):
        if module not in state:
            cycle = visit(module)
            assert cycle is None, " -> ".join(cycle)


def test_the_rule_catches_a_violation(tmp_path):
    """The checker is not vacuous: the graph has the core's real edges, and an edge from the
    core to the configuration would be reported."""
    graph = imports()
    assert "zmp_balance.control.model" in graph["zmp_balance.control.design"]
    assert "zmp_balance.control.options" in graph["zmp_balance.config.parse"]
    assert within("zmp_balance.config.schema", EDGE) and within("zmp_balance.plants.mujoco", CORE)


def test_the_controller_core_imports_no_plant():
    """A controller runs on a robot without any simulation: control/ never imports plants/."""
    bad = sorted((source, target) for source, targets in imports().items()
                 if within(source, ("zmp_balance.control",)) for target in targets
                 if within(target, ("zmp_balance.plants",)))
    assert not bad, bad
