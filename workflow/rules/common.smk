import sys
from pathlib import Path

from importlib.util import find_spec

from bonus_her.cells import REFERENCE
from bonus_her.errors import UserError
from bonus_her.layout import (
    EXTRA_FIGURE_NAMES,
    FIGURE_NAMES,
    checkpoint_dir,
    results_dir,
)
from bonus_her.study import load_study

SCHEMA = Path(workflow.basedir) / "workflow" / "schemas" / "config.schema.yaml"

try:
    STUDY = load_study(config, SCHEMA)
except UserError as error:
    sys.exit(f"bonus-her: invalid configuration: {error}")

RESULTS = str(results_dir(STUDY.run))
CELL_DIR = f"{RESULTS}/cells/{{cell}}/seed{{seed}}"
FIGURES = [f"{RESULTS}/figures/{name}" for name in FIGURE_NAMES + EXTRA_FIGURE_NAMES]
ANALYSES = ("comparison", "claims", "reward_check")


def module_file(name):
    """The source file of a bonus_her module (found without importing it)."""
    return find_spec(f"bonus_her.{name}").origin


def figure_caption(path):
    return f"../report/figures/{Path(path).stem}.rst"


RESOURCES = config.get("resources", {})


wildcard_constraints:
    cell=r"P\d+_B-?\d+_[A-Z]+",
    seed=r"\d+",
    test_seed=r"\d+",


def cell_seed_files(name):
    """`name` (e.g. 'train.json') of every (cell, training seed) of the study."""
    return [
        f"{RESULTS}/cells/{cell.dirname}/seed{seed}/{name}"
        for cell in STUDY.cells
        for seed in STUDY.train_seeds
    ]


def evaluation_files():
    return [
        f"{RESULTS}/cells/{cell.dirname}/seed{seed}/eval/test-seed{test_seed}.json"
        for cell in STUDY.cells
        for seed in STUDY.train_seeds
        for test_seed in STUDY.test_seeds
    ]


def example_model():
    """Fig. 1 replays the reference policy (or the first cell's, if the study has none)."""
    cell = REFERENCE if REFERENCE in STUDY.cells else STUDY.cells[0]
    return (
        f"{RESULTS}/cells/{cell.dirname}/seed{STUDY.train_seeds[0]}/model.safetensors"
    )


def train_gpus():
    return 1 if STUDY.training.device == "cuda" else 0


def final_outputs():
    return [
        f"{RESULTS}/table.csv",
        f"{RESULTS}/table.tex",
        f"{RESULTS}/experiments.tex",
        *(f"{RESULTS}/{name}.{ext}" for name in ANALYSES for ext in ("csv", "tex")),
        *FIGURES,
        f"{RESULTS}/paper.pdf",
    ]
