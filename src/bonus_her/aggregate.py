"""Collect a run's per-cell outputs into the results table and the learning curves.

Every number is computed from the files the train and evaluate jobs wrote. The std columns
are population std (ddof = 0) over the evaluations of a cell, one per (test seed, training
seed), as the paper's std over its 5 test seeds; intervals are rliable's (bonus_her.stats).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from bonus_her.atomic import write_text_atomic
from bonus_her.cells import REFERENCE, Cell
from bonus_her.layout import cell_seed_dir, evaluation_path
from bonus_her.stats import interval_estimates, seed_spread
from bonus_her.study import Study

FLOAT_FORMAT = "%.6f"
TABLE_COLUMNS = (
    "id", "cell", "P", "B", "N", "train_seeds", "test_reward_mean", "test_reward_std", "test_success_mean",
    "test_success_std", "train_reward", "train_success", "episodes", "auc_test_success",
    "episodes_to_50", "episodes_to_90", "test_success_iqm", "test_success_iqm_ci_low", "test_success_iqm_ci_high",
    "test_success_mean_ci_low", "test_success_mean_ci_high", "seed_spread_success",
)
EVALUATION_COLUMNS = ("cell", "P", "B", "N", "train_seed", "test_seed", "test_reward", "test_success_rate")
STAGE_COLUMNS = ("cell", "P", "B", "N", "train_seed", "stage", "steps", "reward_sum", "bonus_steps")
CURVE_COLUMNS = (
    "cell", "P", "B", "N", "train_seed", "epoch", "episodes", "updates", "train_reward", "train_success_rate",
    "test_reward", "test_success_rate",
)


def read_json(path: Path) -> dict:
    return json.loads(Path(path).read_text())


def cell_columns(cell: Cell) -> dict:
    return {"cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage}


def collect_evaluations(study: Study, results: Path) -> pd.DataFrame:
    """One row per (cell, training seed, test seed): that evaluation's mean reward and success."""
    rows = []
    for cell in study.cells:
        for seed in study.train_seeds:
            for test_seed in study.test_seeds:
                result = read_json(evaluation_path(results, cell, seed, test_seed))
                rows.append(
                    {**cell_columns(cell), "train_seed": seed, "test_seed": test_seed,
                     "test_reward": result["test_reward"], "test_success_rate": result["test_success_rate"]}
                )
    return pd.DataFrame(rows, columns=list(EVALUATION_COLUMNS))


def read_summaries(study: Study, results: Path) -> dict[tuple[Cell, int], dict]:
    """Every training job's train.json, keyed by (cell, training seed)."""
    return {
        (cell, seed): read_json(cell_seed_dir(results, cell, seed) / "train.json")
        for cell in study.cells
        for seed in study.train_seeds
    }


def collect_stage_rewards(study: Study, summaries: dict[tuple[Cell, int], dict]) -> pd.DataFrame:
    """Training steps and rewards per stage (NG, G) of each (cell, seed), for the reward check."""
    rows = []
    for cell in study.cells:
        for seed in study.train_seeds:
            for stage, totals in summaries[cell, seed]["stage_rewards"].items():
                rows.append({**cell_columns(cell), "train_seed": seed, "stage": stage, **totals})
    return pd.DataFrame(rows, columns=list(STAGE_COLUMNS))


def collect_curves(study: Study, results: Path) -> pd.DataFrame:
    frames = []
    for cell in study.cells:
        for seed in study.train_seeds:
            curve = pd.read_csv(cell_seed_dir(results, cell, seed) / "curve.csv")
            curve.insert(0, "train_seed", seed)
            for position, (name, value) in enumerate(cell_columns(cell).items()):
                curve.insert(position, name, value)
            frames.append(curve)
    return pd.concat(frames, ignore_index=True)[list(CURVE_COLUMNS)]


def episodes_to_reach(curve: pd.DataFrame, threshold: float) -> float:
    """Training episodes at the first epoch whose seed-mean test success reaches threshold."""
    reached = curve[curve["test_success_rate"] >= threshold]
    return float(reached["episodes"].iloc[0]) if len(reached) else float("nan")


def sample_efficiency(curve: pd.DataFrame, reference_success: float | None) -> dict[str, float]:
    """Normalised area under the test-success curve, and episodes to 50% / 90% of the reference."""
    mean_curve = curve.groupby("epoch", sort=True)[["episodes", "test_success_rate"]].mean()
    metrics = {"auc_test_success": float(mean_curve["test_success_rate"].mean())}
    for percent in (50, 90):
        metrics[f"episodes_to_{percent}"] = (
            episodes_to_reach(mean_curve, percent / 100 * reference_success)
            if reference_success
            else float("nan")
        )
    return metrics


def success_matrix(tests: pd.DataFrame) -> np.ndarray:
    """Test success as a (training seeds x test seeds) matrix: rliable's (runs x tasks)."""
    return tests.pivot(index="train_seed", columns="test_seed", values="test_success_rate").to_numpy()


def build_table(
    study: Study, summaries: dict[tuple[Cell, int], dict], curves: pd.DataFrame, evaluations: pd.DataFrame
) -> pd.DataFrame:
    reference_tests = evaluations[evaluations["cell"] == REFERENCE.label]
    reference_success = float(reference_tests["test_success_rate"].mean()) if len(reference_tests) else None
    rows = []
    for cell in study.cells:
        runs = [summaries[cell, seed] for seed in study.train_seeds]
        tests = evaluations[evaluations["cell"] == cell.label]
        successes = success_matrix(tests)
        intervals = interval_estimates(successes)
        rows.append(
            {
                "id": study.cell_id(cell),
                **cell_columns(cell),
                "train_seeds": len(runs),
                "test_reward_mean": tests["test_reward"].mean(),
                "test_reward_std": tests["test_reward"].std(ddof=0),
                "test_success_mean": tests["test_success_rate"].mean(),
                "test_success_std": tests["test_success_rate"].std(ddof=0),
                "train_reward": float(np.mean([run["train_reward"] for run in runs])),
                "train_success": float(np.mean([run["train_success_rate"] for run in runs])),
                "episodes": int(runs[0]["episodes"]),
                **sample_efficiency(curves[curves["cell"] == cell.label], reference_success),
                "test_success_iqm": intervals["iqm"],
                "test_success_iqm_ci_low": intervals["iqm_ci_low"],
                "test_success_iqm_ci_high": intervals["iqm_ci_high"],
                "test_success_mean_ci_low": intervals["mean_ci_low"],
                "test_success_mean_ci_high": intervals["mean_ci_high"],
                "seed_spread_success": seed_spread(successes),
            }
        )
    return pd.DataFrame(rows, columns=list(TABLE_COLUMNS))


def collect_timing(study: Study, summaries: dict[tuple[Cell, int], dict]) -> pd.DataFrame:
    """Wall time per training job: kept apart from table.csv, which must be deterministic."""
    rows = []
    for cell in study.cells:
        for seed in study.train_seeds:
            run = summaries[cell, seed]
            rows.append({"cell": cell.label, "train_seed": seed, "episodes": run["episodes"],
                         "seconds": run["seconds"], "device": run["device"]})
    return pd.DataFrame(rows)


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    write_text_atomic(path, frame.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n"))
