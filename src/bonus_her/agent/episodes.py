"""The data that flows from rollouts to replay to the update: episodes and transitions."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# The env's vectorised compute_reward(achieved_goal, desired_goal, info).
RewardFunction = Callable[[np.ndarray, np.ndarray, None], np.ndarray]


@dataclass
class Episodes:
    """A batch of E complete episodes of T steps."""

    obs: np.ndarray  # (E, T + 1, obs_dim)
    achieved_goal: np.ndarray  # (E, T + 1, goal_dim)
    goal: np.ndarray  # (E, T, goal_dim)
    action: np.ndarray  # (E, T, action_dim)
    bonus_drawn: np.ndarray  # (E, T) bool: u >= P/100 at that step
    success: np.ndarray  # (E, T) float32: info["is_success"] after each step
    reward: np.ndarray  # (E, T) float32: the env's original reward of each step

    def __len__(self) -> int:
        return self.obs.shape[0]


@dataclass
class Transitions:
    obs: np.ndarray
    next_obs: np.ndarray
    goal: np.ndarray
    action: np.ndarray
    reward: np.ndarray  # the training reward, bonus included
    relabelled: np.ndarray
    original_reward: np.ndarray  # compute_reward(ag', g) for the goal used: the transition's stage
    # Where each transition was gathered from, so that a check can look up its stored draw
    # by itself rather than trust the gathering.
    episode: np.ndarray
    t: np.ndarray
