"""Result files that are intact but not sensible: each is refused where it is read, in one line.

A run record's checksum proves that nothing changed it since collect_run wrote it, but anyone
can recompute one; so the record's numbers are checked again when aggregate reads it. The
per-seed files are checked against each other and against the study when collect_run reads
them: the evaluation's env, horizon and episode count, the curve against the summary.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from bonus_her.analysis.results import ResultFileError, _record_digest, read_run_record, run_record, write_run_record
from bonus_her.files.run_files import CURVE_COLUMNS
from bonus_her.study.cells import Cell

CELL = Cell.parse("50:-1:B")
HORIZON, TEST_EPISODES = 10, 4
REPLAY = {key: {"transitions": 10, "reward_sum": -5.0, "bonus_transitions": 2, "drawn_transitions": 3}
          for key in ("original/NG", "original/G", "relabelled/NG", "relabelled/G")}
STAGES = {"NG": {"steps": 300, "reward_sum": -400.0, "bonus_steps": 100},
          "G": {"steps": 100, "reward_sum": 0.0, "bonus_steps": 0}}


def write_run(directory: Path, summary_change=None, evaluation_change=None) -> dict:
    """One (cell, seed)'s files, consistent unless a change is given; returns their paths."""
    directory.mkdir(parents=True, exist_ok=True)
    curve = [(0, 20, 10, -9.0, 0.25, -8.0, 0.5), (1, 40, 20, -7.0, 0.75, -6.0, 0.75)]
    summary = {"cell": CELL.label, "seed": 0, "env": "FetchReach-v4", "config": {"horizon": HORIZON},
               "train_reward": -8.0, "train_success_rate": 0.5, "episodes": 40, "seconds": 0.5, "device": "cpu",
               "stage_rewards": STAGES, "replay_rewards": REPLAY}
    if summary_change:
        summary_change(summary)
    (directory / "train.json").write_text(json.dumps(summary))
    (directory / "curve.csv").write_text("\n".join([",".join(CURVE_COLUMNS), *(",".join(map(str, row)) for row in curve)]) + "\n")
    evaluation = {"cell": CELL.label, "train_seed": 0, "seed": 1001, "env": "FetchReach-v4", "horizon": HORIZON,
                  "episodes": TEST_EPISODES, "returns": [-10.0, -3.0, -2.0, 0.0], "successes": [0, 1, 1, 1],
                  "test_reward": -3.75, "test_success_rate": 0.75}
    if evaluation_change:
        evaluation_change(evaluation)
    (directory / "eval.json").write_text(json.dumps(evaluation))
    return {"summary": directory / "train.json", "curve": directory / "curve.csv",
            "model": directory / "model.safetensors", "evaluations": {1001: directory / "eval.json"}}


def record_of(paths: dict) -> dict:
    return run_record(CELL, 0, paths["summary"], paths["curve"], paths["model"], paths["evaluations"],
                      test_episodes=TEST_EPISODES)


def test_consistent_files_give_a_record(tmp_path):
    record = record_of(write_run(tmp_path))
    assert record["evaluations"][0]["successes"] == 3
    write_run_record(record, tmp_path / "run.json")
    assert read_run_record(tmp_path / "run.json") == record


def set_key(key, value):
    def change(mapping):
        mapping[key] = value
    return change


def mean_of(returns):
    def change(evaluation):
        evaluation["returns"] = returns
        evaluation["test_reward"] = sum(returns) / len(returns)
    return change


def one_episode(evaluation):
    evaluation.update(episodes=1, returns=[-2.0], successes=[1], test_reward=-2.0, test_success_rate=1.0)


@pytest.mark.parametrize(("evaluation_change", "message"), [
    (one_episode, "'episodes' = 1 where 4 belongs"),
    (set_key("env", "FetchPush-v4"), "'env' = 'FetchPush-v4' where 'FetchReach-v4' belongs"),
    (set_key("horizon", 50), "'horizon' = 50 where 10 belongs"),
    (set_key("episodes", 3), "'episodes' = 3 where 4 belongs"),
    (mean_of([-10.0, -3.0, -2.0, -11.0]), "a return that is not a finite number in [-10, 0]"),
    (mean_of([-10.0, -3.0, -2.0, 0.5]), "a return that is not a finite number in [-10, 0]"),
], ids=["one-episode", "other-env", "other-horizon", "episodes-miscounted", "below-horizon", "positive-return"])
def test_an_evaluation_that_does_not_fit_its_run_or_study_is_refused(tmp_path, evaluation_change, message):
    paths = write_run(tmp_path, evaluation_change=evaluation_change)
    with pytest.raises(ResultFileError, match="eval.json") as error:
        record_of(paths)
    assert message in str(error.value) and "--forcerun" in str(error.value)


@pytest.mark.parametrize(("summary_change", "message"), [
    (set_key("train_success_rate", 1.0), "'train_success_rate' = 1.0, but its learning curve's epochs give 0.5"),
    (set_key("train_reward", -2.0), "'train_reward' = -2.0, but its learning curve's epochs give -8"),
    (set_key("episodes", 10**400), "not an integer in"),
], ids=["success-against-curve", "reward-against-curve", "400-digit-episodes"])
def test_a_summary_that_contradicts_its_curve_is_refused(tmp_path, summary_change, message):
    with pytest.raises(ResultFileError, match="train.json") as error:
        record_of(write_run(tmp_path, summary_change=summary_change))
    assert message in str(error.value)
    assert len(str(error.value)) < 400


def forge_record(path: Path, change) -> None:
    """Change a written run record and recompute its checksum, as anyone can."""
    record = json.loads(path.read_text())
    record.pop("sha256")
    change(record)
    path.write_text(json.dumps({**record, "sha256": _record_digest(record)}))


def evaluation_of(record):
    return record["evaluations"][0]


@pytest.mark.parametrize(("change", "message"), [
    (lambda r: evaluation_of(r).update(successes=5, episodes=2), "successes"),
    (lambda r: r.update(train_reward=math.nan), "train_reward"),
    (lambda r: r.update(train_success_rate=1.5), "train_success_rate"),
    (lambda r: r.update(train_success_rate=1.0), "learning curve's epochs give 0.5"),
    (lambda r: evaluation_of(r).update(test_success_rate=0.5), "not its 3 successes in 4"),
    (lambda r: evaluation_of(r).update(test_reward=-11.0), "test_reward"),
    (lambda r: r["curve"][1].update(test_success_rate=2.0), "curve[1].'test_success_rate'"),
    (lambda r: r["curve"][1].update(episodes=10), "curve point 1 out of order"),
    (lambda r: r.update(seed=2**70), "'seed'"),
    (lambda r: r.update(cell="not a cell"), "not a cell label"),
    (lambda r: r.update(evaluations=[]), "no evaluations"),
    (lambda r: r["stage_rewards"]["NG"].update(bonus_steps=10**6), "more bonus steps than steps"),
    (lambda r: r.update(seed=2**32), "'seed' = 4294967296"),
    (lambda r: r.update(env=5), "env or device that is not a string"),
    (lambda r: r.update(device=None), "env or device that is not a string"),
    (lambda r: r.update(horizon=0), "'horizon' = 0"),
    (lambda r: r.update(horizon=10_001), "'horizon' = 10001"),
    (lambda r: r.update(episodes=0), "'episodes' = 0"),
    (lambda r: r.update(episodes=2**31), "'episodes' = 2147483648"),
    (lambda r: r.update(train_success_rate=1.0000001), "'train_success_rate' = 1.0000001"),
    (lambda r: r.update(seconds=-1.0), "'seconds' = -1.0"),
    (lambda r: r.update(curve=[]), "no learning curve"),
    (lambda r: r["curve"][0].pop("updates"), "malformed curve point 0"),
    (lambda r: r["curve"][0].update(test_success_rate=-0.01), "curve[0].'test_success_rate' = -0.01"),
    (lambda r: r["curve"][0].update(train_reward=math.inf), "curve[0].'train_reward'"),
    (lambda r: r["curve"][1].update(epoch=2), "curve point 1 out of order"),
    (lambda r: r["curve"][1].update(updates=5), "curve point 1 out of order"),
    (lambda r: evaluation_of(r).update(episodes=0), "evaluations[0].'episodes' = 0"),
    (lambda r: evaluation_of(r).update(test_seed=2**32), "evaluations[0].'test_seed'"),
    (lambda r: evaluation_of(r).update(test_reward=0.5), "evaluations[0].'test_reward' = 0.5"),
], ids=["5-of-2", "nan-train-reward", "rate-above-1", "rate-against-curve", "rate-against-count",
        "reward-below-horizon", "curve-rate", "curve-order", "70-bit-seed", "cell", "no-evaluations", "stage-counts",
        "33-bit-seed", "env-not-text", "device-not-text", "horizon-0", "horizon-too-long", "episodes-0",
        "episodes-too-many", "rate-just-above-1", "negative-seconds", "no-curve", "curve-point-key", "curve-rate-below-0",
        "curve-reward-inf", "curve-epoch", "curve-updates-fall", "evaluation-no-episodes", "test-seed-33-bit",
        "test-reward-positive"])
def test_a_forged_run_record_with_a_recomputed_checksum_is_refused(tmp_path, change, message):
    path = tmp_path / "run.json"
    write_run_record(record_of(write_run(tmp_path / "files")), path)
    forge_record(path, change)
    with pytest.raises(ResultFileError, match="run.json") as error:
        read_run_record(path)
    assert message in str(error.value) and "--forcerun" in str(error.value)


def test_two_records_of_one_run_are_refused_naming_both_files(tmp_path):
    from bonus_her.analysis.results import check_run_records

    record = record_of(write_run(tmp_path / "files"))
    first, second = tmp_path / "a" / "run.json", tmp_path / "b" / "run.json"
    for path in (first, second):
        path.parent.mkdir()
        write_run_record(record, path)
    with pytest.raises(ResultFileError, match="second run record of cell 50:-1:B seed 0") as error:
        check_run_records([first, second], tmp_path / "checked.json")
    assert str(first) in str(error.value) and str(second) in str(error.value)
    assert not (tmp_path / "checked.json").exists()
    check_run_records([first], tmp_path / "checked.json")
    assert json.loads((tmp_path / "checked.json").read_text())[0]["run"] == str(first)
