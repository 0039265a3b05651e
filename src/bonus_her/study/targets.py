"""The results of a run that a snakemake command may name: the study's, nothing else.

Snakemake plans a job for any path its rules' patterns match, so a typo'd cell in a target
would be trained. The workflow holds its patterns to the study's cells and seeds
(`study_wildcards`), and before that says in one line what is wrong with a path on the
command line that names another run, cell, training seed or test seed
(`outside_study_line`).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from bonus_her.study.layout import CELL, EVALUATION, RESULTS
from bonus_her.study.preset import Study

# A path under a run's cells, from the layout's patterns: results/{run}/cells/{cell}/seed{seed}/...
_CELL_PATH = re.compile(
    re.escape(f"{RESULTS}/{CELL}/").replace(r"\{run\}", "(?P<run>[^/]+)").replace(r"\{cell\}", "(?P<cell>[^/]+)")
    .replace(r"\{seed\}", "(?P<seed>[^/]+)")
)
_EVALUATION_FILE = re.compile(
    re.escape(Path(EVALUATION).relative_to(CELL).as_posix()).replace(r"\{test_seed\}", "(?P<test_seed>.+)")
)
_LISTED = 12  # more cells than this are counted, not listed, in the line


def study_wildcards(study: Study) -> dict[str, str]:
    """Wildcard constraints that match the study's cells and seeds only."""
    return {
        "cell": "|".join(re.escape(cell.dirname) for cell in study.cells),
        "seed": "|".join(str(seed) for seed in study.train_seeds),
        "test_seed": "|".join(str(seed) for seed in study.test_seeds),
    }


def _relative(argument: str, workdir: Path) -> str:
    path = os.path.normpath(argument)
    if os.path.isabs(path):
        path = os.path.relpath(path, workdir)
    return Path(path).as_posix()


def _listed(names: list[str]) -> str:
    if len(names) <= _LISTED:
        return ", ".join(names)
    return f"{', '.join(names[:_LISTED])} and {len(names) - _LISTED} more"


def _problem(run: str, cell: str, seed: str, rest: str, study: Study) -> str | None:
    if run != study.run:
        return (f"it is a result of run {run}, and this config's run is {study.run}: give the --configfile of run "
                f"{run}, after the targets")
    cells = [known.dirname for known in study.cells]
    if cell not in cells:
        return f"cell {cell} is not in run {run}'s study; its cells: {_listed(cells)}"
    if seed not in map(str, study.train_seeds):
        return f"training seed {seed} is not one of the study's train_seeds: {', '.join(map(str, study.train_seeds))}"
    evaluation = _EVALUATION_FILE.fullmatch(rest)
    if evaluation and evaluation["test_seed"] not in map(str, study.test_seeds):
        return (f"test seed {evaluation['test_seed']} is not one of the study's test_seeds: "
                f"{', '.join(map(str, study.test_seeds))}")
    return None


def outside_study_line(arguments: list[str], study: Study, workdir: Path) -> str | None:
    """One line naming the first command-line argument that is a path of a run's cells
    outside this study, and what the study holds; None when there is none."""
    for argument in arguments:
        path = _relative(argument, workdir)
        match = _CELL_PATH.match(path)
        if match is None:
            continue
        problem = _problem(match["run"], match["cell"], match["seed"], path[match.end():], study)
        if problem is not None:
            return f"target {argument} is outside the study: {problem}"
    return None
