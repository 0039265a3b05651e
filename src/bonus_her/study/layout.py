"""The results tree of a pipeline run, as Snakemake wildcard patterns, defined once.

The rules (workflow/rules/common.smk) build their inputs and outputs from these patterns
with expand(); a job only ever sees the concrete paths Snakemake hands it. `bonus-her
status`, which runs outside Snakemake, formats the same patterns to look for finished and
running trainings. Paths are relative to the results directory of the run, results/<run>/.

The checkpoint and the TensorBoard events are side files that no rule declares: a declared
output is deleted before its job runs, and both must survive an interrupted job.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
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
# Snakemake's benchmark file of a train job (its CPU time is the training's cost).
TRAIN_BENCHMARK = "benchmarks/train/{cell}/seed{seed}.tsv"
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


# Every file the pipeline writes has a name of at most this many bytes: the longest, a
# TensorBoard event file, holds the host's name (at most 64) and a temp file of an atomic
# write adds 14 to its target's.
MAX_FILE_NAME = 128


def deepest_folder(results: Path, cells: Sequence[Cell], seeds: Sequence[int]) -> Path:
    """The longest folder path that a run of these cells and training seeds writes files in."""
    seed = max(seeds, key=lambda value: len(str(value)))
    folders = [Path(results) / pattern.format(cell=cell.dirname, seed=seed)
               for cell in cells for pattern in (str(Path(EVALUATION).parent), TENSORBOARD)]
    return max(folders, key=lambda folder: len(str(folder).encode()))


def path_limit_problem(folder: Path, name_max: int, path_max: int) -> str | None:
    """Why the system cannot name the files of a results folder (a part of its path longer
    than `name_max` bytes, or the path with a file name longer than `path_max` less its last
    byte), or None."""
    remedy = "run from a shorter working directory, or choose a shorter run: name"
    for part in Path(folder).parts:
        if len(part.encode()) > name_max:
            return (f"the results path names a folder of {len(part.encode())} bytes, {part[:40]}..., beyond this "
                    f"system's limit of {name_max} bytes on a file name; {remedy}")
    text = str(folder)
    length = len(text.encode())
    if length + 1 + MAX_FILE_NAME >= path_max:
        return (f"the run's deepest results folder, {text[:40]}...{text[-40:]}, is {length} bytes long: with the file "
                f"names of up to {MAX_FILE_NAME} bytes written there it is beyond this system's limit of {path_max} "
                f"bytes on a path; {remedy}")
    return None


def system_path_limits(path: Path) -> tuple[int, int]:
    """(the longest file name, the longest path) in bytes on the file system of `path`, asked
    of its nearest existing folder."""
    existing = Path(os.path.abspath(path))
    while not existing.exists():
        existing = existing.parent
    return os.pathconf(existing, "PC_NAME_MAX"), os.pathconf(existing, "PC_PATH_MAX")


def unwritable_folder(results: Path) -> Path | None:
    """The first folder of a run's results tree (the tree's root first, then its folders in
    name order) that cannot be written (a read-only mount, or a folder without write
    permission); the nearest existing folder above the tree if the tree does not exist yet
    and that one cannot be written; else None."""
    folder = Path(os.path.abspath(results))
    if not folder.exists():
        while not folder.exists():
            folder = folder.parent
        return None if os.access(folder, os.W_OK) else folder
    for directory, subdirectories, _ in os.walk(folder):
        subdirectories.sort()
        if not os.access(directory, os.W_OK):
            return Path(directory)
    return None
