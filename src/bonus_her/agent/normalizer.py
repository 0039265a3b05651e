"""Running mean/std normaliser of baselines her/normalizer.py (sums over the whole run).

std = sqrt(max(eps^2, E[x^2] - E[x]^2)); normalised values are clipped to +-clip_range.
Statistics accumulate in float64 (baselines uses float32) so that a 96,000-episode run
does not lose precision in its sums of squares.
"""

from __future__ import annotations

import numpy as np


class Normalizer:
    def __init__(self, size: int, eps: float, clip_range: float) -> None:
        self.eps = eps
        self.clip_range = clip_range
        self.sum = np.zeros(size, np.float64)
        self.sumsq = np.zeros(size, np.float64)
        self.count = 0
        self.mean = np.zeros(size, np.float64)
        self.std = np.ones(size, np.float64)

    def update(self, values: np.ndarray) -> None:
        """Add a batch of rows to the sums and recompute mean and std."""
        values = np.asarray(values, np.float64).reshape(-1, self.sum.shape[0])
        self.sum += values.sum(axis=0)
        self.sumsq += np.square(values).sum(axis=0)
        self.count += values.shape[0]
        self._recompute()

    def _recompute(self) -> None:
        self.mean = self.sum / self.count
        variance = self.sumsq / self.count - np.square(self.mean)
        self.std = np.sqrt(np.maximum(self.eps**2, variance))

    def normalize(self, values: np.ndarray) -> np.ndarray:
        return np.clip((values - self.mean) / self.std, -self.clip_range, self.clip_range)

    def state_dict(self) -> dict:
        return {"sum": self.sum.copy(), "sumsq": self.sumsq.copy(), "count": self.count}

    def load_state_dict(self, state: dict) -> None:
        total = np.array(state["sum"], np.float64)
        sumsq = np.array(state["sumsq"], np.float64)
        if total.shape != self.sum.shape or sumsq.shape != self.sum.shape:
            raise ValueError(f"normaliser statistics of shape {total.shape}, expected {self.sum.shape}")
        problem = statistics_problem(state)
        if problem is not None:
            raise ValueError(problem)
        self.sum, self.sumsq, self.count = total, sumsq, state["count"]
        if self.count:
            self._recompute()


def statistics_problem(state: dict) -> str | None:
    """Why a normaliser's saved statistics cannot come from any run, or None: a count that is
    not a whole number, sums that are not finite, a negative sum of squares, or a count of 0
    beside sums that are not 0 (each would give a mean and std that no data has)."""
    count = state["count"]
    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        return f"normaliser count {repr(count)[:40]} that is not a non-negative integer"
    total = np.asarray(state["sum"], np.float64)
    sumsq = np.asarray(state["sumsq"], np.float64)
    if not (np.all(np.isfinite(total)) and np.all(np.isfinite(sumsq))):
        return "normaliser statistics that are not finite"
    if np.any(sumsq < 0):
        return "normaliser statistics with a negative sum of squares"
    if count == 0 and (np.any(total != 0) or np.any(sumsq != 0)):
        return "normaliser statistics with a count of 0 beside non-zero sums"
    return None
