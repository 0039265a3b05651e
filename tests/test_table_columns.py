"""Every column of aggregate's tables against an independent computation.

A small study with irregular numbers (test seeds of different sizes, curves and train
results that differ per seed, per-episode returns that differ) goes through the real
aggregate step, files to CSV. The expected values are computed here with plain Python and
numpy from the same raw numbers, so a column that pools the wrong rows, takes the wrong
statistic or the wrong std convention differs by far more than the CSV's rounding.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import output_columns
import pandas as pd
import pytest
from scipy import stats as scipy_stats

from bonus_her.analysis import aggregate
from bonus_her.analysis.expected import StudyPlan
from bonus_her.analysis.results import run_record, write_run_record
from bonus_her.files.run_files import CURVE_COLUMNS
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.study.layout import CURVE, EVALUATION, MODEL, SUMMARY, cell_path

CELLS = ("0:-5:NG", "100:0:REF", "30:+1:G")
# Six seeds: the first count with a distribution-free interval of the median.
SEEDS = (0, 1, 3, 4, 6, 7)
TEST_EPISODES = {1001: 8, 1002: 12}
EPOCHS, EPISODES_PER_EPOCH, HORIZON = 12, 100, 50
# 5 episodes and 2 updates per cycle, 20 cycles per epoch: epochs of 100 episodes and 40 updates.
CONFIG = TrainConfig(env_id="FetchReach-v4", horizon=HORIZON, episodes=EPOCHS * EPISODES_PER_EPOCH, n_workers=5,
                     rollouts_per_worker=1, n_cycles=20, n_batches=2, buffer_size=HORIZON)
CSV_ROUNDING = 1e-6


def make_study(seed: int = 20261218) -> dict:
    """The raw numbers of every run: curves with a rising trend, rewards and successes per episode."""
    rng = np.random.default_rng(seed)
    study = {}
    for index, cell in enumerate(CELLS):
        for train_seed in SEEDS:
            level = rng.uniform(0.3, 0.9) * (1 + index) / len(CELLS)
            trend = np.clip(level * np.linspace(0.1, 1.0, EPOCHS) + rng.normal(0, 0.08, EPOCHS), 0, 1)
            curve = [{"epoch": epoch, "episodes": EPISODES_PER_EPOCH * (epoch + 1), "updates": 40 * (epoch + 1),
                      "train_reward": float(rng.uniform(-50, -5)), "train_success_rate": float(rng.uniform(0, 1)),
                      "test_reward": float(rng.uniform(-50, -5)), "test_success_rate": float(np.round(trend[epoch], 3))}
                     for epoch in range(EPOCHS)]
            evaluations = {}
            for test_seed, count in TEST_EPISODES.items():
                successes = [int(value) for value in rng.random(count) < level]
                returns = [float(-rng.integers(0, 20)) if won else float(-HORIZON + rng.integers(0, 3))
                           for won in successes]
                evaluations[test_seed] = (successes, returns)
            ng_steps, g_steps = int(rng.integers(30_000, 50_000)), int(rng.integers(1_000, 20_000))
            stages = {"NG": {"steps": ng_steps, "reward_sum": float(-ng_steps - rng.integers(0, 9_000)),
                             "bonus_steps": int(rng.integers(0, ng_steps))},
                      "G": {"steps": g_steps, "reward_sum": float(rng.integers(0, 4_000)),
                            "bonus_steps": int(rng.integers(0, g_steps))}}
            # Epochs of equal size: the run's train results are the plain means of its epochs'.
            study[cell, train_seed] = {
                "curve": curve, "evaluations": evaluations, "stages": stages,
                "train_reward": float(np.mean([point["train_reward"] for point in curve])),
                "train_success": float(np.mean([point["train_success_rate"] for point in curve])),
                "seconds": float(np.round(rng.uniform(10, 1000), 3)),
            }
    return study


REPLAY = {key: {"transitions": 10 + index, "reward_sum": -5.0 - index, "bonus_transitions": 2 + index,
                "drawn_transitions": 3 + index}
          for index, key in enumerate(("original/NG", "original/G", "relabelled/NG", "relabelled/G"))}


def provenance_of(label: str, train_seed: int) -> dict:
    """Odd seeds ran from a modified checkout; seeds 0, 3 and 6 were resumed under other code at episode 300."""
    parts = [{"from_episode": 0, "git_commit": f"{train_seed:040d}", "git_dirty": train_seed % 2 == 1, "package": "0.1"}]
    if train_seed % 3 == 0:
        parts.append({"from_episode": 300, "git_commit": "f" * 40, "git_dirty": False, "package": "0.1"})
    return {"git_commit": f"{train_seed:040d}", "git_dirty": train_seed % 2 == 1, "hostname": f"node-{label}",
            "cpu": "a CPU", "torch_threads": 1 + train_seed, "device_name": "a CPU", "platform": "Linux",
            "device": "cpu", "code_parts": parts}


def code_parts_by_hand(train_seed: int) -> str:
    first = f"from episode 0: {train_seed:040d}{' (modified)' if train_seed % 2 == 1 else ''}"
    return first + (f"; from episode 300: {'f' * 40}" if train_seed % 3 == 0 else "")


def write_files(results: Path, study: dict) -> list[Path]:
    """The train, curve and evaluation files of every run, then its run record."""
    records = []
    for (label, train_seed), run in study.items():
        cell = Cell.parse(label)

        def path(pattern, **wildcards):
            target = cell_path(results, pattern, cell, train_seed, **wildcards)
            target.parent.mkdir(parents=True, exist_ok=True)
            return target

        path(SUMMARY).write_text(json.dumps({
            "cell": label, "seed": train_seed, "env": "FetchReach-v4", "config": CONFIG.to_dict(),
            "config_sha256": CONFIG.sha256(), "train_reward": run["train_reward"],
            "train_success_rate": run["train_success"], "episodes": EPOCHS * EPISODES_PER_EPOCH,
            "updates": EPOCHS * 40, "epochs": EPOCHS, "seconds": run["seconds"], "device": "cpu",
            "stage_rewards": run["stages"], "replay_rewards": REPLAY, "provenance": provenance_of(label, train_seed)}))
        model = f"the model of {label} seed {train_seed}".encode()
        path(MODEL).write_bytes(model)
        lines = [",".join(CURVE_COLUMNS)] + [",".join(repr(point[name]) for name in CURVE_COLUMNS)
                                             for point in run["curve"]]
        path(CURVE).write_text("\n".join(lines) + "\n")
        evaluation_paths = {}
        for test_seed, (successes, returns) in run["evaluations"].items():
            evaluation_paths[test_seed] = path(EVALUATION, test_seed=test_seed)
            evaluation_paths[test_seed].write_text(json.dumps({
                "cell": label, "train_seed": train_seed, "seed": test_seed, "returns": returns,
                "episodes": len(returns), "env": "FetchReach-v4", "horizon": HORIZON,
                "successes": successes, "test_reward": sum(returns) / len(returns),
                "test_success_rate": sum(successes) / len(successes),
                "model_sha256": hashlib.sha256(model).hexdigest(), "config_sha256": CONFIG.sha256()}))
        # A study gives every test seed the same episodes; test seeds of different sizes (which
        # tell pooling from averaging) are checked one at a time, against a study of that
        # seed alone, and their evaluations joined into one record, which aggregate reads
        # like any other.
        parts = [run_record(cell, train_seed, path(SUMMARY), path(CURVE), path(MODEL), {test_seed: evaluation},
                            StudyPlan(CONFIG, (test_seed,), TEST_EPISODES[test_seed]))
                 for test_seed, evaluation in evaluation_paths.items()]
        record_path = results / f"{cell.dirname}-{train_seed}.run.json"
        write_run_record({**parts[0], "evaluations": [part["evaluations"][0] for part in parts]}, record_path)
        records.append(record_path)
    return records


# Function-scoped: mutmut charges the code a fixture calls to the first test that sets it up,
# so a module-scoped study would leave the other tests out of every mutant's selection.
@pytest.fixture
def tables(tmp_path) -> tuple[dict, dict[str, pd.DataFrame]]:
    results = tmp_path / "study"
    results.mkdir()
    study = make_study()
    names = ("curves", "evaluations", "seeds", "stage_rewards", "table", "timing", "provenance")
    outputs = {name: results / f"{name}.csv" for name in names}
    aggregate.aggregate_run(write_files(results, study), outputs)
    return study, {name: pd.read_csv(outputs[name]) for name in names}


# --- independent computations -------------------------------------------------------------

def pooled(run: dict) -> tuple[int, int, float]:
    """(episodes, successes, mean return) over all test episodes of one training seed."""
    successes = [value for outcome, _ in run["evaluations"].values() for value in outcome]
    returns = [value for _, episode_returns in run["evaluations"].values() for value in episode_returns]
    return len(successes), sum(successes), sum(returns) / len(returns)


def reach(curve: list[dict], threshold: float, window: int = 5) -> tuple[float, bool]:
    """First evaluation point from which the trailing mean of `window` points never drops
    below the threshold again; censored at the last point."""
    success = [point["test_success_rate"] for point in curve]
    means = [sum(success[max(0, i - window + 1): i + 1]) / len(success[max(0, i - window + 1): i + 1])
             for i in range(len(success))]
    for start in range(len(means)):
        if all(mean >= threshold for mean in means[start:]):
            return float(curve[start]["episodes"]), True
    return float(curve[-1]["episodes"]), False


def km_median(times: list[float], reached: list[bool]) -> float:
    survival = 1.0
    for time in sorted(set(t for t, r in zip(times, reached) if r)):
        at_risk = sum(t >= time for t in times)
        events = sum(t == time and r for t, r in zip(times, reached))
        survival *= 1 - events / at_risk
        if survival <= 0.5:
            return time
    return math.nan


def expected_seeds(study: dict) -> pd.DataFrame:
    reference = [pooled(run) for (label, _), run in study.items() if label == "100:0:REF"]
    reference_success = np.mean([successes / episodes for episodes, successes, _ in reference])
    rows = []
    for (label, train_seed), run in study.items():
        cell = Cell.parse(label)
        episodes, successes, reward = pooled(run)
        row = {"cell": label, "P": cell.probability, "B": cell.bonus, "N": cell.stage, "train_seed": train_seed,
               "test_episodes": episodes, "test_successes": successes, "test_success": successes / episodes,
               "test_reward": reward, "train_reward": run["train_reward"], "train_success": run["train_success"],
               "episodes": EPOCHS * EPISODES_PER_EPOCH,
               "auc_test_success": np.mean([point["test_success_rate"] for point in run["curve"]])}
        for percent in (50, 90):
            row[f"episodes_to_{percent}"], reached = reach(run["curve"], percent / 100 * reference_success)
            row[f"reached_{percent}"] = float(reached)
        stages = run["stages"]
        bonus = (stages["NG"]["reward_sum"] + stages["NG"]["steps"]) + stages["G"]["reward_sum"]
        row["realised_pressure"] = -bonus / (stages["NG"]["steps"] + stages["G"]["steps"])
        rows.append(row)
    return pd.DataFrame(rows)


def within_seed_std(per_seed: list[list[float]]) -> float:
    """The paper's std over test seeds, for several training seeds: each seed's population
    variance over its test seeds, averaged over the seeds, square-rooted."""
    variances = []
    for values in per_seed:
        mean = sum(values) / len(values)
        variances.append(sum((value - mean) ** 2 for value in values) / len(values))
    return math.sqrt(sum(variances) / len(variances))


def median_interval(success: np.ndarray) -> dict:
    """[y(k), y(n + 1 - k)] for the largest k whose coverage of the median is 95% or more; NaN if none."""
    n, ordered = len(success), np.sort(success)
    ks = [k for k in range(1, n // 2 + 1) if 1 - 2 * scipy_stats.binom.cdf(k - 1, n, 0.5) >= 0.95]
    low, high = (ordered[max(ks) - 1], ordered[n - max(ks)]) if ks else (np.nan, np.nan)
    return {"test_success_median_low": low, "test_success_median_high": high}


def expected_table(study: dict, seeds: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for number, label in enumerate(CELLS, start=1):
        cell = Cell.parse(label)
        runs = seeds[seeds["cell"] == label]
        # Per training seed, its test seeds' (success rate, mean return).
        evaluations = [[(sum(outcome) / len(outcome), sum(returns) / len(returns))
                        for outcome, returns in run["evaluations"].values()]
                       for (other, _), run in study.items() if other == label]
        success = runs["test_success"].to_numpy()
        n = len(success)
        shrunk = (runs["test_successes"].to_numpy() + 0.5) / (runs["test_episodes"].to_numpy() + 1)
        floor = np.mean(shrunk * (1 - shrunk) / runs["test_episodes"].to_numpy())
        half = scipy_stats.t.ppf(0.975, n - 1) * math.sqrt(max(np.var(success, ddof=1), floor) / n)
        k, trials, z = runs["test_successes"].sum(), runs["test_episodes"].sum(), scipy_stats.norm.ppf(0.975)
        centre = (k + z * z / 2) / (trials + z * z)
        wilson_half = z / (trials + z * z) * math.sqrt(k * (trials - k) / trials + z * z / 4)
        row = {"id": number, "cell": label, "P": cell.probability, "B": cell.bonus, "N": cell.stage,
               "env": "FetchReach-v4", "horizon": HORIZON, "episodes": EPOCHS * EPISODES_PER_EPOCH,
               "train_seeds": n, "test_episodes": trials,
               "test_reward_mean": runs["test_reward"].mean(),
               "test_reward_std": within_seed_std([[reward for _, reward in seed] for seed in evaluations]),
               "test_success_mean": success.mean(),
               "test_success_std": within_seed_std([[rate for rate, _ in seed] for seed in evaluations]),
               "test_success_ci_low": success.mean() - half, "test_success_ci_high": success.mean() + half,
               "test_success_wilson_low": centre - wilson_half, "test_success_wilson_high": centre + wilson_half,
               "test_success_median": np.median(success),
               **median_interval(success),
               "seed_sd_success": np.std(success, ddof=1),
               "train_reward": runs["train_reward"].mean(), "train_success": runs["train_success"].mean(),
               "auc_test_success": runs["auc_test_success"].mean()}
        for percent in (50, 90):
            times, reached = runs[f"episodes_to_{percent}"].tolist(), runs[f"reached_{percent}"].astype(bool).tolist()
            row[f"episodes_to_{percent}"] = km_median(times, reached)
            row[f"reached_{percent}"] = float(np.mean(reached))
        rows.append(row)
    return pd.DataFrame(rows)


def assert_frame_matches(found: pd.DataFrame, expected: pd.DataFrame) -> None:
    assert list(found.columns) == list(expected.columns)
    assert len(found) == len(expected)
    for column in expected.columns:
        want, got = expected[column], found[column]
        if pd.api.types.is_numeric_dtype(want) and want.dtype != bool:
            np.testing.assert_allclose(got.to_numpy(float), want.to_numpy(float), rtol=0, atol=CSV_ROUNDING,
                                       equal_nan=True, err_msg=f"column {column}")
        else:
            assert got.astype(str).tolist() == want.astype(str).tolist(), f"column {column}"


# --- the checks -----------------------------------------------------------------------------

def test_the_code_takes_every_branch_on_this_study(tables):
    """The tables the code wrote show each branch of the speed and interval columns taken, so
    the column tests below compare every branch: runs that reach a level and runs censored at
    the budget (one reaching it at the last point), cells with a Kaplan-Meier median and cells
    without, the interval of the median seed, and a seed's pooled test success that differs
    from the mean of its test seeds' rates (the test seeds have different sizes)."""
    _, found = tables
    seeds, table = found["seeds"], found["table"]
    budget = EPOCHS * EPISODES_PER_EPOCH
    for percent in (50, 90):
        reached, time = seeds[f"reached_{percent}"], seeds[f"episodes_to_{percent}"]
        assert sorted(set(reached)) == [0.0, 1.0]
        assert (time[reached == 0] == budget).all() and (time[reached == 1] < budget).any()
        assert table[f"episodes_to_{percent}"].isna().any() and table[f"episodes_to_{percent}"].notna().any()
        assert table[f"reached_{percent}"].between(0, 1, inclusive="neither").any()
    assert ((seeds["reached_50"] == 1) & (seeds["episodes_to_50"] == budget)).any()
    assert table[["test_success_ci_low", "test_success_median_low", "test_success_median_high"]].notna().all().all()
    rates = found["evaluations"].groupby(["cell", "train_seed"])["test_success_rate"].mean()
    pooled = seeds.set_index(["cell", "train_seed"])["test_success"]
    assert ((pooled - rates.loc[pooled.index]).abs() > 1e-3).sum() >= len(seeds) // 2


def test_no_running_mean_of_the_study_sits_on_a_threshold(tables):
    """A guard on this file's input: where a running mean sat on a level, the order of a float
    sum would decide whether it is reached, and the independent computation could differ from
    the code's without either being wrong."""
    study, _ = tables
    reference_success = np.mean([pooled(run)[1] / pooled(run)[0]
                                 for (label, _), run in study.items() if label == "100:0:REF"])
    for run in study.values():
        success = np.array([point["test_success_rate"] for point in run["curve"]])
        means = np.array([success[max(0, i - 4): i + 1].mean() for i in range(EPOCHS)])
        for fraction in (0.5, 0.9):
            assert np.abs(means - fraction * reference_success).min() > 1e-9


def test_curves_csv_is_every_runs_curve_with_its_cell(tables):
    study, found = tables
    rows = [{"cell": label, "P": Cell.parse(label).probability, "B": Cell.parse(label).bonus,
             "N": Cell.parse(label).stage, "train_seed": train_seed, **point}
            for (label, train_seed), run in study.items() for point in run["curve"]]
    assert_frame_matches(found["curves"], pd.DataFrame(rows))


def test_seeds_csv_column_by_column(tables):
    study, found = tables
    assert_frame_matches(found["seeds"], expected_seeds(study)[list(output_columns.SEEDS)])


def test_table_csv_column_by_column(tables):
    study, found = tables
    expected = expected_table(study, expected_seeds(study))
    assert expected[["test_success_median_low", "test_success_median_high"]].notna().all().all()
    assert_frame_matches(found["table"], expected[list(output_columns.TABLE)])


def test_evaluations_csv_has_one_row_per_evaluation(tables):
    study, found = tables
    rows = [{"cell": label, "P": Cell.parse(label).probability, "B": Cell.parse(label).bonus,
             "N": Cell.parse(label).stage, "train_seed": train_seed, "test_seed": test_seed,
             "test_episodes": len(outcome), "test_successes": sum(outcome), "test_reward": np.mean(returns),
             "test_success_rate": np.mean(outcome)}
            for (label, train_seed), run in study.items() for test_seed, (outcome, returns) in run["evaluations"].items()]
    assert_frame_matches(found["evaluations"], pd.DataFrame(rows))


def test_stage_rewards_csv_has_the_rollout_and_replay_rows_of_every_run(tables):
    study, found = tables
    rows = []
    for (label, train_seed), run in study.items():
        cell = Cell.parse(label)
        columns = {"cell": label, "P": cell.probability, "B": cell.bonus, "N": cell.stage, "train_seed": train_seed}
        # In the run record's key order, which its JSON file sorts.
        for stage in sorted(run["stages"]):
            totals = run["stages"][stage]
            rows.append({**columns, "source": "rollout", "goal": "original", "stage": stage, "steps": totals["steps"],
                         "reward_sum": totals["reward_sum"], "bonus_steps": totals["bonus_steps"],
                         "drawn_steps": np.nan})
        for key, totals in sorted(REPLAY.items()):
            goal, stage = key.split("/")
            rows.append({**columns, "source": "replay", "goal": goal, "stage": stage, "steps": totals["transitions"],
                         "reward_sum": totals["reward_sum"], "bonus_steps": totals["bonus_transitions"],
                         "drawn_steps": totals["drawn_transitions"]})
    assert_frame_matches(found["stage_rewards"], pd.DataFrame(rows))


def test_timing_and_provenance_csv_hold_each_runs_record(tables):
    study, found = tables
    timing = [{"cell": label, "train_seed": train_seed, "episodes": EPOCHS * EPISODES_PER_EPOCH,
               "seconds": run["seconds"], "device": "cpu"} for (label, train_seed), run in study.items()]
    assert_frame_matches(found["timing"], pd.DataFrame(timing))
    names = ("git_commit", "git_dirty", "hostname", "cpu", "torch_threads", "device_name", "platform")
    provenance = [{"cell": label, "train_seed": train_seed, **{name: provenance_of(label, train_seed)[name]
                                                               for name in names},
                   "code_parts": code_parts_by_hand(train_seed)}
                  for label, train_seed in study]
    expected = pd.DataFrame(provenance)
    got = found["provenance"]
    assert list(got.columns) == list(expected.columns)
    assert got["git_commit"].map(lambda value: f"{int(value):040d}").tolist() == expected["git_commit"].tolist()
    assert_frame_matches(got.drop(columns="git_commit"), expected.drop(columns="git_commit"))
