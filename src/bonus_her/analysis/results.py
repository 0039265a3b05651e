"""One training seed's result files, checked and condensed into a run record.

The pipeline's collect_run job reads the train.json, curve.csv and evaluation JSONs of one
(cell, training seed), checks each of them (every key, type and range that later stages
rely on), each against the others (the curve against the summary, every evaluation against
the model file it evaluated, by sha256) and against the study (bonus_her.analysis.expected),
and writes run.json. The aggregate job reads run records only. So a damaged, hand-edited or
misplaced per-cell file stops its own small job with one line that names the file that is
wrong and the command that rebuilds it, and the run's tables are never touched. The run
record carries a checksum of its content, so one changed after collect_run wrote it stops
check_runs with the same command; check_runs also checks each record against its folder's
cell and seed and against the study.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import re
from pathlib import Path
from typing import Any

from bonus_her.analysis import expected
from bonus_her.analysis.checker import (
    MAX_COUNT,
    MAX_EPISODES,
    MAX_HORIZON,
    Checker,
    ResultFileError,
    read_json_object,
    rerun_hint,
    retrain_hint,
    short,
)
from bonus_her.analysis.expected import StudyPlan
from bonus_her.common.atomic import write_json_atomic
from bonus_her.common.errors import MAX_SEED, UserError
from bonus_her.files.run_files import CURVE_COLUMNS, MODEL_FILENAME, REPLAY_KEYS, REWARD_STAGES, file_sha256
from bonus_her.study.cells import Cell
from bonus_her.study.integrity import model_problem

RUN_RECORD_FORMAT = "bonus-her-run/1"
_TOLERANCE = 1e-9
# The fields of a run's provenance that provenance.csv shows: each is a plain value or absent.
# The rest, the code version of each resumed part (`code_parts`), is kept as training wrote it.
PROVENANCE_FIELDS = ("git_commit", "git_dirty", "hostname", "cpu", "torch_threads", "device_name", "platform")
_PLAIN_VALUE = (str, int, float, bool, type(None))
_SHA256 = re.compile(r"[0-9a-f]{64}")


def read_train_summary(path: Path, cell: Cell, seed: int, remedy: str) -> dict:
    summary = read_json_object(path, remedy)
    check = Checker(path, remedy)
    check.equal(summary, "cell", cell.label)
    check.equal(summary, "seed", seed)
    _check_training_totals(check, summary, horizon_under="config")
    return summary


def _check_training_totals(check: Checker, totals: dict, horizon_under: str | None = None) -> tuple[int, int]:
    """What train.json and the run record both carry of a training: env and device names,
    the horizon (in the mapping `horizon_under`, train.json's config, if named), episodes,
    train reward and success, seconds, and the stage and replay rewards; returns (horizon,
    episodes)."""
    if not isinstance(check.get(totals, "env"), str) or not isinstance(check.get(totals, "device"), str):
        raise check.fail("has an env or device that is not a string")
    holder = check.get(totals, horizon_under) if horizon_under else totals
    where = f"{horizon_under}." if horizon_under else ""
    horizon = check.integer(holder, "horizon", low=1, high=MAX_HORIZON, where=where)
    episodes = check.integer(totals, "episodes", low=1, high=MAX_EPISODES)
    check.number(totals, "train_reward")
    check.number(totals, "train_success_rate", 0.0, 1.0)
    check.number(totals, "seconds", 0.0)
    _check_stage_rewards(check, check.get(totals, "stage_rewards"))
    _check_replay_rewards(check, check.get(totals, "replay_rewards"))
    return horizon, episodes


def _check_stage_rewards(check: Checker, stage_rewards: Any) -> None:
    for stage in REWARD_STAGES:
        where = f"stage_rewards.{stage}."
        totals = check.get(stage_rewards, stage, "stage_rewards.")
        steps = check.integer(totals, "steps", where=where)
        check.number(totals, "reward_sum", where=where)
        if check.integer(totals, "bonus_steps", where=where) > steps:
            raise check.fail(f"has more bonus steps than steps in stage {stage}")


def _check_replay_rewards(check: Checker, replay_rewards: Any) -> None:
    for key in REPLAY_KEYS:
        where = f"replay_rewards.{key}."
        totals = check.get(replay_rewards, key, "replay_rewards.")
        count = check.integer(totals, "transitions", where=where)
        check.number(totals, "reward_sum", where=where)
        for name in ("bonus_transitions", "drawn_transitions"):
            if check.integer(totals, name, where=where) > count:
                raise check.fail(f"has {where}{name} above its transitions")


def read_curve(path: Path, remedy: str) -> list[dict]:
    check = Checker(path, remedy)
    try:
        with open(path, newline="") as file:
            reader = csv.DictReader(file)
            header = tuple(reader.fieldnames or ())
            rows = list(reader)
    except FileNotFoundError:
        raise check.fail("does not exist") from None
    except (UnicodeDecodeError, csv.Error) as error:
        raise check.fail(f"is not a readable CSV file ({error})") from None
    if header != CURVE_COLUMNS:
        raise check.fail(f"has the columns {_column_names(header)}, not {', '.join(CURVE_COLUMNS)}")
    if not rows:
        raise check.fail("has no epochs")
    curve: list[dict] = []
    for index, row in enumerate(rows):
        curve.append(_curve_point(check, row, index, curve[-1] if curve else None))
    return curve


def _column_names(header: tuple[str, ...]) -> str:
    """A header's names for a message, each as written unless it holds a line break or another
    control character, which would break the one-line message: then quoted and escaped."""
    return ", ".join(name if name.isprintable() else short(name) for name in header) or "(none)"


def _curve_point(check: Checker, row: dict, index: int, previous: dict | None) -> dict:
    try:
        point = {name: (int(row[name]) if name in ("epoch", "episodes", "updates") else float(row[name]))
                 for name in CURVE_COLUMNS}
    except (TypeError, ValueError):
        raise check.fail(f"has a value that is not a number in epoch row {index}") from None
    if point["epoch"] != index or not all(math.isfinite(point[name]) for name in CURVE_COLUMNS):
        raise check.fail(f"has a malformed epoch row {index} (epochs count from 0, values are finite)")
    if not (0 <= point["train_success_rate"] <= 1 and 0 <= point["test_success_rate"] <= 1):
        raise check.fail(f"has a success rate outside [0, 1] in epoch row {index}")
    if previous is not None and (point["episodes"] <= previous["episodes"] or point["updates"] < previous["updates"]):
        raise check.fail(f"has episodes or updates that do not grow at epoch row {index}")
    return point


def read_evaluation(path: Path, cell: Cell, seed: int, test_seed: int, plan: StudyPlan, model: Path,
                    model_sha256: str) -> dict:
    """One evaluation's result, checked: of the model file in its folder (`model_sha256`),
    whose cell, training seed and settings must be those of the folder and the study, and of
    the study's env, horizon and test episodes."""
    remedy = rerun_hint(path)
    result = read_json_object(path, remedy)
    check = Checker(path, remedy)
    evaluated = check.get(result, "model_sha256")
    if not isinstance(evaluated, str) or not _SHA256.fullmatch(evaluated):
        raise check.fail(f"has 'model_sha256' = {short(evaluated)}, not the sha256 of the model it evaluated")
    if evaluated != model_sha256:
        raise check.fail(f"is the evaluation of another model (sha256 {evaluated[:12]}) than {model} "
                         f"({model_sha256[:12]})")
    # It evaluated the model in this folder: what it found of that model's cell, training seed
    # and settings is the model's, so a mismatch is the model's, and retraining mends it.
    for key, wanted, why in (("cell", cell.label, "the cell of its folder"),
                             ("train_seed", seed, "the training seed of its folder"),
                             ("config_sha256", plan.training.sha256(), "the study's settings")):
        value = check.get(result, key)
        if value != wanted or type(value) is not type(wanted):
            raise ResultFileError(model, f"is a model of {key} {short(value)} (its evaluation {path.name} found) where "
                                         f"{wanted!r} belongs ({why})", retrain_hint(model))
    check.equal(result, "seed", test_seed)
    check.equal(result, "env", plan.training.env_id, "the study's env")
    check.equal(result, "horizon", plan.training.horizon, "the study's horizon")
    check.equal(result, "episodes", plan.test_episodes, "the study's test_episodes")
    returns, successes = check.get(result, "returns"), check.get(result, "successes")
    if not isinstance(returns, list) or not isinstance(successes, list) or not returns \
            or len(returns) != len(successes):
        raise check.fail("has no episodes, or returns and successes of different lengths")
    if check.integer(result, "episodes", low=1) != len(returns):
        raise check.fail(f"says 'episodes' = {result['episodes']} but holds {len(returns)} episodes")
    horizon = plan.training.horizon
    if any(isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
           or not -horizon <= value <= 0 for value in returns):
        raise check.fail(f"has a return that is not a finite number in [-{horizon}, 0] (an unmodified episode's range)")
    if any(value not in (0, 1) or isinstance(value, float) for value in successes):
        raise check.fail("has a success that is not 0 or 1")
    mean_reward, rate = sum(returns) / len(returns), sum(successes) / len(successes)
    if abs(check.number(result, "test_reward") - mean_reward) > _TOLERANCE * max(1.0, abs(mean_reward)) \
            or abs(check.number(result, "test_success_rate", 0.0, 1.0) - rate) > _TOLERANCE:
        raise check.fail("has a test_reward or test_success_rate that is not the mean of its episodes")
    return {"test_seed": test_seed, "episodes": len(successes), "successes": int(sum(successes)),
            "test_reward": mean_reward, "test_success_rate": rate}


def check_summary_matches_curve(check: Checker, train: dict, points: list[dict]) -> None:
    """The run's train reward and success are the episode-weighted means of its epochs'."""
    episodes = [point["episodes"] for point in points]
    weights = [episodes[0]] + [later - earlier for earlier, later in zip(episodes, episodes[1:])]
    for key in ("train_reward", "train_success_rate"):
        weighted = sum(weight * point[key] for weight, point in zip(weights, points)) / episodes[-1]
        if abs(train[key] - weighted) > 1e-6 * max(1.0, abs(weighted)):
            raise check.fail(f"has {key!r} = {short(train[key])}, but its learning curve's epochs give {weighted:.6g}")


def run_record(cell: Cell, seed: int, summary: Path, curve: Path, model: Path,
               evaluations: dict[int, Path], plan: StudyPlan) -> dict:
    """The checked content of one training seed's files (see the module docstring), each
    checked against the others and against the study's `plan`."""
    retrain = retrain_hint(model)
    train = read_train_summary(summary, cell, seed, retrain)
    expected.check_settings(Checker(summary, retrain), train, plan)
    points = read_curve(curve, retrain)
    if points[-1]["episodes"] != train["episodes"]:
        raise ResultFileError(curve, f"ends at {points[-1]['episodes']} episodes, its train.json at "
                                     f"{train['episodes']} (files of different trainings)", retrain)
    expected.check_curve(Checker(curve, retrain), points, plan, plan.training.horizon, "epoch row")
    check_summary_matches_curve(Checker(summary, retrain), train, points)
    model_sha256 = _model_sha256(model, train, retrain)
    horizon = train["config"]["horizon"]
    return {
        "format": RUN_RECORD_FORMAT,
        "cell": cell.label,
        "seed": seed,
        "env": train["env"],
        "horizon": horizon,
        "episodes": train["episodes"],
        "train_reward": train["train_reward"],
        "train_success_rate": train["train_success_rate"],
        "seconds": train["seconds"],
        "device": train["device"],
        "stage_rewards": train["stage_rewards"],
        "replay_rewards": train["replay_rewards"],
        "provenance": train.get("provenance", {}),
        "curve": points,
        "evaluations": [read_evaluation(path, cell, seed, test_seed, plan, model, model_sha256)
                        for test_seed, path in sorted(evaluations.items())],
    }


def _model_sha256(model: Path, train: dict, retrain: str) -> str:
    """The sha256 of the model file, which must be the one its train.json describes where the
    training recorded it (trainings before bonus-her recorded it are checked through their
    evaluations' cell, seed and settings only)."""
    try:
        digest = file_sha256(model)
    except FileNotFoundError:
        raise ResultFileError(model, "does not exist", retrain) from None
    if "model_sha256" in train and train["model_sha256"] != digest:
        raise ResultFileError(model, f"is not the model its train.json describes (sha256 {digest[:12]}, train.json's "
                                     f"{short(train['model_sha256'])})", retrain)
    return digest


def _record_digest(record: dict) -> str:
    canonical = json.dumps(record, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def write_run_record(record: dict, path: Path) -> None:
    write_json_atomic(path, {**record, "sha256": _record_digest(record)})


def read_run_record(path: Path) -> dict:
    """A run record as collect_run wrote it: its checksum shows that nothing has changed it
    since, and its content is checked again, since anyone can recompute a checksum."""
    record = read_json_object(path, rerun_hint(path))
    if record.get("format") != RUN_RECORD_FORMAT:
        raise ResultFileError(path, f"is not a run record (format {RUN_RECORD_FORMAT!r} expected)", rerun_hint(path))
    digest = record.pop("sha256", None)
    if digest != _record_digest(record):
        raise ResultFileError(path, "does not match its checksum (changed after collect_run wrote it)", rerun_hint(path))
    check_run_record(record, path)
    return record


def check_run_records(runs: list[tuple[Path, Cell, int]], plan: StudyPlan, out: Path) -> None:
    """Read and check every run record of a run, each against its folder's cell and training
    seed and against the study's `plan`, before the job that replaces the tables starts, and
    write the list of them with their checksums: a bad record stops this small job, and the
    tables of the last good run stay in place."""
    checked = []
    for path, cell, seed in runs:
        path = Path(path)
        record = read_run_record(path)
        expected.check_record(Checker(path, rerun_hint(path)), record, plan, cell, seed)
        check_model_bytes(path.parent)
        checked.append({"run": str(path), "sha256": _record_digest(record)})
    write_json_atomic(out, checked)


def check_model_bytes(training: Path) -> None:
    """The model beside a run record is the one its train.json and evaluations name. Checked
    here, not only in collect_run: a restored run record is newer than its model, so that
    collect_run does not run again, and the model's bytes may have changed since without its
    date (a copy that keeps dates, a disk error, a clone without git-lfs). A deleted model is
    left to `bonus-her status`, which names the command that rebuilds it."""
    model = Path(training) / MODEL_FILENAME
    if model.exists() and (problem := model_problem(training)) is not None:
        raise ResultFileError(model, problem, f"{retrain_hint(model)} (or, for an archived training, delete the model "
                                              "and run `bonus-her restore` with the run's name)")


def check_run_record(record: dict, path: Path) -> None:
    """Every number of a run record within its range and consistent with the others."""
    check = Checker(path, rerun_hint(path))
    try:
        Cell.parse(check.get(record, "cell"))
    except (UserError, TypeError, AttributeError):
        raise check.fail(f"has a cell {short(record['cell'])} that is not a cell label") from None
    check.integer(record, "seed", high=MAX_SEED)
    horizon, episodes = _check_training_totals(check, record)
    points = check.get(record, "curve")
    if not isinstance(points, list) or not points:
        raise check.fail("has no learning curve")
    previous = None
    for index, point in enumerate(points):
        if not isinstance(point, dict) or set(point) != set(CURVE_COLUMNS):
            raise check.fail(f"has a malformed curve point {index}")
        for name in ("epoch", "episodes", "updates"):
            check.integer(point, name, high=MAX_COUNT, where=f"curve[{index}].")
        for name in ("train_reward", "test_reward"):
            check.number(point, name, where=f"curve[{index}].")
        for name in ("train_success_rate", "test_success_rate"):
            check.number(point, name, 0.0, 1.0, where=f"curve[{index}].")
        if point["epoch"] != index or (previous is not None and (
                point["episodes"] <= previous["episodes"] or point["updates"] < previous["updates"])):
            raise check.fail(f"has curve point {index} out of order")
        previous = point
    if points[-1]["episodes"] != episodes:
        raise check.fail(f"has a curve that ends at {points[-1]['episodes']} episodes, not its {episodes}")
    check_summary_matches_curve(check, record, points)
    evaluations = check.get(record, "evaluations")
    if not isinstance(evaluations, list) or not evaluations:
        raise check.fail("has no evaluations")
    for index, result in enumerate(evaluations):
        where = f"evaluations[{index}]."
        check.integer(result, "test_seed", high=MAX_SEED, where=where)
        count = check.integer(result, "episodes", low=1, where=where)
        successes = check.integer(result, "successes", high=count, where=where)
        rate = check.number(result, "test_success_rate", 0.0, 1.0, where=where)
        check.number(result, "test_reward", -horizon, 0.0, where=where)
        if abs(rate - successes / count) > _TOLERANCE:
            raise check.fail(f"has {where}test_success_rate = {rate!r}, not its {successes} successes in {count}")
    provenance = check.get(record, "provenance")
    if not isinstance(provenance, dict):
        raise check.fail(f"has a provenance {short(provenance)} that is not an object")
    for name in PROVENANCE_FIELDS:
        if not isinstance(provenance.get(name), _PLAIN_VALUE):
            raise check.fail(f"has provenance.{name} = {short(provenance[name])}, not a string, number, "
                             "boolean or null")
    if "code_parts" in provenance:
        _check_code_parts(check, provenance["code_parts"], episodes)


def _check_code_parts(check: Checker, parts: Any, episodes: int) -> None:
    """The code version of each part of a training (provenance.csv shows them all): the episode
    it took over from, within the run and after the part before it, its commit and dirty flag."""
    if not isinstance(parts, list) or not parts:
        raise check.fail(f"has provenance.code_parts = {short(parts)}, not a list of code versions")
    for index, part in enumerate(parts):
        if not isinstance(part, dict) or isinstance(part.get("from_episode"), bool) \
                or not isinstance(part.get("from_episode"), int) or not 0 <= part["from_episode"] <= episodes \
                or not isinstance(part.get("git_commit"), (str, type(None))) \
                or not isinstance(part.get("git_dirty"), (bool, type(None))):
            raise check.fail(f"has provenance.code_parts[{index}] = {short(part)}, not a code version (from_episode "
                             f"in [0, {episodes}], git_commit a string or null, git_dirty a boolean or null)")
    starts = [part["from_episode"] for part in parts]
    if any(later <= earlier for earlier, later in zip(starts, starts[1:])):
        raise check.fail("has provenance.code_parts out of order (each part starts after the one before it)")
