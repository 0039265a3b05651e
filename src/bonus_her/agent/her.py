"""Hindsight Experience Replay's `future` sampler (baselines her_sampler.py), as index maths.

For a sampled (episode, t) with t ~ U{0..T-1}, a fraction future_p of the batch gets its
goal relabelled to the achieved goal of a later step, ag[t + 1 + floor(U * (T - t))], an
index in [t + 1, T] of the T + 1 achieved goals an episode stores.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def future_probability(replay_k: int) -> float:
    """replay_k relabelled transitions per original one: future_p = 1 - 1 / (1 + k)."""
    return 1.0 - 1.0 / (1.0 + replay_k)


@dataclass(frozen=True)
class HerIndices:
    episode: np.ndarray  # (batch,) index of the stored episode
    t: np.ndarray  # (batch,) step of the transition, in [0, T - 1]
    relabelled: np.ndarray  # (batch,) True where the goal is replaced by a future one
    future_t: np.ndarray  # (batch,) index into ag of the new goal, in [t + 1, T]; t + 1 where not relabelled


def sample_her_indices(
    rng: np.random.Generator, n_episodes: int, horizon: int, batch_size: int, future_p: float
) -> HerIndices:
    """Draw the batch's episodes, steps and relabelling in the order baselines draws them."""
    episode = rng.integers(0, n_episodes, size=batch_size)
    t = rng.integers(0, horizon, size=batch_size)
    relabelled = rng.random(batch_size) < future_p
    offset = (rng.random(batch_size) * (horizon - t)).astype(np.int64)
    future_t = np.where(relabelled, t + 1 + offset, t + 1)
    return HerIndices(episode=episode, t=t, relabelled=relabelled, future_t=future_t)
