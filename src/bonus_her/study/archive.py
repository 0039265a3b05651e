"""Finished trainings kept in the repository, and put back where the pipeline finds them.

A long study outlives the machine it runs on: its finished trainings are archived under
validation/study/<run>/ (the files the tables need: the model, the learning curve, the
training summary and timing, the evaluations and the run record; never a checkpoint) and
committed, and a fresh clone restores them into results/<run>/ with one command. Restored
files get modification times in the order Snakemake expects of its rules (each output newer
than its inputs), so that a dry run plans no training that was finished.
"""

from __future__ import annotations

import filecmp
import os
import shutil
import time
from pathlib import Path

from bonus_her.common.atomic import write_atomic
from bonus_her.common.errors import UserError
from bonus_her.study.layout import CURVE, EVALUATION, MODEL, RUN_RECORD, SUMMARY, TIMING, results_dir

ARCHIVE = Path("validation/study")
# The per-training files, in the order of the rules that write them: train, evaluate, collect_run.
TRAINING_FILES = tuple(Path(pattern).name for pattern in (MODEL, CURVE, SUMMARY, TIMING))
EVALUATIONS = Path(EVALUATION).parent.name  # eval/
RECORD = Path(RUN_RECORD).name


def _finished(training: Path) -> bool:
    """A training folder whose run record exists beside every training file and an evaluation."""
    return (training / RECORD).is_file() and all((training / name).is_file() for name in TRAINING_FILES) \
        and any((training / EVALUATIONS).glob("*.json"))


def training_files(training: Path) -> list[Path]:
    """A finished training's files, relative to its folder, in the order they were made."""
    evaluations = sorted((training / EVALUATIONS).glob("*.json"))
    return [Path(name) for name in TRAINING_FILES] + [path.relative_to(training) for path in evaluations] \
        + [Path(RECORD)]


def finished_trainings(results: Path) -> list[Path]:
    """Each finished training's folder (cells/<cell>/seed<k>), relative to `results`."""
    return sorted(path.relative_to(results) for path in Path(results).glob("cells/*/seed*") if _finished(path))


def _copy(source: Path, target: Path) -> None:
    with source.open("rb") as original:
        write_atomic(target, lambda file: shutil.copyfileobj(original, file), mode="wb")


def _plan(source_root: Path, target_root: Path) -> list[tuple[Path, Path]]:
    """(source, target) of every file of every finished training under source_root that the
    target lacks; refused whole, before anything is copied, if a target file differs."""
    copies = []
    for training in finished_trainings(source_root):
        for name in training_files(source_root / training):
            source, target = source_root / training / name, target_root / training / name
            if target.exists():
                if not filecmp.cmp(source, target, shallow=False):
                    raise UserError(f"{target} exists and differs from {source}; nothing was copied: move it "
                                    "away first if the archived file is the one to keep")
                continue
            copies.append((source, target))
    return copies


def _in_rule_order(copies: list[tuple[Path, Path]]) -> list[tuple[Path, Path]]:
    def rank(pair: tuple[Path, Path]) -> int:
        name = pair[1]
        return 2 if name.name == RECORD else 1 if name.parent.name == EVALUATIONS else 0

    return sorted(copies, key=rank)


def archive(root: Path, run: str) -> int:
    """Copy every finished training of results/<run> that the archive lacks into
    validation/study/<run>; the number of trainings copied."""
    root = Path(root)
    source, target = root / results_dir(run), root / ARCHIVE / run
    if not source.is_dir():
        raise UserError(f"{source} does not exist: run {run!r} has no results here to archive")
    copies = _plan(source, target)
    for from_path, to_path in copies:
        _copy(from_path, to_path)
    return len({to_path.parent if to_path.parent.name != EVALUATIONS else to_path.parent.parent
                for _, to_path in copies})


def restore(root: Path, run: str) -> int:
    """Copy every archived training of `run` that results/<run> lacks back into it, its
    files dated in rule order (training files, then evaluations, then the run record, each a
    second apart and after every source file of the checkout); the number of files copied."""
    root = Path(root)
    source, target = root / ARCHIVE / run, root / results_dir(run)
    if not source.is_dir():
        known = sorted(path.name for path in (root / ARCHIVE).glob("*") if path.is_dir())
        raise UserError(f"no archived study {run!r} under {root / ARCHIVE}; archived: {', '.join(known) or 'none'}")
    copies = _in_rule_order(_plan(source, target))
    now = time.time()
    for from_path, to_path in copies:
        _copy(from_path, to_path)
    for from_path, to_path in copies:
        step = 2 if to_path.name == RECORD else 1 if to_path.parent.name == EVALUATIONS else 0
        os.utime(to_path, (now + step, now + step))
    return len(copies)
