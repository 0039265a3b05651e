"""Result files that are intact but not sensible: each is refused where it is read, in one line.

A run record's checksum proves that nothing changed it since collect_run wrote it, but anyone
can recompute one; so the record's numbers are checked again when aggregate reads it. The
per-seed files are checked against each other and against the study when collect_run reads
them: the evaluation's env, horizon and episode count, the curve against the summary.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from pathlib import Path

import pytest

from bonus_her.analysis.checker import short
from bonus_her.analysis.expected import StudyPlan
from bonus_her.analysis.results import (
    ResultFileError, _record_digest, check_run_records, read_run_record, run_record, write_run_record,
)
from bonus_her.files.run_files import CURVE_COLUMNS
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.training.outputs import first_code_version
from bonus_her.training.provenance import code_version, provenance

CELL = Cell.parse("50:-1:B")
HORIZON, TEST_EPISODES = 10, 4
# 2 episodes per cycle and 10 cycles per epoch: a budget of 40 episodes is 2 epochs of 20
# episodes and 10 updates each.
CONFIG = TrainConfig(env_id="FetchReach-v4", horizon=HORIZON, episodes=40, n_workers=1, rollouts_per_worker=2,
                     n_cycles=10, n_batches=1, buffer_size=HORIZON)
PLAN = StudyPlan(CONFIG, (1001,), TEST_EPISODES)
MODEL_BYTES = b"the bytes of a model file"
MODEL_SHA256 = hashlib.sha256(MODEL_BYTES).hexdigest()
REPLAY = {key: {"transitions": 10, "reward_sum": -5.0, "bonus_transitions": 2, "drawn_transitions": 3}
          for key in ("original/NG", "original/G", "relabelled/NG", "relabelled/G")}
STAGES = {"NG": {"steps": 300, "reward_sum": -400.0, "bonus_steps": 100},
          "G": {"steps": 100, "reward_sum": 0.0, "bonus_steps": 0}}


CURVE = [(0, 20, 10, -9.0, 0.25, -8.0, 0.5), (1, 40, 20, -7.0, 0.75, -6.0, 0.75)]


def curve_text(rows: list[tuple]) -> str:
    return "\n".join([",".join(CURVE_COLUMNS), *(",".join(map(str, row)) for row in rows)]) + "\n"


def write_run(directory: Path, summary_change=None, evaluation_change=None, curve: str | None = None,
              config: TrainConfig = CONFIG) -> dict:
    """One (cell, seed)'s files, consistent with each other and the study unless a change is
    given; returns their paths."""
    directory.mkdir(parents=True, exist_ok=True)
    summary = {"cell": CELL.label, "seed": 0, "env": "FetchReach-v4", "config": config.to_dict(),
               "config_sha256": config.sha256(), "train_reward": -8.0, "train_success_rate": 0.5, "episodes": 40,
               "updates": 20, "epochs": 2, "seconds": 0.5, "device": "cpu", "stage_rewards": copy.deepcopy(STAGES),
               "replay_rewards": copy.deepcopy(REPLAY)}
    if summary_change:
        summary_change(summary)
    (directory / "train.json").write_text(json.dumps(summary))
    (directory / "curve.csv").write_text(curve_text(CURVE) if curve is None else curve)
    (directory / "model.safetensors").write_bytes(MODEL_BYTES)
    evaluation = {"cell": CELL.label, "train_seed": 0, "seed": 1001, "env": "FetchReach-v4", "horizon": HORIZON,
                  "episodes": TEST_EPISODES, "returns": [-10.0, -3.0, -2.0, 0.0], "successes": [0, 1, 1, 1],
                  "test_reward": -3.75, "test_success_rate": 0.75, "model_sha256": MODEL_SHA256,
                  "config_sha256": config.sha256()}
    if evaluation_change:
        evaluation_change(evaluation)
    (directory / "eval.json").write_text(json.dumps(evaluation))
    return {"summary": directory / "train.json", "curve": directory / "curve.csv",
            "model": directory / "model.safetensors", "evaluations": {1001: directory / "eval.json"}}


def record_of(paths: dict, plan: StudyPlan = PLAN) -> dict:
    return run_record(CELL, 0, paths["summary"], paths["curve"], paths["model"], paths["evaluations"], plan)


def test_consistent_files_give_a_record(tmp_path):
    record = record_of(write_run(tmp_path))
    assert record["evaluations"][0]["successes"] == 3
    # A train.json without provenance gives an empty one: aggregate looks its fields up with .get.
    assert record["provenance"] == {}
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


def test_a_record_in_another_cells_folder_is_refused_naming_it_wherever_it_comes(tmp_path):
    """A record relabelled to collide with another cell's: it is the file blamed, before or
    after the genuine one, and rebuilding it from its folder's files mends the run."""
    genuine, relabelled = tmp_path / "a" / "run.json", tmp_path / "b" / "run.json"
    other = Cell.parse("100:0:REF")
    for path in (genuine, relabelled):
        path.parent.mkdir()
        write_run_record(record_of(write_run(tmp_path / "files")), path)
    for runs in ([(genuine, CELL, 0), (relabelled, other, 0)], [(relabelled, other, 0), (genuine, CELL, 0)]):
        with pytest.raises(ResultFileError) as error:
            check_run_records(runs, PLAN, tmp_path / "checked.json")
        assert str(error.value) == (f"{relabelled} has 'cell' = '50:-1:B' where '100:0:REF' belongs (the cell of its "
                                    f"folder); {REBUILD.format(path=relabelled)}")
    assert not (tmp_path / "checked.json").exists()
    check_run_records([(genuine, CELL, 0)], PLAN, tmp_path / "checked.json")
    assert json.loads((tmp_path / "checked.json").read_text())[0]["run"] == str(genuine)


# ---- the exact line each refusal prints: what is wrong, where in the file, and the command ----

RETRAIN = "retrain that cell: rerun your snakemake command with --forcerun {model}"
REBUILD = "rebuild it: rerun your snakemake command with --forcerun {path}"
MAX_COUNT = 2**62  # the largest count a result file may hold


def refusal_of(paths: dict) -> str:
    with pytest.raises(ResultFileError) as error:
        record_of(paths)
    return str(error.value)


def drop(*keys: str):
    """A change that deletes the key at the end of the path `keys`."""
    def change(mapping):
        for key in keys[:-1]:
            mapping = mapping[key]
        del mapping[keys[-1]]
    return change


def nested(*keys: str, value):
    def change(mapping):
        for key in keys[:-1]:
            mapping = mapping[key]
        mapping[keys[-1]] = value
    return change


@pytest.mark.parametrize(("summary_change", "problem"), [
    (set_key("seed", 1), "has 'seed' = 1 where 0 belongs (it is another run's file)"),
    (drop("env"), "has no 'env'"),
    (set_key("env", 5), "has an env or device that is not a string"),
    (nested("config", "horizon", value=0), "has config.'horizon' = 0, not an integer in [1, 10000]"),
    (set_key("episodes", 0), "has 'episodes' = 0, not an integer in [1, 1000000000]"),
    (set_key("episodes", 40.0), "has 'episodes' = 40.0, not an integer in [1, 1000000000]"),
    (set_key("seconds", True), "has 'seconds' = True, not a finite number in [0, inf]"),
    (drop("stage_rewards", "G"), "has no stage_rewards.'G'"),
    (drop("stage_rewards", "NG", "steps"), "has no stage_rewards.NG.'steps'"),
    (drop("stage_rewards", "NG", "reward_sum"), "has no stage_rewards.NG.'reward_sum'"),
    (nested("stage_rewards", "NG", "reward_sum", value=math.nan),
     "has stage_rewards.NG.'reward_sum' = nan, not a finite number in [-inf, inf]"),
    (drop("stage_rewards", "NG", "bonus_steps"), "has no stage_rewards.NG.'bonus_steps'"),
    (drop("replay_rewards", "relabelled/G"), "has no replay_rewards.'relabelled/G'"),
    (drop("replay_rewards", "original/NG", "transitions"), "has no replay_rewards.original/NG.'transitions'"),
    (drop("replay_rewards", "original/NG", "reward_sum"), "has no replay_rewards.original/NG.'reward_sum'"),
    (nested("replay_rewards", "original/NG", "reward_sum", value=math.inf),
     "has replay_rewards.original/NG.'reward_sum' = inf, not a finite number in [-inf, inf]"),
    (drop("replay_rewards", "original/NG", "drawn_transitions"),
     "has no replay_rewards.original/NG.'drawn_transitions'"),
    (nested("replay_rewards", "original/NG", "drawn_transitions", value=11),
     "has replay_rewards.original/NG.drawn_transitions above its transitions"),
    (set_key("train_reward", -2.0), "has 'train_reward' = -2.0, but its learning curve's epochs give -8"),
], ids=["other-seed", "no-env", "env-not-text", "horizon-0", "episodes-0", "episodes-float", "seconds-bool",
        "no-stage", "no-steps", "no-stage-reward", "stage-reward-nan", "no-bonus-steps", "no-replay-key",
        "no-transitions", "no-replay-reward", "replay-reward-inf", "no-drawn", "drawn-above-transitions",
        "reward-against-curve"])
def test_a_bad_train_json_is_refused_naming_the_key_and_the_retrain_command(tmp_path, summary_change, problem):
    paths = write_run(tmp_path, summary_change=summary_change)
    remedy = RETRAIN.format(model=paths["model"])
    assert refusal_of(paths) == f"{paths['summary']} {problem}; {remedy}"


def test_a_missing_train_json_is_refused_with_the_retrain_command(tmp_path):
    paths = write_run(tmp_path)
    paths["summary"].unlink()
    assert refusal_of(paths) == f"{paths['summary']} does not exist; {RETRAIN.format(model=paths['model'])}"


HEADER = ",".join(CURVE_COLUMNS)


@pytest.mark.parametrize(("text", "problem"), [
    ("", f"has the columns (none), not {', '.join(CURVE_COLUMNS)}"),
    ("epoch,episodes\n0,40\n", f"has the columns epoch, episodes, not {', '.join(CURVE_COLUMNS)}"),
    # A carriage return inside a quoted name (only a file read without newline translation keeps it).
    ('"epoch\r",' + curve_text(CURVE).split(",", 1)[1],
     f"has the columns 'epoch\\r', {', '.join(CURVE_COLUMNS[1:])}, not {', '.join(CURVE_COLUMNS)}"),
    (HEADER + "\n", "has no epochs"),
    (curve_text([CURVE[0], (1, 40, 20, "x", 0.75, -6.0, 0.75)]), "has a value that is not a number in epoch row 1"),
    (curve_text([CURVE[0], (5, 40, 20, -7.0, 0.75, -6.0, 0.75)]),
     "has a malformed epoch row 1 (epochs count from 0, values are finite)"),
    (curve_text([(0, 20, 10, -9.0, 0.25, "nan", 0.5), CURVE[1]]),
     "has a malformed epoch row 0 (epochs count from 0, values are finite)"),
    (curve_text([CURVE[0], (1, 40, 20, -7.0, 1.5, -6.0, 0.75)]), "has a success rate outside [0, 1] in epoch row 1"),
    (curve_text([CURVE[0], (1, 40, 20, -7.0, 0.75, -6.0, 1.5)]), "has a success rate outside [0, 1] in epoch row 1"),
    (curve_text([CURVE[0], (1, 20, 20, -7.0, 0.75, -6.0, 0.75)]),
     "has episodes or updates that do not grow at epoch row 1"),
    (curve_text([CURVE[0], (1, 40, 5, -7.0, 0.75, -6.0, 0.75)]),
     "has episodes or updates that do not grow at epoch row 1"),
], ids=["empty", "other-columns", "carriage-return-in-a-name", "no-rows", "not-a-number", "epoch-skipped", "nan",
        "train-rate-above-1", "test-rate-above-1", "episodes-stand-still", "updates-fall"])
def test_a_bad_curve_is_refused_naming_the_row_and_the_retrain_command(tmp_path, text, problem):
    paths = write_run(tmp_path, curve=text)
    assert refusal_of(paths) == f"{paths['curve']} {problem}; {RETRAIN.format(model=paths['model'])}"


def test_a_missing_or_unparsable_curve_is_refused_with_the_retrain_command(tmp_path):
    paths = write_run(tmp_path)
    remedy = RETRAIN.format(model=paths["model"])
    paths["curve"].unlink()
    assert refusal_of(paths) == f"{paths['curve']} does not exist; {remedy}"
    # A field beyond the csv module's size limit (131,072 characters) is a csv.Error, whatever the locale.
    paths["curve"].write_text(HEADER + "\n" + "9" * 200_000 + "\n")
    message = refusal_of(paths)
    assert message.startswith(f"{paths['curve']} is not a readable CSV file (") and message.endswith(f"); {remedy}")


def episodes(returns: list, successes: list):
    """An evaluation of these episodes whose means match them (unless the lists are not numbers)."""
    def change(evaluation):
        evaluation.update(returns=returns, successes=successes)
        if isinstance(returns, list) and isinstance(successes, list) and returns and len(returns) == len(successes):
            evaluation["test_reward"] = sum(map(float, returns)) / len(returns)
            evaluation["test_success_rate"] = sum(successes) / len(successes)
    return change


UNEVEN = "has no episodes, or returns and successes of different lengths"
BAD_RETURN = "has a return that is not a finite number in [-10, 0] (an unmodified episode's range)"


@pytest.mark.parametrize(("evaluation_change", "problem"), [
    (episodes([-10.0, -3.0, -2.0, 0.0], [0, 1, 1]), UNEVEN),
    (episodes([-10.0, -3.0, -2.0, 0.0], 5), UNEVEN),
    (episodes(5, [0, 1, 1, 1]), UNEVEN),
    (episodes([-10.0, -3.0, -2.0], [0, 1, 1]), "says 'episodes' = 4 but holds 3 episodes"),
    (episodes([-10.0, -3.0, "0", 0.0], [0, 1, 1, 1]), BAD_RETURN),
    (episodes([-10.0, -3.0, False, 0.0], [0, 1, 1, 1]), BAD_RETURN),
    (episodes([-10.0, -3.0, -2.0, 0.0], [0, 1, 1, 2]), "has a success that is not 0 or 1"),
    (episodes([-10.0, -3.0, -2.0, 0.0], [0, 1.0, 1, 1]), "has a success that is not 0 or 1"),
    (set_key("test_reward", -3.25), "has a test_reward or test_success_rate that is not the mean of its episodes"),
    (set_key("test_success_rate", 1.5), "has 'test_success_rate' = 1.5, not a finite number in [0, 1]"),
], ids=["uneven-lists", "successes-not-a-list", "returns-not-a-list", "episodes-miscounted", "return-text",
        "return-bool", "success-2", "success-float", "reward-not-the-mean", "rate-above-1"])
def test_a_bad_evaluation_is_refused_with_the_command_that_rebuilds_it(tmp_path, evaluation_change, problem):
    paths = write_run(tmp_path, evaluation_change=evaluation_change)
    path = paths["evaluations"][1001]
    assert refusal_of(paths) == f"{path} {problem}; {REBUILD.format(path=path)}"


def test_a_missing_evaluation_is_refused_with_the_command_that_rebuilds_it(tmp_path):
    paths = write_run(tmp_path)
    path = paths["evaluations"][1001]
    path.unlink()
    assert refusal_of(paths) == f"{path} does not exist; {REBUILD.format(path=path)}"


def test_a_resumed_trainings_own_provenance_passes_every_check(tmp_path):
    """The provenance training writes, with the code version of each part of a resumed run
    (a list of objects), is kept whole through run_record and its re-check."""
    code_parts = [{"from_episode": 0, **code_version()}, {"from_episode": 20, **code_version()}]
    written = {**provenance("cpu", code=first_code_version(code_parts)), "code_parts": code_parts}
    record = record_of(write_run(tmp_path / "files", summary_change=lambda summary: summary.update(
        provenance=copy.deepcopy(written))))
    write_run_record(record, tmp_path / "run.json")
    assert read_run_record(tmp_path / "run.json")["provenance"] == written
    check_run_records([(tmp_path / "run.json", CELL, 0)], PLAN, tmp_path / "runs.checked.json")
    assert (tmp_path / "runs.checked.json").exists()


def test_the_smallest_run_the_config_allows_is_accepted(tmp_path):
    """Horizon 1, one training and one test episode, every count at its total and rates at 0 and 1:
    each bound of the checks is inclusive."""
    config = TrainConfig(env_id="FetchReach-v4", horizon=1, episodes=1, n_workers=1, rollouts_per_worker=1,
                         n_cycles=1, n_batches=1, buffer_size=1)

    def smallest(summary):
        summary.update(episodes=1, updates=1, epochs=1, train_reward=-1.0, train_success_rate=1.0, seconds=0.0)
        summary["stage_rewards"]["NG"].update(steps=1, reward_sum=-1.0, bonus_steps=1)
        for totals in summary["replay_rewards"].values():
            totals.update(bonus_transitions=10, drawn_transitions=10)

    def one_failure(evaluation):
        evaluation.update(horizon=1, episodes=1, returns=[-1.0], successes=[0], test_reward=-1.0,
                          test_success_rate=0.0)

    paths = write_run(tmp_path / "files", summary_change=smallest, evaluation_change=one_failure,
                      curve=curve_text([(0, 1, 1, -1.0, 1.0, 0.0, 1.0)]), config=config)
    plan = StudyPlan(config, (1001,), 1)
    record = record_of(paths, plan)
    assert (record["horizon"], record["episodes"], record["evaluations"][0]["successes"]) == (1, 1, 0)
    write_run_record(record, tmp_path / "run.json")
    assert read_run_record(tmp_path / "run.json") == record
    check_run_records([(tmp_path / "run.json", CELL, 0)], plan, tmp_path / "checked.json")


@pytest.mark.parametrize(("change", "problem"), [
    (lambda r: r.update(train_success_rate=1.5), "has 'train_success_rate' = 1.5, not a finite number in [0, 1]"),
    (lambda r: r.update(horizon=0), "has 'horizon' = 0, not an integer in [1, 10000]"),
    (lambda r: r.update(seed=True), "has 'seed' = True, not an integer in [0, 4294967295]"),
    (lambda r: r.update(cell="not a cell"), "has a cell 'not a cell' that is not a cell label"),
    (lambda r: r.update(stage_rewards=None), "has no stage_rewards.'NG'"),
    (lambda r: r.update(curve=[]), "has no learning curve"),
    (lambda r: r["curve"][0].update(epoch=-1), f"has curve[0].'epoch' = -1, not an integer in [0, {MAX_COUNT}]"),
    (lambda r: r["curve"][0].update(episodes=40), "has curve point 1 out of order"),
    (lambda r: r.update(curve=r["curve"][:1]), "has a curve that ends at 20 episodes, not its 40"),
    (lambda r: r.update(evaluations=[]), "has no evaluations"),
    (lambda r: evaluation_of(r).update(successes=5), "has evaluations[0].'successes' = 5, not an integer in [0, 4]"),
    (lambda r: evaluation_of(r).update(test_success_rate=1.5),
     "has evaluations[0].'test_success_rate' = 1.5, not a finite number in [0, 1]"),
    (lambda r: r.update(provenance=5), "has a provenance 5 that is not an object"),
    (lambda r: r["provenance"].update(cpu=["a", "list"]),
     "has provenance.cpu = ['a', 'list'], not a string, number, boolean or null"),
    (lambda r: r["provenance"].update(code_parts="abc"), "has provenance.code_parts = 'abc', not a list of code versions"),
    (lambda r: r["provenance"].update(code_parts=[]), "has provenance.code_parts = [], not a list of code versions"),
    (lambda r: r["provenance"].update(code_parts=[{"from_episode": 0, "git_commit": 5, "git_dirty": False}]),
     "has provenance.code_parts[0] = {'from_episode': 0, 'git_commit': 5, 'git_dirty': False}, not a code version "
     "(from_episode in [0, 40], git_commit a string or null, git_dirty a boolean or null)"),
    (lambda r: r["provenance"].update(code_parts=[{"from_episode": 41, "git_commit": None, "git_dirty": None}]),
     "has provenance.code_parts[0] = {'from_episode': 41, 'git_commit': None, 'git_dirty': None}, not a code version "
     "(from_episode in [0, 40], git_commit a string or null, git_dirty a boolean or null)"),
    (lambda r: r["provenance"].update(code_parts=[{"from_episode": 20, "git_commit": "a", "git_dirty": True},
                                                  {"from_episode": 8, "git_commit": "b", "git_dirty": False}]),
     "has provenance.code_parts out of order (each part starts after the one before it)"),
], ids=["rate-above-1", "horizon-0", "seed-bool", "cell", "stage-rewards-null", "no-curve", "curve-epoch",
        "curve-episodes-stand-still", "curve-short", "no-evaluations", "successes-above-episodes",
        "evaluation-rate-above-1", "provenance-number", "provenance-list", "code-parts-text", "code-parts-empty",
        "code-part-commit-number", "code-part-after-the-end", "code-parts-out-of-order"])
def test_a_forged_run_record_is_refused_with_the_exact_line(tmp_path, change, problem):
    path = tmp_path / "run.json"
    write_run_record(record_of(write_run(tmp_path / "files")), path)
    forge_record(path, change)
    with pytest.raises(ResultFileError) as error:
        read_run_record(path)
    assert str(error.value) == f"{path} {problem}; {REBUILD.format(path=path)}"


def test_a_missing_run_record_is_refused_with_the_command_that_rebuilds_it(tmp_path):
    path = tmp_path / "run.json"
    with pytest.raises(ResultFileError) as error:
        read_run_record(path)
    assert str(error.value) == f"{path} does not exist; {REBUILD.format(path=path)}"


def test_a_run_record_carries_the_sha256_of_its_compact_sorted_json(tmp_path):
    """The checksum is part of the run record format: a record written by one version of the
    code must match its checksum when another reads it."""
    record = record_of(write_run(tmp_path / "files"))
    write_run_record(record, tmp_path / "run.json")
    stored = json.loads((tmp_path / "run.json").read_text())
    content = json.dumps({key: value for key, value in stored.items() if key != "sha256"}, sort_keys=True,
                         separators=(",", ":"))
    assert stored["sha256"] == hashlib.sha256(content.encode()).hexdigest()


def test_the_checked_list_holds_each_record_with_its_own_checksum(tmp_path):
    paths = []
    for seed in (0, 1):
        record = record_of(write_run(tmp_path / f"files{seed}"))
        record["seed"] = seed
        paths.append(tmp_path / f"run{seed}.json")
        write_run_record(record, paths[-1])
    check_run_records([(path, CELL, seed) for seed, path in enumerate(paths)], PLAN, tmp_path / "checked.json")
    expected = [{"run": str(path), "sha256": json.loads(path.read_text())["sha256"]} for path in paths]
    assert json.loads((tmp_path / "checked.json").read_text()) == expected
    assert expected[0]["sha256"] != expected[1]["sha256"]


def test_a_value_in_a_message_is_cut_to_sixty_characters():
    assert short("a" * 58) == repr("a" * 58)  # 60 characters with its quotes: kept
    assert short("a" * 59) == "'" + "a" * 56 + "..."  # 61: cut to 57 and an ellipsis


# ---- records that contradict their study or the other files of their run ------------------


def scaled_curve(factor: int) -> str:
    """The curve of a training of `factor` times the budget: the same rates, more episodes and updates."""
    return curve_text([(epoch, episodes * factor, updates * factor, *rest)
                       for epoch, episodes, updates, *rest in CURVE])


def test_a_train_json_and_curve_that_agree_on_twice_the_budget_are_refused(tmp_path):
    paths = write_run(tmp_path, summary_change=lambda summary: summary.update(episodes=80, updates=40),
                      curve=scaled_curve(2))
    assert refusal_of(paths) == (f"{paths['summary']} has 'episodes' = 80 where 40 belongs (the study's budget); "
                                 f"{RETRAIN.format(model=paths['model'])}")


@pytest.mark.parametrize(("summary_change", "problem"), [
    (nested("config", "episodes", value=16), "has config.episodes = 16 where the study's training settings give 40"),
    (nested("config", "actor_lr", value=0.002), "has config.actor_lr = 0.002 where the study's training settings give 0.001"),
    (nested("config", "clip_target", value=1), "has config.clip_target = 1 where the study's training settings give True"),
    (drop("config", "polyak"), "has config.polyak = None where the study's training settings give 0.95"),
    (set_key("config_sha256", "0" * 64), f"has 'config_sha256' = '{'0' * 56}... where '{CONFIG.sha256()}' belongs (the "
                                         "study's settings)"),
    (set_key("env", "FetchPush-v4"), "has 'env' = 'FetchPush-v4' where 'FetchReach-v4' belongs (the study's env)"),
    (set_key("updates", 21), "has 'updates' = 21 where 20 belongs (the study's budget)"),
    (set_key("epochs", 3), "has 'epochs' = 3 where 2 belongs (the study's budget)"),
], ids=["budget-setting", "another-setting", "integer-for-a-boolean", "missing-setting", "settings-hash", "env", "updates",
        "epochs"])
def test_a_train_json_of_other_settings_than_the_studys_is_refused(tmp_path, summary_change, problem):
    paths = write_run(tmp_path, summary_change=summary_change)
    assert refusal_of(paths) == f"{paths['summary']} {problem}; {RETRAIN.format(model=paths['model'])}"


@pytest.mark.parametrize(("rows", "problem"), [
    ([CURVE[0], (1, 40, 20, -7.0, 0.75, 5.0, 0.75)],
     "has a test_reward of 5.0 in epoch row 1, outside [-10, 0] (an unmodified episode's range)"),
    ([(0, 20, 10, -9.0, 0.25, -10.5, 0.5), CURVE[1]],
     "has a test_reward of -10.5 in epoch row 0, outside [-10, 0] (an unmodified episode's range)"),
    ([(0, 40, 20, -8.0, 0.5, -6.0, 0.75)],
     "has 1 epochs ending at 20 updates where the study's budget gives 2 ending at 20"),
    ([CURVE[0], (1, 40, 19, -7.0, 0.75, -6.0, 0.75)],
     "has 2 epochs ending at 19 updates where the study's budget gives 2 ending at 20"),
], ids=["test-reward-positive", "test-reward-below-horizon", "one-epoch", "updates-short"])
def test_a_curve_that_no_training_of_the_study_gives_is_refused(tmp_path, rows, problem):
    paths = write_run(tmp_path, curve=curve_text(rows))
    assert refusal_of(paths) == f"{paths['curve']} {problem}; {RETRAIN.format(model=paths['model'])}"


def test_an_evaluation_of_another_model_than_the_folders_is_refused_naming_the_evaluation(tmp_path):
    """An evaluation copied from another training of the same cell and seed: re-evaluating
    the folder's model mends it."""
    other = hashlib.sha256(b"another training's model").hexdigest()
    paths = write_run(tmp_path, evaluation_change=set_key("model_sha256", other))
    path = paths["evaluations"][1001]
    assert refusal_of(paths) == (f"{path} is the evaluation of another model (sha256 {other[:12]}) than "
                                 f"{paths['model']} ({MODEL_SHA256[:12]}); {REBUILD.format(path=path)}")


@pytest.mark.parametrize(("value", "shown"), [(None, "None"), ("abc", "'abc'"), ("A" * 64, "'" + "A" * 56 + "...")],
                         ids=["null", "short", "upper-case"])
def test_an_evaluation_that_does_not_name_its_model_is_refused(tmp_path, value, shown):
    paths = write_run(tmp_path, evaluation_change=set_key("model_sha256", value))
    path = paths["evaluations"][1001]
    assert refusal_of(paths) == (f"{path} has 'model_sha256' = {shown}, not the sha256 of the model it evaluated; "
                                 f"{REBUILD.format(path=path)}")


def test_an_evaluation_from_before_the_model_was_recorded_is_refused(tmp_path):
    paths = write_run(tmp_path, evaluation_change=drop("model_sha256"))
    path = paths["evaluations"][1001]
    assert refusal_of(paths) == f"{path} has no 'model_sha256'; {REBUILD.format(path=path)}"


@pytest.mark.parametrize(("evaluation_change", "problem"), [
    (set_key("cell", "0:+1:B"), "is a model of cell '0:+1:B' (its evaluation eval.json found) where '50:-1:B' belongs "
                                "(the cell of its folder)"),
    (set_key("train_seed", 3), "is a model of train_seed 3 (its evaluation eval.json found) where 0 belongs (the "
                               "training seed of its folder)"),
    (set_key("config_sha256", "f" * 64), f"is a model of config_sha256 '{'f' * 56}... (its evaluation eval.json found) "
                                         f"where '{CONFIG.sha256()}' belongs (the study's settings)"),
], ids=["another-cells-model", "another-seeds-model", "a-model-of-other-settings"])
def test_a_model_of_another_training_is_blamed_and_retrained_not_its_evaluation(tmp_path, evaluation_change, problem):
    """The evaluation evaluated the folder's model (their sha256 agree), so what it found of
    that model is the model's: re-evaluating would fail again, retraining mends it."""
    paths = write_run(tmp_path, evaluation_change=evaluation_change)
    assert refusal_of(paths) == f"{paths['model']} {problem}; {RETRAIN.format(model=paths['model'])}"


def test_a_model_that_is_not_the_one_its_train_json_describes_is_refused(tmp_path):
    """Another training's model of the same cell, seed and settings, with this training's
    files: train.json records the model it wrote."""
    other = hashlib.sha256(b"this training's model").hexdigest()
    paths = write_run(tmp_path, summary_change=set_key("model_sha256", other))
    assert refusal_of(paths) == (f"{paths['model']} is not the model its train.json describes (sha256 "
                                 f"{MODEL_SHA256[:12]}, train.json's '{other[:56]}...); "
                                 f"{RETRAIN.format(model=paths['model'])}")


def test_a_missing_model_is_refused_with_the_retrain_command(tmp_path):
    paths = write_run(tmp_path)
    paths["model"].unlink()
    assert refusal_of(paths) == f"{paths['model']} does not exist; {RETRAIN.format(model=paths['model'])}"


def scale_record(factor: int):
    """A record of `factor` times the budget, consistent in itself (its curve, its totals)."""
    def change(record):
        record["episodes"] *= factor
        for point in record["curve"]:
            point.update(episodes=point["episodes"] * factor, updates=point["updates"] * factor)
    return change


def many_test_episodes(record):
    evaluation_of(record).update(episodes=200, successes=150, test_success_rate=0.75)


def relabel(env: str, horizon: int):
    def change(record):
        record.update(env=env, horizon=horizon)
    return change


@pytest.mark.parametrize(("change", "problem"), [
    (scale_record(200), "has 'episodes' = 8000 where 40 belongs (the study's budget)"),
    (lambda r: evaluation_of(r).update(test_seed=4242), "has evaluations of the test seeds [4242] where the study's are "
                                                        "[1001]"),
    (many_test_episodes, "has evaluations[0].'episodes' = 200 where the study's test_episodes give 4"),
    (relabel("FetchPush-v4", 50), "has 'env' = 'FetchPush-v4' where 'FetchReach-v4' belongs (the study's env)"),
    (relabel("FetchReach-v4", 50), "has 'horizon' = 50 where 10 belongs (the study's horizon)"),
    (lambda r: r["curve"][1].update(test_reward=5.0), "has a test_reward of 5.0 in curve point 1, outside [-10, 0] (an "
                                                      "unmodified episode's range)"),
    (lambda r: r.update(seed=1), "has 'seed' = 1 where 0 belongs (the training seed of its folder)"),
    (lambda r: r.update(cell="50:+1:B"), "has 'cell' = '50:+1:B' where '50:-1:B' belongs (the cell of its folder)"),
], ids=["8000-episodes", "test-seed-4242", "200-test-episodes", "fetch-push-horizon-50", "horizon-50",
        "curve-test-reward-positive", "another-seed", "another-cell"])
def test_a_run_record_that_contradicts_its_study_or_folder_stops_check_runs(tmp_path, change, problem):
    """Each is consistent in itself, with its checksum recomputed: only the study and the
    record's folder tell that it does not belong."""
    path = tmp_path / "run.json"
    write_run_record(record_of(write_run(tmp_path / "files")), path)
    forge_record(path, change)
    read_run_record(path)  # sensible on its own
    with pytest.raises(ResultFileError) as error:
        check_run_records([(path, CELL, 0)], PLAN, tmp_path / "checked.json")
    assert str(error.value) == f"{path} {problem}; {REBUILD.format(path=path)}"
    assert not (tmp_path / "checked.json").exists()
