"""The results tree of a pipeline run, as Snakemake wildcard patterns, defined once.

The rules (workflow/rules/common.smk) build their inputs and outputs from these patterns
with expand(); a job only ever sees the concrete paths Snakemake hands it. `bonus-her
status`, which runs outside Snakemake, formats the same patterns to look for finished and
running trainings. Paths are relative to the results directory of the run, results/<run>/.

The checkpoint and the TensorBoard events are side files that no rule declares: a declared
output is deleted before its job runs, and both must survive an interrupted job.
"""

from __future__ import annotations

from pathlib import Path

from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig

RESULTS = "results/{run}"
CELL = "cells/{cell}/seed{seed}"
MODEL = f"{CELL}/model.safetensors"
CURVE = f"{CELL}/curve.csv"
SUMMARY = f"{CELL}/train.json"
TIMING = f"{CELL}/timing.csv"
EVALUATION = f"{CELL}/eval/test-seed{{test_seed}}.json"
RUN_RECORD = f"{CELL}/run.json"
CHECKPOINTS = "checkpoints"
TENSORBOARD = "tensorboard/{cell}/seed{seed}"


def results_dir(run: str) -> Path:
    return Path(RESULTS.format(run=run))


def cell_path(results: Path, pattern: str, cell: Cell, seed: int, **wildcards: object) -> Path:
    """One concrete path of a per-cell pattern (for code outside Snakemake)."""
    return Path(results) / pattern.format(cell=cell.dirname, seed=seed, **wildcards)


def checkpoint_name(cell: Cell, seed: int, config: TrainConfig) -> str:
    """Keyed by the cell, the seed and a hash of every training setting."""
    return f"{cell.dirname}-seed{seed}-{config.sha256()[:16]}.ckpt"


def checkpoint_path(results: Path, cell: Cell, seed: int, config: TrainConfig) -> Path:
    return Path(results) / CHECKPOINTS / checkpoint_name(cell, seed, config)


def progress_path(checkpoint: Path) -> Path:
    """A small file beside the checkpoint, so that `bonus-her status` need not load the checkpoint."""
    return Path(checkpoint).with_suffix(".progress.json")
