"""The package's import graph: no cycles, and no module importing a layer above it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "bonus_her"
# Lower layers first; a module may import its own layer and those below it.
LAYERS = (
    {"errors", "atomic", "frames", "yamlfile"},
    {"cells", "tasks", "reward", "her", "episodes", "normalizer", "networks", "tensorfile", "run_files"},
    {"config", "layout", "envs", "replay", "stats", "figure_specs"},
    {"ddpg", "rollout", "model", "checkpoint", "provenance", "display", "tensorboard_log"},
    {"train", "evaluate", "example", "results", "aggregate", "claims", "compare", "reward_check", "benchmark",
     "study", "latex", "figures"},
    {"analysis", "simulate", "report", "jobs", "status", "cli"},
)


def imports() -> dict[str, set[str]]:
    """Module -> the bonus_her modules it imports anywhere in its body (lazy imports too)."""
    graph = {}
    for path in PACKAGE.glob("*.py"):
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("bonus_her."):
                found.add(node.module.split(".")[1])
            elif isinstance(node, ast.ImportFrom) and node.module == "bonus_her":
                found.update(alias.name for alias in node.names)
            elif isinstance(node, ast.Import):
                found.update(alias.name.split(".")[1] for alias in node.names if alias.name.startswith("bonus_her."))
        graph[path.stem] = found - {path.stem}
    return graph


def test_every_module_has_a_layer():
    placed = set().union(*LAYERS)
    assert set(imports()) - {"__init__"} <= placed, sorted(set(imports()) - placed - {"__init__"})


def test_no_module_imports_a_layer_above_its_own():
    layer = {module: index for index, members in enumerate(LAYERS) for module in members}
    upward = [(module, target) for module, targets in imports().items() if module in layer
              for target in targets if layer.get(target, -1) > layer[module]]
    assert not upward, upward


def test_the_import_graph_has_no_cycle():
    graph = imports()
    state: dict[str, int] = {}

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for target in sorted(graph.get(module, ())):
            if state.get(target) == 1:
                pytest.fail("import cycle: " + " -> ".join([*path, module, target]))
            if state.get(target) is None:
                visit(target, [*path, module])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [])
