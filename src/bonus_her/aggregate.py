"""Collect a run's per-cell outputs into the results table and the learning curves.

Every number is computed from the files the train and evaluate jobs wrote. Standard
deviations are population std (ddof = 0) over the evaluations of a cell: one per test seed
and training seed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from bonus_her.atomic import write_text_atomic
from bonus_her.cells import REFERENCE, Cell
from bonus_her.layout import cell_seed_dir, evaluation_path
from bonus_her.study import Study

FLOAT_FORMAT = "%.6f"
TABLE_COLUMNS = (
    "id", "cell", "P", "B", "N", "train_seeds", "test_reward_mean", "test_reward_std", "test_success_mean",
    "test_success_std", "train_reward", "train_success", "episodes", "auc_test_success",
    "episodes_to_50", "episodes_to_90",
)
CURVE_COLUMNS = (
    "cell", "P", "B", "N", "train_seed", "epoch", "episodes", "updates", "train_reward", "train_success_rate",
    "test_reward", "test_success_rate",
)


def read_json(path: Path) -> dict:
    return json.loads(Path(path).read_text())


def evaluations(study: Study, results: Path, cell: Cell) -> pd.DataFrame:
    """One row per (training seed, test seed): that evaluation's mean reward and success."""
    rows = []
    for seed in study.train_seeds:
        for test_seed in study.test_seeds:
            result = read_json(evaluation_path(results, cell, seed, test_seed))
            rows.append(
                {"train_seed": seed, "test_seed": test_seed, "test_reward": result["test_reward"],
                 "test_success_rate": result["test_success_rate"]}
            )
    return pd.DataFrame(rows)


def collect_curves(study: Study, results: Path) -> pd.DataFrame:
    frames = []
    for cell in study.cells:
        for seed in study.train_seeds:
            curve = pd.read_csv(cell_seed_dir(results, cell, seed) / "curve.csv")
            curve.insert(0, "train_seed", seed)
            for position, (name, value) in enumerate(
                (("cell", cell.label), ("P", cell.probability), ("B", cell.bonus), ("N", cell.stage))
            ):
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


def build_table(study: Study, results: Path, curves: pd.DataFrame) -> pd.DataFrame:
    evaluated = {cell: evaluations(study, results, cell) for cell in study.cells}
    reference_success = (
        float(evaluated[REFERENCE]["test_success_rate"].mean()) if REFERENCE in evaluated else None
    )
    rows = []
    for cell in study.cells:
        runs = [read_json(cell_seed_dir(results, cell, seed) / "train.json") for seed in study.train_seeds]
        tests = evaluated[cell]
        rows.append(
            {
                "id": study.cell_id(cell),
                "cell": cell.label,
                "P": cell.probability,
                "B": cell.bonus,
                "N": cell.stage,
                "train_seeds": len(runs),
                "test_reward_mean": tests["test_reward"].mean(),
                "test_reward_std": tests["test_reward"].std(ddof=0),
                "test_success_mean": tests["test_success_rate"].mean(),
                "test_success_std": tests["test_success_rate"].std(ddof=0),
                "train_reward": float(np.mean([run["train_reward"] for run in runs])),
                "train_success": float(np.mean([run["train_success_rate"] for run in runs])),
                "episodes": int(runs[0]["episodes"]),
                **sample_efficiency(curves[curves["cell"] == cell.label], reference_success),
            }
        )
    return pd.DataFrame(rows, columns=list(TABLE_COLUMNS))


def collect_timing(study: Study, results: Path) -> pd.DataFrame:
    """Wall time per training job: kept apart from table.csv, which must be deterministic."""
    rows = []
    for cell in study.cells:
        for seed in study.train_seeds:
            run = read_json(cell_seed_dir(results, cell, seed) / "train.json")
            rows.append({"cell": cell.label, "train_seed": seed, "episodes": run["episodes"],
                         "seconds": run["seconds"], "device": run["device"]})
    return pd.DataFrame(rows)


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    write_text_atomic(path, frame.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n"))
