"""`bonus-her status` over a results tree with damaged files: each one is a line of its own
training's row, and every other training's status is still shown."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from bonus_her import cli
from bonus_her.study.cells import Cell
from bonus_her.study.layout import CURVE, EVALUATION, MODEL, SUMMARY, TIMING, cell_path, checkpoint_path, progress_path
from bonus_her.study.preset import read_study

REPO = Path(__file__).resolve().parents[1]
FINISHED, IN_PROGRESS, OVERFLOWING = Cell.parse("50:-1:B"), Cell.parse("100:0:REF"), Cell.parse("0:+1:B")


def tiny_root(tmp_path: Path) -> tuple[Path, Path]:
    """A pipeline directory of the tiny preset: 50:-1:B finished, 100:0:REF training."""
    root = tmp_path / "work"
    root.mkdir()
    shutil.copy(REPO / "config.yaml", root / "config.yaml")
    configfile = root / "tiny.yaml"
    shutil.copy(REPO / "config" / "tiny.yaml", configfile)
    study = read_study(root, [configfile])
    results = root / "results" / "tiny"

    def write(pattern: str, cell: Cell, text: str, **wildcards) -> None:
        path = cell_path(results, pattern, cell, 0, **wildcards)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)

    for name in (MODEL, CURVE, TIMING):
        write(name, FINISHED, "written by the training")
    write(SUMMARY, FINISHED, json.dumps({"seconds": 8.0, "episodes": 16}))
    for test_seed in study.test_seeds:
        write(EVALUATION, FINISHED, "{}", test_seed=test_seed)
    progress = progress_path(checkpoint_path(results, IN_PROGRESS, 0, study.training))
    progress.parent.mkdir(parents=True)
    progress.write_text('{"epoch": 1, "episodes": garbage')
    return root, configfile


def status_of(root: Path, configfile: Path, capsys) -> tuple[int, list[str], str]:
    code = cli.main(["status", "--root", str(root), "--configfile", str(configfile)])
    captured = capsys.readouterr()
    return code, captured.out.splitlines(), captured.err


def row_of(lines: list[str], cell: Cell) -> str:
    (row,) = [line for line in lines if line.split()[0] == cell.label]
    return row


def test_a_garbage_progress_file_is_one_line_and_the_rest_is_shown(tmp_path, capsys):
    root, configfile = tiny_root(tmp_path)
    code, lines, err = status_of(root, configfile, capsys)
    assert code == 0 and "Traceback" not in err and not err, err
    progress = progress_path(checkpoint_path(Path("results/tiny"), IN_PROGRESS, 0, read_study(root, [configfile]).training))
    assert row_of(lines, IN_PROGRESS).endswith(f"in progress  (epoch unknown: its progress file {progress} is unreadable)")
    assert row_of(lines, FINISHED).endswith("finished")
    assert row_of(lines, OVERFLOWING).endswith("pending")
    assert "1 finished, 0 trained, 1 in progress, 1 pending, 0 incomplete of 3 trainings" in lines
    assert lines[-1].startswith("time left: ")


def test_a_checkpoint_without_its_progress_file_is_in_progress_not_pending(tmp_path, capsys):
    """The trainer writes the checkpoint, then its progress file; a stop between the two must
    not make status call a training pending that the next run resumes."""
    root, configfile = tiny_root(tmp_path)
    training = read_study(root, [configfile]).training
    checkpoint = checkpoint_path(root / "results" / "tiny", IN_PROGRESS, 0, training)
    progress_path(checkpoint).unlink()
    checkpoint.write_bytes(b"a checkpoint")
    code, lines, err = status_of(root, configfile, capsys)
    assert code == 0 and not err, err
    progress = progress_path(checkpoint_path(Path("results/tiny"), IN_PROGRESS, 0, training))
    assert row_of(lines, IN_PROGRESS).endswith(f"in progress  (epoch unknown: its progress file {progress} is missing)")
    assert row_of(lines, OVERFLOWING).endswith("pending")
    assert "1 finished, 0 trained, 1 in progress, 1 pending, 0 incomplete of 3 trainings" in lines


def test_a_400_digit_episode_count_is_one_line_and_the_rest_is_shown(tmp_path, capsys):
    root, configfile = tiny_root(tmp_path)
    results = root / "results" / "tiny"
    progress = progress_path(checkpoint_path(results, IN_PROGRESS, 0, read_study(root, [configfile]).training))
    progress.write_text('{"epoch": 1, "episodes": 8, "seconds": 4.0}')
    for name in (MODEL, CURVE, TIMING):
        cell_path(results, name, OVERFLOWING, 0).parent.mkdir(parents=True, exist_ok=True)
        cell_path(results, name, OVERFLOWING, 0).write_text("written by the training")
    cell_path(results, SUMMARY, OVERFLOWING, 0).write_text('{"seconds": 8.0, "episodes": 1' + "0" * 400 + "}")
    code, lines, err = status_of(root, configfile, capsys)
    assert code == 0 and "Traceback" not in err and not err, err
    assert row_of(lines, OVERFLOWING).endswith(
        "incomplete  (train.json (unreadable) missing or damaged: rerun your snakemake command with --forcerun "
        "results/tiny/cells/P0_B1_B/seed0/model.safetensors)")
    assert row_of(lines, FINISHED).endswith("finished")
    assert row_of(lines, IN_PROGRESS).endswith("in progress  (epoch 1/2)")
    assert "1 finished, 0 trained, 1 in progress, 0 pending, 1 incomplete of 3 trainings" in lines
    assert lines[-1].startswith("time left: ")


PILOT_TRAINING = Path("cells/P0_B-10_NG/seed0")


def pilot_root(tmp_path: Path) -> tuple[Path, Path, Path]:
    """A pipeline directory of the pilot study holding one of its committed trainings, as
    restored: (root, config file, the training's folder)."""
    root = tmp_path / "work"
    root.mkdir()
    shutil.copy(REPO / "config.yaml", root / "config.yaml")
    configfile = root / "pilot.yaml"
    shutil.copy(REPO / "config" / "pilot.yaml", configfile)
    folder = root / "results" / "study-pilot" / PILOT_TRAINING
    shutil.copytree(REPO / "validation/study/study-pilot" / PILOT_TRAINING, folder)
    return root, configfile, folder


def test_a_model_its_records_do_not_name_is_damaged_not_finished(tmp_path, capsys):
    root, configfile, folder = pilot_root(tmp_path)
    code, lines, _ = status_of(root, configfile, capsys)
    assert code == 0 and lines[0] == "    0:-10:NG  seed 0    finished"
    model = folder / "model.safetensors"
    model.write_bytes(model.read_bytes()[:-1] + bytes([model.read_bytes()[-1] ^ 1]))
    code, lines, _ = status_of(root, configfile, capsys)
    assert code == 0 and lines[0].endswith(
        "incomplete  (model.safetensors (not the model its train.json and evaluations name) missing or damaged: rerun "
        "your snakemake command with --forcerun results/study-pilot/cells/P0_B-10_NG/seed0/model.safetensors)")
    model.write_text("version https://git-lfs.github.com/spec/v1\noid sha256:00\nsize 9\n")
    code, lines, _ = status_of(root, configfile, capsys)
    assert "incomplete  (model.safetensors (not the model" in lines[0]


def test_a_deleted_evaluation_names_the_command_that_rebuilds_it(tmp_path, capsys):
    """Its run record is there: a plain rerun says "Nothing to be done"."""
    root, configfile, folder = pilot_root(tmp_path)
    (folder / "eval/test-seed1003.json").unlink()
    code, lines, _ = status_of(root, configfile, capsys)
    assert code == 0 and lines[0].endswith(
        "trained  (4/5 evaluations; rebuild: rerun your snakemake command with --forcerun "
        "results/study-pilot/cells/P0_B-10_NG/seed0/eval/test-seed1003.json)")
    (folder / "run.json").unlink()  # not collected yet: the pipeline evaluates it on a plain rerun
    code, lines, _ = status_of(root, configfile, capsys)
    assert lines[0].endswith("trained  (4/5 evaluations)")
