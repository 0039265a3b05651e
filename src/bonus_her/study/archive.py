"""Finished trainings kept in the repository, and put back where the pipeline finds them.

A long study outlives the machine it runs on: its finished trainings are archived under
validation/study/<run>/ (the files the tables need: the model, the learning curve, the
training summary and timing, the evaluations and the run record; with them the train job's
Snakemake benchmark, whose CPU time is the training's cost wherever it is counted; never a
checkpoint) and committed, and a fresh clone restores them into results/<run>/ with one command.

The archive is the study's evidence, so neither direction trusts the file system:
- archive verifies each training's model against the sha256 its train.json and evaluations
  name before copying it, and writes a manifest (SHA256SUMS) of every archived file, to be
  committed with them; run again, it copies what is new and refreshes the manifest after
  checking the files already listed against it and those not yet listed against their records;
- restore checks every archived file against the manifest and every model against its
  records before it copies anything, and refuses a Git LFS pointer in a model's place;
- the run name is one path component, and no symlink is followed: none may stand in the
  archive (from validation/ down) nor in a run's trainings (results/<run>/cells/ and
  results/<run>/benchmarks/train/ down).
  Where results/ or results/<run> itself lives (a symlink to a larger disk) is the user's choice.
Restored files are dated in the past, in the order Snakemake expects of its rules (each
output newer than its inputs, all newer than the package's code), so that a dry run plans
no training that was finished and a pipeline started at once meets no file from the future.
"""

from __future__ import annotations

import filecmp
import os
import re
import shutil
import time
from pathlib import Path

import bonus_her
from bonus_her.common.atomic import write_atomic
from bonus_her.common.errors import UserError
from bonus_her.study.integrity import (
    MANIFEST,
    file_sha256,
    is_lfs_pointer,
    lfs_pointer_line,
    manifest_text,
    model_problem,
    read_manifest,
)
from bonus_her.study.layout import CURVE, EVALUATION, MODEL, RUN_RECORD, SUMMARY, TIMING, TRAIN_BENCHMARK, results_dir
from bonus_her.study.preset import study_schema

ARCHIVE = Path("validation/study")
# The per-training files, in the order of the rules that write them: train, evaluate, collect_run.
TRAINING_FILES = tuple(Path(pattern).name for pattern in (MODEL, CURVE, SUMMARY, TIMING))
EVALUATIONS = Path(EVALUATION).parent.name  # eval/
RECORD = Path(RUN_RECORD).name
CELLS = Path(MODEL).parts[0]  # cells/
TRAIN_BENCHMARKS = Path(TRAIN_BENCHMARK).parent.parent  # benchmarks/train/
MODEL_NAME = Path(MODEL).name


def check_run_name(run: str) -> None:
    """A run name is one path component, as the config's `run:` (no separator, no `..`)."""
    spec = study_schema()["properties"]["run"]  # the config's pattern, defined once
    if not re.fullmatch(spec["pattern"], run) or len(run) > spec["maxLength"]:
        raise UserError(f"run name {run!r} is not allowed: it must be one folder name of letters, digits, '_', '.' "
                        f"and '-', starting with a letter or digit (at most {spec['maxLength']} characters); "
                        "nothing was copied")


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


def benchmark_of(training: Path) -> Path:
    """The train job's benchmark file of a training folder (cells/<cell>/seed<k>), relative to
    the run's folder, as the train rule writes it."""
    _, cell, seed = Path(training).parts
    return Path(TRAIN_BENCHMARK.format(cell=cell, seed=seed.removeprefix("seed")))


def run_files(run_root: Path, training: Path) -> list[Path]:
    """A finished training's files relative to its run's folder (results/<run> or its archive):
    its own folder's, then its train job's benchmark where that exists (a training archived
    before the benchmark was kept has none)."""
    benchmark = benchmark_of(training)
    return [training / name for name in training_files(run_root / training)] \
        + ([benchmark] if (run_root / benchmark).is_file() else [])


def first_symlink(top: Path, below: Path) -> Path | None:
    """The first symlink on the way from `top` down to `below` (`top` itself not counted),
    or anywhere in the tree under `below`, never following one; None if there is none."""
    top, below = Path(top), Path(below)
    for depth in range(1, len(below.relative_to(top).parts) + 1):
        part = top.joinpath(*below.relative_to(top).parts[:depth])
        if part.is_symlink():
            return part
    if not below.is_dir():
        return None
    for directory, folders, files in os.walk(below):
        for name in sorted(folders + files):
            if (Path(directory) / name).is_symlink():
                return Path(directory) / name
    return None


def _refuse_symlinks(root: Path, run: str) -> None:
    results = root / results_dir(run)
    for top, below in ((root, root / ARCHIVE / run), (results, results / CELLS), (results, results / TRAIN_BENCHMARKS)):
        if (link := first_symlink(top, below)) is not None:
            raise UserError(f"{link} is a symlink (to {os.readlink(link)}): archive and restore follow none, in "
                            f"{below} or on the way to it; replace it with the file or folder itself; "
                            "nothing was copied")


def _copy(source: Path, target: Path) -> None:
    with source.open("rb") as original:
        write_atomic(target, lambda file: shutil.copyfileobj(original, file), mode="wb")


def _plan(source_root: Path, target_root: Path) -> list[tuple[Path, Path, Path]]:
    """(source, target, the training's folder under source_root) of every file of every
    finished training under source_root that the target lacks; refused whole, before anything
    is copied, if a target file differs."""
    copies = []
    for training in finished_trainings(source_root):
        for name in run_files(source_root, training):
            source, target = source_root / name, target_root / name
            if target.exists():
                if not filecmp.cmp(source, target, shallow=False):
                    raise UserError(f"{target} exists and differs from {source}; nothing was copied: move it "
                                    "away first if the archived file is the one to keep")
                continue
            copies.append((source, target, source_root / training))
    return copies


def _rank(path: Path) -> int:
    """A training file's place in the rules' order: training files, evaluations, the run record."""
    return 2 if path.name == RECORD else 1 if path.parent.name == EVALUATIONS else 0


def _in_rule_order(copies: list[tuple[Path, Path, Path]]) -> list[tuple[Path, Path, Path]]:
    return sorted(copies, key=lambda copy: _rank(copy[1]))


def _archived_files(archive_root: Path) -> dict[str, Path]:
    """Relative POSIX path -> file, of every file of the finished trainings in an archive."""
    return {name.as_posix(): archive_root / name
            for training in finished_trainings(archive_root) for name in run_files(archive_root, training)}


def _damaged_line(problem: str, run: str) -> str:
    return (f"{problem}; the archive of {run!r} is damaged: get the committed files back with "
            f"`git checkout -- {ARCHIVE / run}` (or clone the repository afresh); nothing was copied")


def _verify_archived(folders: list[Path], run: str) -> None:
    """Each archived model is a file of the bytes its train.json and evaluations name."""
    for folder in folders:
        if (problem := model_problem(folder)) is not None:
            raise UserError(_damaged_line(f"{folder / MODEL_NAME} {problem}", run))


def _verify_results(folders: list[Path], root: Path) -> None:
    """Each model about to be archived is the one its train.json and evaluations name."""
    for folder in folders:
        if (problem := model_problem(folder)) is not None:
            raise UserError(f"{folder / MODEL_NAME} {problem}; it is not archived: retrain it (rerun the snakemake "
                            f"command with --forcerun {(folder / MODEL_NAME).relative_to(root)}); nothing was copied")


def _verify_against_manifest(files: dict[str, Path], listed: dict[str, str], run: str) -> None:
    for name, path in files.items():
        if is_lfs_pointer(path):
            raise UserError(f"{lfs_pointer_line(path)}; nothing was copied")
        if name in listed and file_sha256(path) != listed[name]:
            raise UserError(_damaged_line(f"{path} does not have the sha256 that {MANIFEST} lists for it "
                                                f"({file_sha256(path)[:12]}, listed {listed[name][:12]})", run))


def _read_manifest_of(archive_root: Path, run: str) -> dict[str, str]:
    try:
        return read_manifest(archive_root / MANIFEST)
    except FileNotFoundError:
        return {}
    except (ValueError, UnicodeDecodeError) as error:
        raise UserError(_damaged_line(str(error), run)) from None


def archive(root: Path, run: str) -> int:
    """Copy every finished training of results/<run> that the archive lacks into
    validation/study/<run>, then write its manifest of every archived file; the number of
    trainings any file of which was copied. Without results/<run> it verifies the archived
    files and writes the manifest only."""
    root = Path(root)
    check_run_name(run)
    source, target = root / results_dir(run), root / ARCHIVE / run
    if not source.is_dir() and not target.is_dir():
        raise UserError(f"{source} does not exist: run {run!r} has no results here to archive")
    _refuse_symlinks(root, run)
    listed = _read_manifest_of(target, run)
    archived = _archived_files(target)
    _verify_against_manifest(archived, listed, run)
    _verify_archived([target / training for training in finished_trainings(target)
                      if any(name.as_posix() not in listed for name in run_files(target, training))], run)
    copies = _plan(source, target) if source.is_dir() else []
    new_trainings = sorted({training for _, _, training in copies})
    for from_path, _, _ in copies:
        if is_lfs_pointer(from_path):
            raise UserError(f"{lfs_pointer_line(from_path)}; nothing was copied")
    _verify_results(new_trainings, root)
    for from_path, to_path, _ in copies:
        _copy(from_path, to_path)
    # Every listed file keeps its listed digest (checked above); a new one gets its own.
    digests = {name: listed.get(name) or file_sha256(path) for name, path in _archived_files(target).items()}
    write_atomic(target / MANIFEST, lambda file: file.write(manifest_text(digests)))
    return len(new_trainings)


def _newest_code_mtime(root: Path) -> float:
    """The latest modification time of the code Snakemake compares a job's outputs with: the
    package's modules (collect_run lists them as inputs) and the checkout's Snakefile and
    workflow/ (a job's script is its code: outputs older than it are rerun)."""
    files = [*Path(bonus_her.__file__).parent.rglob("*.py"), root / "Snakefile", *(root / "workflow").rglob("*")]
    return max(path.stat().st_mtime for path in files if path.is_file() and not path.is_symlink())


# A fresh clone's files are seconds old: restored files must be newer than them and older than
# now, so restore waits until the clock has left the code this far behind (never longer).
CODE_GAP = 1.0


def restore_dates(now: float, newest_code: float, steps: int = 3) -> list[float]:
    """The modification times of the rule-ordered groups of restored files: increasing, all
    before `now` (a pipeline started at once writes its outputs later than every restored
    input) and, where the code is older than a few seconds, after the newest code file."""
    low = min(max(newest_code, now - 3.0), now - 0.3)
    return [low + (now - low) * (step + 1) / (steps + 1) for step in range(steps)]


def restore(root: Path, run: str) -> int:
    """Copy every archived training of `run` that results/<run> lacks back into it, after
    checking every archived file (see the module docstring), its files dated in rule order
    (restore_dates); the number of files copied."""
    root = Path(root)
    check_run_name(run)
    source, target = root / ARCHIVE / run, root / results_dir(run)
    if not source.is_dir():
        known = sorted(path.name for path in (root / ARCHIVE).glob("*") if path.is_dir())
        raise UserError(f"no archived study {run!r} under {root / ARCHIVE}; archived: {', '.join(known) or 'none'}")
    _refuse_symlinks(root, run)
    if not (source / MANIFEST).is_file():
        raise UserError(f"{source / MANIFEST} does not exist, so the archived files cannot be checked: write it with "
                        f"`bonus-her archive {run}` where they were archived, and commit it; nothing was copied")
    listed = _read_manifest_of(source, run)
    archived = _archived_files(source)
    if unlisted := sorted(set(archived) - set(listed)):
        raise UserError(f"{source / unlisted[0]} is not listed in {source / MANIFEST} ({len(unlisted)} files are not): "
                        f"list them with `bonus-her archive {run}` where they were archived, and commit it; "
                        "nothing was copied")
    if absent := sorted(set(listed) - set(archived)):
        raise UserError(_damaged_line(f"{source / absent[0]}, listed in {MANIFEST}, is missing "
                                      f"({len(absent)} listed files are)", run))
    _verify_against_manifest(archived, listed, run)
    _verify_archived([source / training for training in finished_trainings(source)], run)
    copies = _in_rule_order(_plan(source, target))
    for from_path, to_path, _ in copies:
        _copy(from_path, to_path)
    newest = _newest_code_mtime(root)
    time.sleep(min(CODE_GAP, max(0.0, newest + CODE_GAP - time.time())))
    dates = restore_dates(time.time(), newest)
    for _, to_path, _ in copies:
        os.utime(to_path, (dates[_rank(to_path)],) * 2)
    return len(copies)
