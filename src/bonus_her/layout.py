"""Where each output of a pipeline run lives, shared by the Snakemake rules and the code."""

from __future__ import annotations

from pathlib import Path

from bonus_her.cells import Cell
from bonus_her.config import TrainConfig

# The paper's figures, named after its LaTeX labels, then the learning curves.
FIGURE_NAMES = (
    "rr_step.pdf",
    "rr_rew_vs_sr_testing.pdf",
    "rr_prob_vs_sr_1B_testing.pdf",
    "rr_rew_vs_sr_training.pdf",
    "rr_rew_vs_exp_testing.pdf",
    "learning_curves.pdf",
)
# Beyond the paper: interval estimates over training seeds and the check of the bonus rule.
EXTRA_FIGURE_NAMES = ("interval_estimates.pdf", "reward_check.pdf")


def results_dir(run: str) -> Path:
    return Path("results") / run


def cell_seed_dir(results: Path, cell: Cell, seed: int) -> Path:
    return Path(results) / "cells" / cell.dirname / f"seed{seed}"


def evaluation_path(results: Path, cell: Cell, seed: int, test_seed: int) -> Path:
    return cell_seed_dir(results, cell, seed) / "eval" / f"test-seed{test_seed}.json"


def checkpoint_name(cell: Cell, seed: int, config: TrainConfig) -> str:
    """Keyed by the cell, the seed and a hash of every training setting."""
    return f"{cell.dirname}-seed{seed}-{config.sha256()[:16]}.ckpt"


def progress_path(checkpoint_path: Path) -> Path:
    """A small file beside the checkpoint, so that `bonus-her status` need not load the checkpoint."""
    return checkpoint_path.with_suffix(".progress.json")


def checkpoint_dir(results: Path) -> Path:
    """Outside every declared output, so Snakemake never deletes it before a job runs."""
    return Path(results) / "checkpoints"
