"""A run's cost from its own finished trainings (bonus_her.study.cost), the dry run's cost line
and `bonus-her status`'s blocks, on results and archive trees made here."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

from bonus_her import cli
from bonus_her.study import cost
from bonus_her.study.archive import ARCHIVE
from bonus_her.study.layout import CURVE, MODEL, RUN_RECORD, SUMMARY, TIMING, TRAIN_BENCHMARK, cell_path
from bonus_her.study.preset import read_study

REPO = Path(__file__).resolve().parents[1]
BENCH_HEADER = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"


def write_training(folder: Path, episodes: int, epoch_seconds: list[float], threads: int = 1, parts: int = 1,
                   config: dict | None = None, test_seeds: tuple[int, ...] = ()) -> None:
    """The files of one finished training that the cost and status read (contents beyond
    those are not checked here)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in (Path(MODEL).name, Path(CURVE).name, Path(RUN_RECORD).name):
        (folder / name).write_text("")
    code_parts = [{"from_episode": index * 10} for index in range(parts)]
    (folder / Path(SUMMARY).name).write_text(json.dumps({
        "episodes": episodes, "seconds": sum(epoch_seconds), "threads": [threads], "config": config or {},
        "provenance": {"code_parts": code_parts}}))
    (folder / Path(TIMING).name).write_text("epoch,seconds\n" + "".join(f"{i},{s}\n" for i, s in enumerate(epoch_seconds)))
    for test_seed in test_seeds:
        (folder / "eval").mkdir(exist_ok=True)
        (folder / "eval" / f"test-seed{test_seed}.json").write_text("{}")


def write_benchmark(path: Path, cpu_seconds: float) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(BENCH_HEADER + f"2500.1\t0:41:40\t700\t900\t650\t660\t1\t2\t95.0\t{cpu_seconds}\n")


def test_a_training_in_one_job_costs_its_benchmark_files_cpu_time(tmp_path):
    write_training(tmp_path / "t", 8000, [1000.0, 1500.0])
    write_benchmark(tmp_path / "b.tsv", 2412.5)
    assert cost.training_cost(tmp_path / "t", tmp_path / "b.tsv") == cost.TrainingCost(2412.5, 8000, "benchmark")


def test_a_resumed_or_unbenchmarked_training_costs_its_epochs_wall_seconds_times_threads(tmp_path):
    write_training(tmp_path / "resumed", 8000, [1000.0, 1500.0], threads=2, parts=2)
    write_benchmark(tmp_path / "b.tsv", 300.0)  # its last job only
    assert cost.training_cost(tmp_path / "resumed", tmp_path / "b.tsv") == cost.TrainingCost(5000.0, 8000, "timing.csv")
    write_training(tmp_path / "restored", 8000, [1000.0, 1500.0])
    assert cost.training_cost(tmp_path / "restored", tmp_path / "none.tsv") == cost.TrainingCost(2500.0, 8000,
                                                                                                 "timing.csv")


def test_damaged_files_give_no_cost(tmp_path):
    write_training(tmp_path / "t", 8000, [1000.0])
    (tmp_path / "t" / "timing.csv").write_text("epoch,seconds\n0,inf\n")
    assert cost.training_cost(tmp_path / "t", tmp_path / "none.tsv") is None
    (tmp_path / "b.tsv").write_text(BENCH_HEADER + "1\t0\t1\t1\t1\t1\t1\t1\t1\tnan\n")
    assert cost.benchmark_cpu_seconds(tmp_path / "b.tsv") is None
    (tmp_path / "t" / "train.json").write_text("{damaged")
    assert cost.training_cost(tmp_path / "t", tmp_path / "none.tsv") is None


def test_the_speed_is_measured_over_the_trainings_or_names_the_benchs_figure():
    speed = cost.speed_of([cost.TrainingCost(2400.0, 8000, "benchmark"),
                           cost.TrainingCost(2500.0, 8000, "benchmark"), cost.TrainingCost(2450.0, 8000, "timing.csv")])
    assert speed.core_seconds_per_episode == pytest.approx(7350 / 24000)
    assert speed.basis(8000) == ("0.68 core-hours a training, measured on 3 of this run's finished trainings: "
                                 "2 benchmark files, 1 timing.csv file")
    assert speed.core_hours(64, 8000) == pytest.approx(64 * 2450 / 3600)
    fallback = cost.speed_of([])
    assert fallback.measured == 0 and fallback.core_hours(1, 4100 * 36) == pytest.approx(10.0)
    assert fallback.basis(8000) == cost.BENCH_SOURCE and "bench/throughput.py" in cost.BENCH_SOURCE


@pytest.mark.parametrize(("hours", "shown"), [(0.004, "0.2 core-minutes"), (0.5, "0.50 core-hours"),
                                              (0.0, "0.00 core-hours"), (9.994, "9.99 core-hours"),
                                              (43.6, "44 core-hours"), (1234.4, "1,234 core-hours")])
def test_hours_are_shown_to_a_precision_that_says_something(hours, shown):
    assert cost.format_hours(hours) == shown


def study_root(tmp_path: Path) -> Path:
    """config.yaml and config/study.yaml in a fresh working directory."""
    (tmp_path / "config").mkdir()
    shutil.copy(REPO / "config.yaml", tmp_path / "config.yaml")
    shutil.copy(REPO / "config" / "study.yaml", tmp_path / "config" / "study.yaml")
    return tmp_path


def test_the_cost_line_uses_the_runs_own_trainings_and_is_said_under_an_hour(tmp_path):
    root = study_root(tmp_path)
    study = read_study(root, [root / "config" / "study.yaml"])
    assert cost.cost_line(study, 64, cost.measured_speed(root, study)) == (
        f"run study: 64 trainings to run, 8,000 episodes each: about 35 core-hours ({cost.BENCH_SOURCE})")
    cells = study.cells
    write_training(cell_path(root / "results/study", "cells/{cell}/seed{seed}", cells[0], 100), 8000, [2448.0])
    write_benchmark(cell_path(root / "results/study", TRAIN_BENCHMARK, cells[0], 100), 2412.0)
    write_training(cell_path(root / ARCHIVE / "study", "cells/{cell}/seed{seed}", cells[1], 100), 8000, [2488.0],
                   test_seeds=(1001,))
    speed = cost.measured_speed(root, study)
    assert speed.measured == 2 and speed.core_seconds_per_episode == pytest.approx(4900 / 16000)
    assert cost.cost_line(study, 62, speed) == (
        "run study: 62 trainings to run, 8,000 episodes each: about 42 core-hours (0.68 core-hours a training, "
        "measured on 2 of this run's finished trainings: 1 benchmark file, 1 timing.csv file)")
    assert cost.cost_line(study, 1, speed).startswith("run study: 1 training to run, 8,000 episodes each: about "
                                                      "0.68 core-hours (")


def test_an_archived_training_costs_its_archived_benchmark_as_where_it_trained(tmp_path):
    """Wall seconds on a shared machine are not CPU time: a training counted from the archive
    alone (another machine, not restored) costs what it cost where it trained."""
    root = study_root(tmp_path)
    study = read_study(root, [root / "config" / "study.yaml"])
    archive = root / ARCHIVE / "study"
    write_training(cell_path(archive, "cells/{cell}/seed{seed}", study.cells[0], 100), 8000, [4700.0],
                   test_seeds=(1001,))
    write_benchmark(cell_path(archive, TRAIN_BENCHMARK, study.cells[0], 100), 2630.0)
    assert cost.training_costs(root, study) == {(study.cells[0].label, 100): cost.TrainingCost(2630.0, 8000, "benchmark")}


def test_status_shows_block_1s_trainings_trained_evaluated_archived_and_their_core_hours(tmp_path, capsys):
    root = study_root(tmp_path)
    study = read_study(root, [root / "config" / "study.yaml"])
    results, archive = root / "results/study", root / ARCHIVE / "study"
    reference = next(cell for cell in study.cells if cell.label == "100:0:REF")
    settings = study.training.to_dict()
    # Seed 100 of the reference: trained and evaluated here, and archived; seed 101: trained,
    # 2 of 5 evaluations; seed 102: archived only (trained elsewhere, not restored).
    for folder in (results, archive):
        write_training(cell_path(folder, "cells/{cell}/seed{seed}", reference, 100), 8000, [2400.0], config=settings,
                       test_seeds=study.test_seeds)
    write_benchmark(cell_path(results, TRAIN_BENCHMARK, reference, 100), 2376.0)
    write_training(cell_path(results, "cells/{cell}/seed{seed}", reference, 101), 8000, [2520.0], config=settings,
                   test_seeds=study.test_seeds[:2])
    write_training(cell_path(archive, "cells/{cell}/seed{seed}", reference, 102), 8000, [2460.0], config=settings,
                   test_seeds=study.test_seeds)
    assert not cli.main(["status", "--root", str(root), "--configfile", str(root / "config" / "study.yaml"), "--summary",
                         "--cores", "2"])
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "1 finished, 1 trained, 0 in progress, 62 pending, 0 incomplete of 64 trainings"
    used = (2376.0 + 2520.0 + 2460.0) / 3600
    per_training = (2376.0 + 2520.0 + 2460.0) / 3 / 3600
    basis = f"{per_training:.2f} core-hours a training, measured on 3 of this run's finished trainings: 1 benchmark file, 2 timing.csv files"
    assert out[2] == (f"block 1 (seeds 100-115, 64 trainings): 3 trained, 2 evaluated, 2 archived under "
                      f"validation/study/study; {used:.2f} core-hours used, about {61 * per_training:.0f} core-hours left "
                      f"({basis})")
    left = 62 * 8000 * (2376.0 + 2520.0 + 2460.0) / 24000 / 3600  # seed 102 is not in results: the pipeline retrains it
    assert out[3] == (f"time left: about {left:.0f} core-hours of training ({left / 2:.2f} h on 2 cores; {basis}); "
                      "next: bonus-her restore study, then .venv/bin/snakemake --cores 2 --configfile config/study.yaml")


def test_a_study_without_a_design_shows_no_block(tmp_path, capsys):
    root = study_root(tmp_path)
    config = yaml.safe_load((root / "config" / "study.yaml").read_text())
    del config["design"]
    (root / "config" / "plain.yaml").write_text(yaml.safe_dump(config))
    assert not cli.main(["status", "--root", str(root), "--configfile", str(root / "config" / "plain.yaml"), "--summary"])
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 and not any(line.startswith("block") for line in out)
    assert cost.block_lines(root, read_study(root, [root / "config" / "plain.yaml"]), {}) == []


def test_a_study_of_two_blocks_shows_each(tmp_path):
    root = study_root(tmp_path)
    config = yaml.safe_load((root / "config" / "study.yaml").read_text())
    config["train_seeds"] = list(range(100, 132))
    (root / "config" / "two.yaml").write_text(yaml.safe_dump(config))
    study = read_study(root, [root / "config" / "two.yaml"])
    states = {(cell.label, seed): "pending" for cell in study.cells for seed in study.train_seeds}
    lines = cost.block_lines(root, study, states)
    assert [line.split(":")[0] for line in lines] == ["block 1 (seeds 100-115, 64 trainings)",
                                                     "block 2 (seeds 116-131, 64 trainings)"]


@pytest.mark.slow
def test_a_dry_run_states_its_cost_under_one_core_hour_and_from_its_own_trainings(tmp_path):
    from pipeline_helpers import snakemake, workdir

    cwd = workdir(tmp_path / "run")
    fresh = snakemake(cwd, "-n", "--configfile", "config/tiny.yaml")
    assert fresh.returncode == 0, fresh.stderr[-2000:]
    assert (f"bonus-her: run tiny: 3 trainings to run, 16 episodes each: about 0.2 core-minutes ({cost.BENCH_SOURCE})"
            in fresh.stderr.splitlines())
    study = read_study(cwd, [cwd / "config" / "tiny.yaml"])
    write_training(cell_path(cwd / "results/tiny", "cells/{cell}/seed{seed}", study.cells[0], 0), 16, [6.0],
                   config=study.training.to_dict())
    measured = snakemake(cwd, "-n", "--configfile", "config/tiny.yaml")
    assert ("bonus-her: run tiny: 2 trainings to run, 16 episodes each: about 0.2 core-minutes (0.1 core-minutes "
            "a training, measured on 1 of this run's finished trainings: 1 timing.csv file)" in measured.stderr.splitlines())
