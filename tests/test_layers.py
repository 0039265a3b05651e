"""The package's architecture: subpackages as layers, no upward import, no cycle, no long module."""

from __future__ import annotations

import ast
import importlib
import importlib.util
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "bonus_her"
# Lower layers first; a module may import its own subpackage and those below it. The command
# line (bonus_her.cli) sits on top of them all.
LAYERS = ("common", "study", "agent", "files", "training", "analysis", "planning", "report")
TOP_LEVEL = {"__init__", "cli"}
MAX_MODULE_LINES = 400


def modules() -> dict[str, Path]:
    """Dotted name below bonus_her (e.g. "agent.replay") -> its file."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        found[".".join(parts)] = path
    return found


def _named(module: str | None) -> str | None:
    if module == "bonus_her":
        return ""
    if module and module.startswith("bonus_her."):
        return module[len("bonus_her."):]
    return None


def imports(path: Path) -> set[str]:
    """The bonus_her modules (dotted, below bonus_her) that a file imports anywhere in its body."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and (named := _named(node.module)) is not None:
            if named:
                found.add(named)
            # "from bonus_her.agent import replay" names a module; "from bonus_her import versions" does not.
            prefix = f"{named}." if named else ""
            found.update(prefix + alias.name for alias in node.names if (PACKAGE / (prefix + alias.name).replace(".", "/")).with_suffix(".py").exists())
        elif isinstance(node, ast.Import):
            found.update(named for alias in node.names if (named := _named(alias.name)))
    return found


def layer_of(module: str) -> int:
    top = module.split(".")[0]
    return LAYERS.index(top) if top in LAYERS else len(LAYERS)


def test_every_module_is_in_a_layer():
    unplaced = [name for name in modules() if name.split(".")[0] not in LAYERS and name not in TOP_LEVEL]
    assert not unplaced, unplaced


def test_no_module_imports_a_layer_above_its_own():
    upward = [(module, target) for module, path in modules().items()
              for target in imports(path) if layer_of(target) > layer_of(module)]
    assert not upward, upward


def test_the_import_graph_has_no_cycle():
    graph = {module: imports(path) - {module} for module, path in modules().items()}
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


def test_each_layer_says_what_it_owns_and_imports_nothing_itself():
    # Importing bonus_her.study must not load torch: the workflow parses with it alone.
    for layer in LAYERS:
        tree = ast.parse((PACKAGE / layer / "__init__.py").read_text())
        assert ast.get_docstring(tree), layer
        assert len(tree.body) == 1, f"bonus_her.{layer}'s __init__ holds more than its docstring"


def test_no_module_is_too_long_to_read():
    long = {name: lines for name, path in modules().items()
            if (lines := len(path.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not long, long


def test_the_checks_see_the_imports_they_guard():
    # A check that parsed no import would pass vacuously.
    replay = imports(modules()["agent.replay"])
    assert {"agent.her", "agent.reward", "study.cells"} <= replay
    assert "versions" not in imports(modules()["training.provenance"])
    assert layer_of("report.figures") > layer_of("analysis.stats") > layer_of("common.errors")


REPOSITORY = PACKAGE.parents[1]


def test_every_script_imports_names_that_exist():
    """The benchmark, validation and workflow scripts run outside the suite: an import of a
    module or name that moved would first fail in a user's hands."""
    scripts = [*REPOSITORY.glob("bench/*.py"), *REPOSITORY.glob("validation/**/*.py"),
               *REPOSITORY.glob("workflow/scripts/*.py")]
    assert scripts
    missing = []
    for path in scripts:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and _named(node.module) is not None:
                module = importlib.import_module(node.module)
                missing += [f"{path.name}: {node.module}.{alias.name}" for alias in node.names
                            if not hasattr(module, alias.name)
                            and importlib.util.find_spec(f"{node.module}.{alias.name}") is None]
    assert not missing, missing


def test_no_workflow_job_reaches_the_planning_layer():
    """Planning a study sits above the analysis: a run's tables and claims must not depend on
    it, so no module a workflow script loads, directly or through others, is in it."""
    graph = {module: imports(path) - {module} for module, path in modules().items()}
    reached, frontier = set(), set()
    for path in REPOSITORY.glob("workflow/scripts/*.py"):
        frontier |= imports(path)
    while frontier:
        module = frontier.pop()
        if module not in reached:
            reached.add(module)
            frontier |= graph.get(module, set())
    assert "analysis.claims" in reached  # the walk sees the analysis it guards
    assert not {module for module in reached if layer_of(module) == LAYERS.index("planning")}
