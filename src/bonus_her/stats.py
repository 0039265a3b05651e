"""Interval estimates of a cell's test success over training x test seeds, with rliable.

The scores of a cell form a (training seeds x test seeds) matrix: rliable's runs x tasks.
Its stratified bootstrap resamples training seeds within each test seed, so the interval
shows how much the result depends on the training seed; with a single training seed it
collapses to the point estimate (the paper's protocol measures no such spread).
"""

from __future__ import annotations

import warnings

import numpy as np
from rliable import library as rly
from rliable import metrics

BOOTSTRAP_REPS = 2000
BOOTSTRAP_SEED = 20261212
CONFIDENCE = 0.95


def _mean_and_iqm(scores: np.ndarray) -> np.ndarray:
    return np.array([metrics.aggregate_mean(scores), metrics.aggregate_iqm(scores)])


def interval_estimates(scores: np.ndarray) -> dict[str, float]:
    """Mean and IQM of a (runs x tasks) score matrix, each with its 95% stratified bootstrap CI.

    rliable 1.2's StratifiedBootstrap draws its resamples from numpy's global generator and
    ignores `random_state`, so the global state is seeded here and restored afterwards.
    """
    scores = np.asarray(scores, np.float64)
    saved = np.random.get_state()
    np.random.seed(BOOTSTRAP_SEED)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # arch's notice about random_state
            points, intervals = rly.get_interval_estimates(
                {"cell": scores},
                _mean_and_iqm,
                reps=BOOTSTRAP_REPS,
                confidence_interval_size=CONFIDENCE,
                random_state=np.random.RandomState(BOOTSTRAP_SEED),
            )
    finally:
        np.random.set_state(saved)
    (mean, iqm), ((mean_low, iqm_low), (mean_high, iqm_high)) = points["cell"], intervals["cell"]
    return {
        "mean": float(mean), "mean_ci_low": float(mean_low), "mean_ci_high": float(mean_high),
        "iqm": float(iqm), "iqm_ci_low": float(iqm_low), "iqm_ci_high": float(iqm_high),
    }


def seed_spread(scores: np.ndarray) -> float:
    """Std (ddof = 1) over training seeds of each seed's mean over test seeds; NaN for one seed."""
    per_seed = np.asarray(scores, np.float64).mean(axis=1)
    return float(np.std(per_seed, ddof=1)) if len(per_seed) > 1 else float("nan")
