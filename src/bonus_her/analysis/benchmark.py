"""The learning benchmark: this trainer's plain-HER curves beside a published baselines-style one.

The published curves (package data `published_curves.csv`) are the median over 5 seeds of
the PyTorch port of baselines' HER, TianhongDai/hindsight-experience-replay, in its README
figure `figures/results.png` (commit fff9994): 8 MPI workers x 2 rollouts, 50 cycles x 40
batches of 256 per epoch (800 episodes), test success after each epoch. The values were
read off that figure by eye at the listed epochs (about +-0.03), on the -v1 tasks
(mujoco-py, gym); this project runs the -v4 tasks (mujoco bindings).

The figure's epoch k is read as "after k epochs of training": this run's curve.csv counts
epochs from 0, so its epoch e is the point after e + 1 epochs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from bonus_her.common.errors import UserError
from bonus_her.common.frames import require_columns, write_csv
from bonus_her.study.cells import REFERENCE
from bonus_her.study.published import published_curve

BENCHMARK_COLUMNS = (
    "epochs_trained", "episodes", "seeds", "median", "low", "high", "published", "difference", "published_curve",
)
NEEDED_CURVE_COLUMNS = ("cell", "train_seed", "epoch", "episodes", "test_success_rate")


def benchmark_table(curves: pd.DataFrame, name: str) -> pd.DataFrame:
    """Per epoch: the reference cell's median, lowest and highest test success over training
    seeds, and the published curve `name` where its figure was read (its difference to this
    median)."""
    published = published_curve(name)
    require_columns(curves, NEEDED_CURVE_COLUMNS, "learning curves")
    cell = REFERENCE.label
    runs = curves[curves["cell"] == cell]
    if runs.empty:
        raise UserError(f"the learning curves have no rows of cell {cell}; the benchmark compares that cell")
    by_epoch = runs.groupby("epoch", sort=True)
    table = pd.DataFrame({
        "epochs_trained": by_epoch["epoch"].first().to_numpy() + 1,
        "episodes": by_epoch["episodes"].first().to_numpy(),
        "seeds": by_epoch["train_seed"].nunique().to_numpy(),
        "median": by_epoch["test_success_rate"].median().to_numpy(),
        "low": by_epoch["test_success_rate"].min().to_numpy(),
        "high": by_epoch["test_success_rate"].max().to_numpy(),
    })
    lookup = dict(zip(published["epoch"].astype(int), published["test_success"].astype(float)))
    table["published"] = [lookup.get(int(epoch), np.nan) for epoch in table["epochs_trained"]]
    table["difference"] = table["median"] - table["published"]
    table["published_curve"] = name
    return table[list(BENCHMARK_COLUMNS)]


def largest_gap(table: pd.DataFrame, first_epoch: int, last_epoch: int) -> float:
    """The largest |median - published| over the published epochs in [first, last]; NaN if none."""
    window = table[(table["epochs_trained"] >= first_epoch) & (table["epochs_trained"] <= last_epoch)]
    gaps = window["difference"].abs().dropna()
    return float(gaps.max()) if len(gaps) else float("nan")


def write_benchmark(curves: Path, name: str, out: Path) -> None:
    write_csv(benchmark_table(pd.read_csv(curves), name), out)
