"""Aggregation with the training seed as the unit: a made-up results tree, numbers by hand."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import output_columns
import pandas as pd
import pytest

from bonus_her.analysis import aggregate, stats
from bonus_her.analysis.expected import StudyPlan
from bonus_her.analysis.results import ResultFileError, read_run_record, run_record, write_run_record
from bonus_her.common.errors import UserError
from bonus_her.common.frames import write_csv
from bonus_her.files.run_files import CURVE_COLUMNS
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.study.layout import CURVE, EVALUATION, MODEL, SUMMARY, cell_path

CELLS = (Cell.parse("50:-1:B"), Cell.parse("100:0:REF"))
SEEDS = (0, 1, 2)
TEST_SEEDS = (1001, 1002)
# Per (cell, seed): successes out of 10 episodes on each test seed.
SUCCESSES = {("50:-1:B", 0): (3, 5), ("50:-1:B", 1): (4, 4), ("50:-1:B", 2): (10, 9),
             ("100:0:REF", 0): (8, 6), ("100:0:REF", 1): (7, 9), ("100:0:REF", 2): (10, 10)}
# Per-epoch test success of every run of a cell (episodes 100, 200, ...).
CURVES = {"50:-1:B": [0.1, 0.9, 0.1, 0.1, 0.1, 0.5, 0.6, 0.7, 0.8, 0.8],
          "100:0:REF": [0.2, 0.4, 0.6, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8]}
STAGES = {"NG": {"steps": 800, "reward_sum": -800.0 - 200.0, "bonus_steps": 200},
          "G": {"steps": 200, "reward_sum": -100.0, "bonus_steps": 100}}
REPLAY = {"original/NG": {"transitions": 50, "reward_sum": -75.0, "bonus_transitions": 25, "drawn_transitions": 25},
          "original/G": {"transitions": 10, "reward_sum": -5.0, "bonus_transitions": 5, "drawn_transitions": 5},
          "relabelled/NG": {"transitions": 40, "reward_sum": -40.0, "bonus_transitions": 0, "drawn_transitions": 20},
          "relabelled/G": {"transitions": 60, "reward_sum": 0.0, "bonus_transitions": 0, "drawn_transitions": 31}}


def _write(path: Path, content: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(content)


# One episode per cycle and 100 cycles per epoch: the budget of 1000 episodes is 10 epochs.
CONFIG = TrainConfig(env_id="FetchReach-v4", horizon=50, episodes=1000, n_workers=1, rollouts_per_worker=1,
                     n_cycles=100, n_batches=1, buffer_size=50)
PLAN = StudyPlan(CONFIG, TEST_SEEDS, 10)


def _records(results: Path, seeds=SEEDS, cells=CELLS) -> aggregate.Runs:
    return aggregate.Runs([
        run_record(cell, seed, cell_path(results, SUMMARY, cell, seed), cell_path(results, CURVE, cell, seed),
                   cell_path(results, MODEL, cell, seed),
                   {test_seed: cell_path(results, EVALUATION, cell, seed, test_seed=test_seed) for test_seed in TEST_SEEDS},
                   PLAN)
        for cell in cells for seed in seeds
    ])


@pytest.fixture
def results(tmp_path: Path) -> Path:
    for cell in CELLS:
        for seed in SEEDS:
            summary = {"cell": cell.label, "seed": seed, "env": "FetchReach-v4", "config": CONFIG.to_dict(),
                       "config_sha256": CONFIG.sha256(), "train_reward": -10.0 - seed,
                       "train_success_rate": 0.1 * seed, "episodes": 1000, "updates": 1000, "epochs": 10,
                       "seconds": 1.0, "device": "cpu", "stage_rewards": STAGES, "replay_rewards": REPLAY}
            _write(cell_path(tmp_path, SUMMARY, cell, seed), json.dumps(summary))
            model = f"the model of {cell.label} seed {seed}"
            _write(cell_path(tmp_path, MODEL, cell, seed), model)
            # The epochs' train results average to the run's (the collect step checks that they do).
            rows = [f"{epoch},{100 * (epoch + 1)},{100 * (epoch + 1)},{-10.0 - seed},{0.1 * seed},-20.0,{value}"
                    for epoch, value in enumerate(CURVES[cell.label])]
            _write(cell_path(tmp_path, CURVE, cell, seed), "\n".join([",".join(CURVE_COLUMNS), *rows]) + "\n")
            for test_seed, count in zip(TEST_SEEDS, SUCCESSES[cell.label, seed]):
                successes = [1] * count + [0] * (10 - count)
                returns = [-10.0] * count + [-50.0] * (10 - count)
                _write(cell_path(tmp_path, EVALUATION, cell, seed, test_seed=test_seed), json.dumps({
                    "cell": cell.label, "train_seed": seed, "seed": test_seed, "returns": returns,
                    "episodes": 10, "env": "FetchReach-v4", "horizon": 50,
                    "test_reward": sum(returns) / 10, "test_success_rate": count / 10, "successes": successes,
                    "model_sha256": hashlib.sha256(model.encode()).hexdigest(), "config_sha256": CONFIG.sha256()}))
    return tmp_path


def _tables(results: Path, seeds=SEEDS, cells=CELLS) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    runs = _records(results, seeds, cells)
    curves = aggregate.collect_curves(runs)
    evaluations = aggregate.collect_evaluations(runs)
    per_seed = aggregate.build_seeds(runs, curves, evaluations)
    return evaluations, per_seed, aggregate.build_table(runs, per_seed, evaluations)


def test_each_training_seed_pools_all_its_test_episodes(results: Path) -> None:
    evaluations, seeds, _ = _tables(results)
    assert evaluations[["test_episodes", "test_successes"]].iloc[0].tolist() == [10, 3]
    assert tuple(seeds.columns) == output_columns.SEEDS
    run = seeds.set_index(["cell", "train_seed"]).loc[("50:-1:B", 0)]
    assert (run["test_episodes"], run["test_successes"], run["test_success"]) == (20, 8, 0.4)
    assert run["test_reward"] == pytest.approx((8 * -10 + 12 * -50) / 20)
    assert run["auc_test_success"] == pytest.approx(np.mean(CURVES["50:-1:B"]))


def test_speed_counts_only_a_running_mean_that_stays_above(results: Path) -> None:
    _, seeds, _ = _tables(results)
    reference = np.mean([(8 + 6) / 20, (7 + 9) / 20, 1.0])
    runs = seeds.set_index("cell")
    # Half the reference (0.433): the lucky 0.9 at epoch 2 does not count; the running mean
    # over 5 points stays above from episode 900 on. 90% (0.78) is never reached.
    expected, _ = stats.episodes_to_reach(np.array(CURVES["50:-1:B"]), np.arange(100, 1100, 100), 0.5 * reference, 5)
    assert float(expected) == 900
    assert (runs.loc["50:-1:B", "episodes_to_50"] == 900).all() and (runs.loc["50:-1:B", "reached_50"] == 1).all()
    assert (runs.loc["50:-1:B", "episodes_to_90"] == 1000).all() and (runs.loc["50:-1:B", "reached_90"] == 0).all()


def test_a_later_block_leaves_the_first_blocks_rows_as_they_were(results: Path) -> None:
    """A sequential study's speed levels come from its first block's reference (level_seeds):
    the rows of seeds 0 and 1 do not change when seed 2, whose reference succeeds every time,
    joins them. Levels from every seed present would move them, so this can tell the two apart."""
    _, first_block, _ = _tables(results, seeds=(0, 1))
    runs = _records(results)
    curves, evaluations = aggregate.collect_curves(runs), aggregate.collect_evaluations(runs)
    both = aggregate.build_seeds(runs, curves, evaluations, level_seeds=(0, 1))
    earlier = both[both["train_seed"].isin([0, 1])].sort_values(["cell", "train_seed"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(earlier, first_block.sort_values(["cell", "train_seed"]).reset_index(drop=True))
    moved = aggregate.build_seeds(runs, curves, evaluations)
    moved = moved[moved["train_seed"].isin([0, 1])].sort_values(["cell", "train_seed"]).reset_index(drop=True)
    assert not moved["episodes_to_90"].equals(earlier["episodes_to_90"])


def test_realised_pressure_is_the_bonus_received_per_training_step(results: Path) -> None:
    _, seeds, _ = _tables(results)
    # Bonus: -200 on NG steps, -100 on G steps, over 1000 steps.
    np.testing.assert_allclose(seeds["realised_pressure"], 0.3)


def test_cell_intervals_run_over_training_seeds(results: Path) -> None:
    _, seeds, table = _tables(results)
    assert tuple(table.columns) == output_columns.TABLE
    row = table.set_index("cell").loc["50:-1:B"]
    per_seed = np.array([0.4, 0.4, 0.95])
    assert row["test_success_mean"] == pytest.approx(per_seed.mean())
    assert row["seed_sd_success"] == pytest.approx(per_seed.std(ddof=1))
    floor = np.mean(stats.evaluation_variance(np.array([8, 8, 19]), np.array([20, 20, 20])))
    low, high = stats.t_interval(per_seed, floor)
    assert (row["test_success_ci_low"], row["test_success_ci_high"]) == pytest.approx((float(low), float(high)))
    wilson = stats.wilson_interval(35, 60)
    assert (row["test_success_wilson_low"], row["test_success_wilson_high"]) == pytest.approx(wilson)
    assert (row["env"], row["horizon"], row["episodes"], row["train_seeds"], row["test_episodes"]) == (
        "FetchReach-v4", 50, 1000, 3, 60)
    assert row["episodes_to_50"] == 900 and row["reached_50"] == 1.0
    assert math.isnan(row["episodes_to_90"]) and row["reached_90"] == 0.0


def test_one_training_seed_per_cell_gives_the_cells_own_numbers(results: Path) -> None:
    """The paper's design: every column of a cell comes from its one run."""
    _, _, table = _tables(results, seeds=(2,))
    row = table.set_index("cell").loc["50:-1:B"]
    assert (row["env"], row["horizon"], row["episodes"], row["train_seeds"], row["test_episodes"]) == (
        "FetchReach-v4", 50, 1000, 1, 20)
    assert row["test_success_mean"] == pytest.approx(0.95) and row["train_reward"] == pytest.approx(-12.0)


# A warning is an output too: it lands in the aggregate job's log.
@pytest.mark.filterwarnings("error")
def test_without_the_reference_cell_no_speed_is_given(results: Path) -> None:
    """Speed is measured against plain HER's final success: a study without it has none, and
    says nothing of it (no Kaplan-Meier median is taken of the missing times)."""
    _, seeds, table = _tables(results, cells=CELLS[:1])
    speed_columns = [f"{name}_{percent}" for name in ("episodes_to", "reached") for percent in (50, 90)]
    assert seeds[speed_columns].isna().all().all() and table[speed_columns].isna().all().all()
    assert seeds["test_success"].notna().all() and table["test_success_mean"].notna().all()


def _fail_the_reference(results: Path) -> None:
    """Rewrite every evaluation of the reference as all failures (its curve stays as it was)."""
    reference = Cell.parse("100:0:REF")
    for seed in SEEDS:
        for test_seed in TEST_SEEDS:
            path = cell_path(results, EVALUATION, reference, seed, test_seed=test_seed)
            evaluation = json.loads(path.read_text())
            evaluation.update(successes=[0] * 10, returns=[-50.0] * 10, test_reward=-50.0, test_success_rate=0.0)
            path.write_text(json.dumps(evaluation))


def test_a_reference_that_never_succeeds_gives_no_speed(results: Path) -> None:
    """Half of a success of 0 is 0, which every curve is at from its first point: no level,
    so no speed, rather than every cell reaching it at once."""
    _fail_the_reference(results)
    evaluations, seeds, table = _tables(results)
    speed_columns = [f"{name}_{percent}" for name in ("episodes_to", "reached") for percent in (50, 90)]
    assert seeds[speed_columns].isna().all().all() and table[speed_columns].isna().all().all()
    assert seeds["auc_test_success"].notna().all()
    assert "final test success is 0.000" in aggregate.speed_undefined(aggregate.reference_level(evaluations))


def test_why_a_speed_is_undefined_is_said(results: Path) -> None:
    assert aggregate.speed_undefined(0.42) == ""
    assert "no reference cell" in aggregate.speed_undefined(math.nan)
    assert "final test success is 0.000" in aggregate.speed_undefined(0.0)


def test_the_aggregate_log_warns_when_no_speed_is_measured(results: Path, tmp_path: Path, capsys) -> None:
    _fail_the_reference(results)
    runs = _records(results)
    records = []
    for index, record in enumerate(runs.records.values()):
        records.append(tmp_path / f"run{index}.json")
        write_run_record(record, records[-1])
    names = ("curves", "evaluations", "seeds", "stage_rewards", "table", "timing", "provenance")
    aggregate.aggregate_run(records, {name: tmp_path / f"{name}.csv" for name in names})
    assert "warning: no learning speed" in capsys.readouterr().out
    assert pd.read_csv(tmp_path / "table.csv")["episodes_to_50"].isna().all()


def test_runs_list_each_cells_own_seeds_in_order() -> None:
    runs = aggregate.Runs([{"cell": "50:-1:B", "seed": 4}, {"cell": "100:0:REF", "seed": 1},
                           {"cell": "50:-1:B", "seed": 0}])
    assert runs.seeds(Cell.parse("50:-1:B")) == [4, 0] and runs.seeds(Cell.parse("100:0:REF")) == [1]
    assert runs.cell_id(Cell.parse("100:0:REF")) == 2


def test_a_run_without_steps_has_no_realised_pressure() -> None:
    empty = {"NG": {"steps": 0, "reward_sum": 0.0, "bonus_steps": 0}, "G": {"steps": 0, "reward_sum": 0.0,
                                                                            "bonus_steps": 0}}
    assert math.isnan(aggregate.realised_pressure(empty))


def test_no_interval_below_the_minimum_of_seeds(results: Path) -> None:
    _, _, table = _tables(results, seeds=(0, 1))
    assert table["test_success_ci_low"].isna().all() and table["test_success_wilson_low"].notna().all()


def test_stage_rewards_hold_rollout_and_replay_rows(results: Path) -> None:
    stage_rewards = aggregate.collect_stage_rewards(_records(results))
    assert tuple(stage_rewards.columns) == output_columns.STAGE_REWARDS
    per_run = stage_rewards.groupby(["cell", "train_seed"]).size()
    assert per_run.loc[("100:0:REF", 0)] == 6 and per_run.loc[("100:0:REF", 2)] == 6
    replay = stage_rewards[(stage_rewards["source"] == "replay") & (stage_rewards["train_seed"] == 0)]
    row = replay[(replay["cell"] == "50:-1:B") & (replay["goal"] == "relabelled") & (replay["stage"] == "G")].iloc[0]
    assert (row["steps"], row["bonus_steps"], row["drawn_steps"]) == (60, 0, 31)
    assert stage_rewards.loc[stage_rewards["source"] == "rollout", "drawn_steps"].isna().all()


def test_tables_are_byte_identical_twice(results: Path, tmp_path: Path) -> None:
    texts = []
    for name in ("first.csv", "second.csv"):
        _, seeds, table = _tables(results)
        write_csv(pd.concat([seeds, table], axis=1), tmp_path / name)
        texts.append((tmp_path / name).read_bytes())
    assert texts[0] == texts[1]


def test_a_run_record_changed_after_collect_run_is_refused(results: Path, tmp_path: Path) -> None:
    record = next(iter(_records(results).records.values()))
    path = tmp_path / "run.json"
    write_run_record(record, path)
    assert read_run_record(path) == record
    edited = json.loads(path.read_text())
    edited["evaluations"][0]["test_success_rate"] = 1.0
    path.write_text(json.dumps(edited))
    with pytest.raises(ResultFileError, match="does not match its checksum.*--forcerun"):
        read_run_record(path)
    del edited["sha256"]
    path.write_text(json.dumps(edited))
    with pytest.raises(ResultFileError, match="checksum"):
        read_run_record(path)


def test_two_records_of_one_cell_and_seed_are_refused(results: Path) -> None:
    record = next(iter(_records(results).records.values()))
    with pytest.raises(UserError, match=f"two run records of cell {record['cell']} seed {record['seed']}"):
        aggregate.Runs([record, dict(record)])
