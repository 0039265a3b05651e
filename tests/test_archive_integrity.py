"""The archive as the study's evidence: every byte checked against the manifest written at
archive time and against the model sha256 that the records name, every path kept inside,
no symlink followed, and restored files dated in the past in the rules' order. Each case
is refused in one line naming the file and the fix, copying nothing.

Built from one of the committed pilot trainings (real files, no training run here)."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest

from bonus_her.common.errors import UserError
from bonus_her.study.archive import ARCHIVE, archive, restore, restore_dates
from bonus_her.study.integrity import LFS_POINTER_START, MANIFEST, read_manifest
from bonus_her.study.layout import results_dir

REPO = Path(__file__).resolve().parents[1]
PILOT = REPO / ARCHIVE / "study-pilot"
TRAINING = Path("cells/P0_B-10_NG/seed0")
RUN = "kept"


@pytest.fixture
def results(tmp_path) -> Path:
    """A checkout whose results/kept holds one finished pilot training, not archived yet."""
    shutil.copytree(PILOT / TRAINING, tmp_path / results_dir(RUN) / TRAINING)
    return tmp_path


@pytest.fixture
def clone(results, tmp_path) -> Path:
    """A fresh checkout holding the archive of `results` (manifest included), no results."""
    archive(results, RUN)
    fresh = tmp_path / "clone"
    shutil.copytree(results / ARCHIVE, fresh / ARCHIVE)
    return fresh


def files_under(folder: Path) -> list[Path]:
    return sorted(path for path in folder.rglob("*") if path.is_file()) if folder.exists() else []


def flip_last_byte(path: Path) -> None:
    content = bytearray(path.read_bytes())
    content[-1] ^= 1
    path.write_bytes(bytes(content))


def test_archive_writes_a_manifest_of_every_file_that_sha256sum_reads(results) -> None:
    import hashlib

    assert archive(results, RUN) == 1
    kept = results / ARCHIVE / RUN
    listed = read_manifest(kept / MANIFEST)
    assert sorted(listed) == sorted(path.relative_to(kept).as_posix() for path in files_under(kept)
                                    if path.name != MANIFEST)
    assert len(listed) == 10  # model, curve, train.json, timing, five evaluations, run.json
    assert all(hashlib.sha256((kept / name).read_bytes()).hexdigest() == digest for name, digest in listed.items())
    before = (kept / MANIFEST).read_bytes()
    assert archive(results, RUN) == 0 and (kept / MANIFEST).read_bytes() == before  # idempotent


def test_archive_lists_files_archived_before_manifests_existed_after_checking_them(results) -> None:
    archive(results, RUN)
    kept = results / ARCHIVE / RUN
    before = (kept / MANIFEST).read_bytes()
    (kept / MANIFEST).unlink()  # an archive written by the code before manifests
    shutil.rmtree(results / "results")
    assert archive(results, RUN) == 0
    assert (kept / MANIFEST).read_bytes() == before
    (kept / MANIFEST).unlink()
    flip_last_byte(kept / TRAINING / "model.safetensors")
    with pytest.raises(UserError, match=r"model\.safetensors is not the model that .*test-seed1001\.json names .*"
                                        r"git checkout -- validation/study/kept"):
        archive(results, RUN)
    assert not (kept / MANIFEST).exists()


def test_restore_refuses_a_model_whose_bytes_changed_and_copies_nothing(clone) -> None:
    flip_last_byte(clone / ARCHIVE / RUN / TRAINING / "model.safetensors")
    with pytest.raises(UserError, match=r"validation/study/kept/cells/P0_B-10_NG/seed0/model\.safetensors does not "
                                        r"have the sha256 that SHA256SUMS lists .*git checkout -- validation/study/kept"
                                        r".* nothing was copied$"):
        restore(clone, RUN)
    assert files_under(clone / "results") == []


def test_restore_refuses_a_model_whose_bytes_and_manifest_were_both_changed(clone) -> None:
    """The manifest is not the only witness: the evaluations name the model too."""
    kept = clone / ARCHIVE / RUN
    flip_last_byte(kept / TRAINING / "model.safetensors")
    (kept / MANIFEST).unlink()
    archive_refusal = "is not the model that .*test-seed1001.json names"
    with pytest.raises(UserError, match=archive_refusal):
        archive(clone, RUN)
    with pytest.raises(UserError, match="SHA256SUMS does not exist, so the archived files cannot be checked"):
        restore(clone, RUN)
    assert files_under(clone / "results") == []


def test_restore_refuses_a_git_lfs_pointer_naming_git_lfs_pull(clone) -> None:
    model = clone / ARCHIVE / RUN / TRAINING / "model.safetensors"
    model.write_bytes(LFS_POINTER_START + b"\noid sha256:" + b"0" * 64 + b"\nsize 1000\n")
    with pytest.raises(UserError, match=r"model\.safetensors is a Git LFS pointer, not the file itself .*"
                                        r"`git lfs pull`.*clone the repository afresh"):
        restore(clone, RUN)
    assert files_under(clone / "results") == []


def test_restore_refuses_an_archived_training_its_manifest_does_not_list(clone) -> None:
    kept = clone / ARCHIVE / RUN
    shutil.copytree(PILOT / "cells/P100_B0_REF/seed0", kept / "cells/P100_B0_REF/seed0")  # committed by older code
    with pytest.raises(UserError, match=r"P100_B0_REF/seed0/curve\.csv is not listed in .*SHA256SUMS \(10 files are "
                                        r"not\): list them with `bonus-her archive kept`"):
        restore(clone, RUN)
    assert files_under(clone / "results") == []
    archive(clone, RUN)  # where they were archived: lists them after checking them
    assert restore(clone, RUN) == 20


def test_restore_refuses_an_archive_missing_a_listed_file(clone) -> None:
    (clone / ARCHIVE / RUN / TRAINING / "eval/test-seed1003.json").unlink()
    with pytest.raises(UserError, match=r"test-seed1003\.json, listed in SHA256SUMS, is missing"):
        restore(clone, RUN)
    assert files_under(clone / "results") == []


@pytest.mark.parametrize("run", ["../outside-run", "..", "a/b", "/tmp/abs", "", ".hidden"])
def test_a_run_name_is_one_path_component(results, run) -> None:
    archive(results, RUN)
    before = files_under(results)
    for command in (archive, restore):
        with pytest.raises(UserError, match=f"run name {run!r} is not allowed: it must be one folder name"):
            command(results, run)
    assert files_under(results) == before


def test_restore_does_not_follow_an_archived_symlink_to_a_file_outside(clone, tmp_path) -> None:
    secret = tmp_path / "outside.bin"
    model = clone / ARCHIVE / RUN / TRAINING / "model.safetensors"
    shutil.copy(model, secret)  # even with the right bytes
    model.unlink()
    model.symlink_to(secret)
    with pytest.raises(UserError, match=r"model\.safetensors is a symlink \(to .*outside\.bin\): archive and restore "
                                        r"follow none.*nothing was copied"):
        restore(clone, RUN)
    assert files_under(clone / "results") == []


def test_restore_does_not_follow_a_symlinked_archive_folder(clone, tmp_path) -> None:
    elsewhere = tmp_path / "elsewhere"
    shutil.move(clone / ARCHIVE / RUN / "cells", elsewhere)
    (clone / ARCHIVE / RUN / "cells").symlink_to(elsewhere)
    with pytest.raises(UserError, match=r"validation/study/kept/cells is a symlink"):
        restore(clone, RUN)


def test_restore_does_not_write_through_a_symlink_in_the_results_trainings(clone, tmp_path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (clone / results_dir(RUN) / "cells/P0_B-10_NG").mkdir(parents=True)
    (clone / results_dir(RUN) / TRAINING).symlink_to(elsewhere)
    with pytest.raises(UserError, match=r"results/kept/cells/P0_B-10_NG/seed0 is a symlink"):
        restore(clone, RUN)
    assert files_under(elsewhere) == []


def test_archive_does_not_copy_a_symlinked_results_file(results, tmp_path) -> None:
    secret = tmp_path / "secret"
    secret.write_text("a secret\n")
    timing = results / results_dir(RUN) / TRAINING / "timing.csv"
    timing.unlink()
    timing.symlink_to(secret)
    with pytest.raises(UserError, match=r"timing\.csv is a symlink \(to .*secret\)"):
        archive(results, RUN)
    assert files_under(results / ARCHIVE) == []


def test_a_symlinked_results_root_is_the_users_choice_of_disk(results, tmp_path) -> None:
    """results/ (or results/<run>) on another disk, linked: archived and restored through."""
    disk = tmp_path / "disk"
    shutil.move(results / "results", disk)
    (results / "results").symlink_to(disk)
    assert archive(results, RUN) == 1
    shutil.rmtree(disk / RUN)
    assert restore(results, RUN) == 10


def test_archive_refuses_a_results_model_that_its_records_do_not_name(results) -> None:
    flip_last_byte(results / results_dir(RUN) / TRAINING / "model.safetensors")
    with pytest.raises(UserError, match=r"is not the model that .*names.*it is not archived: retrain it \(rerun the "
                                        r"snakemake command with --forcerun results/kept/cells/P0_B-10_NG/seed0/"
                                        r"model\.safetensors\)"):
        archive(results, RUN)
    assert files_under(results / ARCHIVE) == []


def test_restored_files_are_dated_in_the_past_in_the_rules_order(clone) -> None:
    restore(clone, RUN)
    after = time.time()
    folder = clone / results_dir(RUN) / TRAINING
    times = {path.relative_to(folder).as_posix(): path.stat().st_mtime for path in files_under(folder)}
    training = [times[name] for name in ("model.safetensors", "curve.csv", "train.json", "timing.csv")]
    evaluations = [value for name, value in times.items() if name.startswith("eval/")]
    assert max(training) < min(evaluations) and max(evaluations) < times["run.json"] < after


def test_restored_files_are_newer_than_a_fresh_checkouts_workflow(clone) -> None:
    """A clone made a moment ago: its workflow scripts are Snakemake's code, and an output
    older than its rule's script is retrained, so every restored file is newer than them."""
    script = clone / "workflow" / "scripts" / "train.py"
    script.parent.mkdir(parents=True)
    script.write_text("# a rule's script, written just now\n")
    (clone / "Snakefile").write_text("# written just now\n")
    restore(clone, RUN)
    restored = files_under(clone / results_dir(RUN))
    assert restored and min(path.stat().st_mtime for path in restored) > script.stat().st_mtime
    assert max(path.stat().st_mtime for path in restored) < time.time()


@pytest.mark.parametrize("code_age", [0.0, 1.0, 60.0, -5.0])
def test_restore_dates_are_increasing_and_before_now(code_age) -> None:
    now = 1_000_000.0
    dates = restore_dates(now, now - code_age)
    assert dates == sorted(dates) and len(set(dates)) == 3 and dates[-1] < now
    if code_age >= 1.0:
        assert dates[0] > now - code_age  # newer than the code, which collect_run takes as input


def test_the_command_line_refuses_in_one_line(clone, capsys) -> None:
    from bonus_her.cli import main

    flip_last_byte(clone / ARCHIVE / RUN / TRAINING / "model.safetensors")
    assert main(["restore", RUN, "--root", str(clone)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bonus-her restore: error: ")
    assert main(["restore", "../outside-run", "--root", str(clone)]) == 2
    assert not (clone / "outside-run").exists()


def test_check_runs_refuses_a_model_that_its_records_do_not_name(results, tmp_path) -> None:
    """A restored run record is newer than its model, so collect_run does not run again:
    check_runs, the job before the tables, checks the model's bytes itself."""
    from bonus_her.analysis.checker import ResultFileError
    from bonus_her.analysis.expected import StudyPlan
    from bonus_her.analysis.results import check_run_records
    from bonus_her.study.cells import Cell
    from bonus_her.study.preset import read_study

    study = read_study(REPO, [REPO / "config/pilot.yaml"])
    plan = StudyPlan.of(study.training.to_dict(), study.test_seeds, study.test_episodes)
    folder = results / results_dir(RUN) / TRAINING
    runs = [(folder / "run.json", Cell.parse("0:-10:NG"), 0)]
    check_run_records(runs, plan, tmp_path / "checked.json")  # the genuine files pass
    model = folder / "model.safetensors"
    genuine = model.read_bytes()
    flip_last_byte(model)
    with pytest.raises(ResultFileError, match=r"model\.safetensors is not the model that .*test-seed1001\.json names "
                                              r".*--forcerun .*model\.safetensors"):
        check_run_records(runs, plan, tmp_path / "checked2.json")
    model.write_bytes(LFS_POINTER_START + b"\n")
    with pytest.raises(ResultFileError, match=r"model\.safetensors is a Git LFS pointer"):
        check_run_records(runs, plan, tmp_path / "checked2.json")
    assert not (tmp_path / "checked2.json").exists()
    model.write_bytes(genuine)
    check_run_records(runs, plan, tmp_path / "checked2.json")


BENCHMARK = Path("benchmarks/train/P0_B-10_NG/seed0.tsv")
BENCHMARK_TEXT = ("s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"
                  "3700.1\t1:01:40\t900\t2000\t850\t860\t1\t2\t70.0\t2630.4\n")


def test_a_trainings_benchmark_is_archived_listed_and_restored_where_the_train_rule_writes_it(results) -> None:
    """Its CPU time is the training's cost: without it, a clone counts wall seconds on a shared
    machine instead. A training archived before benchmarks were kept gets it on the next archive."""
    assert archive(results, RUN) == 1
    kept = results / ARCHIVE / RUN
    before = read_manifest(kept / MANIFEST)
    (results / results_dir(RUN) / BENCHMARK).parent.mkdir(parents=True)
    (results / results_dir(RUN) / BENCHMARK).write_text(BENCHMARK_TEXT)
    assert archive(results, RUN) == 1  # the benchmark alone is new
    listed = read_manifest(kept / MANIFEST)
    assert (kept / BENCHMARK).read_text() == BENCHMARK_TEXT
    assert set(listed) - set(before) == {BENCHMARK.as_posix()} and {**listed, **before} == listed
    assert archive(results, RUN) == 0
    fresh = results / "fresh"
    shutil.copytree(kept, fresh / ARCHIVE / RUN)
    assert restore(fresh, RUN) == 11
    restored = fresh / results_dir(RUN)
    assert (restored / BENCHMARK).read_text() == BENCHMARK_TEXT
    assert (restored / BENCHMARK).stat().st_mtime == (restored / TRAINING / "model.safetensors").stat().st_mtime


def test_a_tampered_or_linked_benchmark_is_refused(results) -> None:
    benchmark = results / results_dir(RUN) / BENCHMARK
    benchmark.parent.mkdir(parents=True)
    benchmark.write_text(BENCHMARK_TEXT)
    archive(results, RUN)
    fresh = results / "fresh"
    shutil.copytree(results / ARCHIVE, fresh / ARCHIVE)
    flip_last_byte(fresh / ARCHIVE / RUN / BENCHMARK)
    with pytest.raises(UserError, match=r"seed0\.tsv does not have the sha256 that SHA256SUMS lists for it"):
        restore(fresh, RUN)
    assert files_under(fresh / "results") == []
    benchmark.unlink()
    benchmark.symlink_to(results / "elsewhere.tsv")
    with pytest.raises(UserError, match=r"seed0\.tsv is a symlink .*nothing was copied"):
        archive(results, RUN)


def test_the_archive_command_counts_the_trainings_it_copied_files_of(results, capsys) -> None:
    from bonus_her.cli import main

    assert main(["archive", RUN, "--root", str(results)]) == 0
    assert main(["archive", RUN, "--root", str(results)]) == 0
    first, second = capsys.readouterr().err.splitlines()
    assert first.startswith(f"archived the new files of 1 finished training of results/{RUN} into ")
    assert second.startswith(f"archived the new files of 0 finished trainings of results/{RUN} into ")
