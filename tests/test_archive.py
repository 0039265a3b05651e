"""A run's finished trainings archived, then restored into a fresh checkout: the restored run
plans no training, evaluation or run record again and rebuilds the same tables; a restore
never overwrites a result that differs from the archive's."""

from __future__ import annotations

import json
import re
import shutil

import pytest

from bonus_her.common.errors import UserError
from bonus_her.study.archive import ARCHIVE, archive, finished_trainings, restore, training_files
from bonus_her.study.layout import results_dir

pytestmark = pytest.mark.slow


def test_a_restored_run_plans_no_training_and_rebuilds_the_same_tables(tiny_run, tmp_path) -> None:
    from pipeline_helpers import planned_jobs, snakemake, workdir

    archived = tmp_path / "archived"
    shutil.copytree(tiny_run, archived, ignore=shutil.ignore_patterns(".snakemake"))
    assert archive(archived, "tiny") == 3  # the tiny preset's three cells, one training seed
    assert archive(archived, "tiny") == 0  # already archived: nothing copied twice
    kept = archived / ARCHIVE / "tiny"
    assert not list(kept.rglob("*.ckpt")) and not list(kept.rglob("*.log"))
    for training in finished_trainings(kept):
        assert [path.name for path in training_files(kept / training)] == [
            "model.safetensors", "curve.csv", "train.json", "timing.csv",
            "test-seed1001.json", "test-seed1002.json", "run.json"]

    fresh = workdir(tmp_path / "fresh")  # a clone: the workflow and the archive, no results
    shutil.copytree(kept, fresh / ARCHIVE / "tiny")
    assert restore(fresh, "tiny") == 3 * 8  # each training's seven files and its train job's benchmark
    assert len(list((fresh / results_dir("tiny") / "benchmarks/train").rglob("*.tsv"))) == 3
    assert restore(fresh, "tiny") == 0  # a second restore finds everything in place
    evaluation = fresh / results_dir("tiny") / "cells/P0_B1_B/seed0/eval/test-seed1001.json"
    before = json.loads(evaluation.read_text())
    planned = planned_jobs(fresh, "config/tiny.yaml")
    assert not {"train", "evaluate", "collect_run"} & set(planned), planned
    # A run of one target builds no report, and does not say it did.
    one = "results/tiny/cells/P0_B1_B/seed0/eval/test-seed1001.json"
    result = snakemake(fresh, one, "--forcerun", one, "--configfile", "config/tiny.yaml")
    assert result.returncode == 0 and (
        "bonus-her: finished the jobs asked for; the tables and the report under results/tiny are not built yet\n"
        in result.stderr)
    result = snakemake(fresh, "--configfile", "config/tiny.yaml")
    assert result.returncode == 0, result.stderr[-3000:]
    for name in ("table.csv", "seeds.csv", "claims.csv"):
        assert (fresh / results_dir("tiny") / name).read_bytes() == (tiny_run / results_dir("tiny") / name).read_bytes()
    # The forced evaluation rebuilt the same result (its provenance names the checkout now):
    # the restored files are the run's own.
    after = json.loads(evaluation.read_text())
    assert {**after, "provenance": None} == {**before, "provenance": None}


def test_a_restore_refuses_to_overwrite_a_different_result_and_copies_nothing(tiny_run, tmp_path) -> None:
    source = tmp_path / "source"
    shutil.copytree(tiny_run / "results", source / "results", ignore=shutil.ignore_patterns("checkpoints"))
    archive(source, "tiny")
    target = tmp_path / "target"
    shutil.copytree(source / ARCHIVE, target / ARCHIVE)
    (training,) = [t for t in finished_trainings(source / ARCHIVE / "tiny") if "REF" in str(t)]
    changed = target / results_dir("tiny") / training / "curve.csv"
    changed.parent.mkdir(parents=True)
    changed.write_text("episodes\n1\n")
    with pytest.raises(UserError, match=r"curve\.csv exists and differs from .*; nothing was copied"):
        restore(target, "tiny")
    assert changed.read_text() == "episodes\n1\n"
    assert [path for path in (target / "results").rglob("*") if path.is_file()] == [changed]


def test_an_unknown_run_is_named_with_the_archived_ones(tmp_path) -> None:
    (tmp_path / ARCHIVE / "study-pilot").mkdir(parents=True)
    with pytest.raises(UserError, match="no archived study 'pilot' under .*; archived: study-pilot"):
        restore(tmp_path, "pilot")


def test_a_pipeline_started_right_after_a_restore_meets_no_clock_skew(tiny_run, tmp_path) -> None:
    """check_runs, the first job after a restore, finishes in about a second: restored run
    records dated after it stopped Snakemake ("older modification time than input") and
    deleted runs.checked.json. Repeated, since it was a race."""
    from pipeline_helpers import snakemake, workdir

    source = tmp_path / "source"
    shutil.copytree(tiny_run / "results", source / "results", ignore=shutil.ignore_patterns("checkpoints"))
    archive(source, "tiny")
    checked = "results/tiny/runs.checked.json"
    for attempt in range(4):
        fresh = workdir(tmp_path / f"fresh{attempt}")
        shutil.copytree(source / ARCHIVE, fresh / ARCHIVE)
        restore(fresh, "tiny")
        result = snakemake(fresh, checked, "--configfile", "config/tiny.yaml")
        assert result.returncode == 0 and (fresh / checked).is_file(), result.stderr[-3000:]


def test_a_restored_run_of_other_settings_is_replaced_by_the_one_command_its_stop_prints(tiny_run, tmp_path) -> None:
    """A restored training has no Snakemake record of its settings: replace_finished alone
    retrained none of them, and collect_run then stopped at each with a second fix."""
    from pipeline_helpers import planned_jobs, snakemake, tiny_override, workdir

    source = tmp_path / "source"
    shutil.copytree(tiny_run / "results", source / "results", ignore=shutil.ignore_patterns("checkpoints"))
    archive(source, "tiny")
    fresh = workdir(tmp_path / "fresh")
    shutil.copytree(source / ARCHIVE, fresh / ARCHIVE)
    restore(fresh, "tiny")

    def polyak(config):
        config["training"]["polyak"] = 0.9

    configfile = tiny_override(fresh, "polyak", polyak)
    refused = snakemake(fresh, "-n", "--configfile", configfile)
    (line,) = [line for line in refused.stderr.splitlines() if line.startswith("bonus-her: ")]
    fix = line.split("to replace them, add ")[1].split()
    assert refused.returncode != 0 and fix[:3] == ["--config", "replace_finished=true", "--forcerun"], line
    assert planned_jobs(fresh, configfile, config=["replace_finished=true"]).get("train", 0) == 0  # the old fix
    result = snakemake(fresh, "-n", "--quiet", "rules", "--configfile", configfile, *fix)
    assert result.returncode == 0, result.stderr[-2000:]
    assert re.search(r"^train\s+3$", result.stdout + result.stderr, re.MULTILINE), result.stdout + result.stderr
    assert re.search(r"^collect_run\s+3$", result.stdout + result.stderr, re.MULTILINE)
