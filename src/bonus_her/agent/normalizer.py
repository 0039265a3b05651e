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
        count = state["count"]
        if total.shape != self.sum.shape or sumsq.shape != self.sum.shape:
            raise ValueError(f"normaliser statistics of shape {total.shape}, expected {self.sum.shape}")
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ValueError(f"normaliser count {count!r} is not a non-negative integer")
        if not (np.all(np.isfinite(total)) and np.all(np.isfinite(sumsq))):
            raise ValueError("normaliser statistics that are not finite")
        self.sum, self.sumsq, self.count = total, sumsq, count
        if self.count:
            self._recompute()
