import sys
from pathlib import Path

import bonus_her.figures
import bonus_her.latex
from bonus_her.cells import REFERENCE, Cell
from bonus_her.errors import UserError
from bonus_her.layout import checkpoint_dir, results_dir
from bonus_her.study import load_study

SCHEMA = Path(workflow.basedir) / "workflow" / "schemas" / "config.schema.yaml"

try:
    STUDY = load_study(config, SCHEMA)
except UserError as error:
    sys.exit(f"bonus-her: invalid configuration: {error}")

RESULTS = str(results_dir(STUDY.run))
CELL_DIR = RESULTS + "/cells/{cell}/seed{seed}"
FIGURES = [f"{RESULTS}/figures/{name}" for name in bonus_her.figures.FIGURE_NAMES]
PLOTTING_CODE = bonus_her.figures.__file__
LATEX_CODE = bonus_her.latex.__file__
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
    return f"{RESULTS}/cells/{cell.dirname}/seed{STUDY.train_seeds[0]}/model.pt"


def train_gpus():
    return 1 if STUDY.training.device == "cuda" else 0


def final_outputs():
    return [
        f"{RESULTS}/table.csv",
        f"{RESULTS}/table.tex",
        f"{RESULTS}/experiments.tex",
        *FIGURES,
        f"{RESULTS}/paper.pdf",
    ]
