"""Where each output of a pipeline run lives, shared by the Snakemake rules and the code."""

from __future__ import annotations

from pathlib import Path

from bonus_her.cells import Cell


def results_dir(run: str) -> Path:
    return Path("results") / run


def cell_seed_dir(results: Path, cell: Cell, seed: int) -> Path:
    return Path(results) / "cells" / cell.dirname / f"seed{seed}"


def evaluation_path(results: Path, cell: Cell, seed: int, test_seed: int) -> Path:
    return cell_seed_dir(results, cell, seed) / "eval" / f"test-seed{test_seed}.json"


def checkpoint_dir(results: Path) -> Path:
    """Outside every declared output, so Snakemake never deletes it before a job runs."""
    return Path(results) / "checkpoints"
