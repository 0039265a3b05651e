"""Episode replay buffer with HER sampling and the bonus applied at replay time.

As in baselines, whole episodes are stored and no reward is: every sampled transition's
reward is recomputed from (ag', g). What is stored besides is the per-step bonus draw, so
that a transition replayed with its original goal carries the bonus it was experienced
with, and a relabelled one carries none.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bonus_her.cells import Cell
from bonus_her.her import HerIndices, sample_her_indices
from bonus_her.reward import bonus_reward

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


def her_transitions(
    episodes: Episodes,
    indices: HerIndices,
    reward_function: RewardFunction,
    cell: Cell,
) -> Transitions:
    """Gather the transitions that `indices` name and give them their training reward."""
    rows, t = indices.episode, indices.t
    goal = episodes.goal[rows, t]
    future_goal = episodes.achieved_goal[rows, indices.future_t]
    goal = np.where(indices.relabelled[:, None], future_goal, goal)
    next_achieved = episodes.achieved_goal[rows, t + 1]
    original = np.asarray(reward_function(next_achieved, goal, None), np.float32)
    keeps_goal_and_drew = np.logical_and(~indices.relabelled, episodes.bonus_drawn[rows, t])
    reward = bonus_reward(original, keeps_goal_and_drew, cell)
    return Transitions(
        obs=episodes.obs[rows, t],
        next_obs=episodes.obs[rows, t + 1],
        goal=goal,
        action=episodes.action[rows, t],
        reward=reward,
        relabelled=indices.relabelled,
        original_reward=original,
        episode=rows,
        t=t,
    )


class ReplayBuffer:
    """One worker's buffer: up to buffer_size // T episodes; when full, new ones overwrite random slots."""

    def __init__(self, capacity_episodes: int, horizon: int, obs_dim: int, goal_dim: int, action_dim: int):
        self.capacity = capacity_episodes
        self.horizon = horizon
        # np.zeros maps pages lazily, so a short run does not pay for the full capacity.
        self.storage = Episodes(
            obs=np.zeros((capacity_episodes, horizon + 1, obs_dim), np.float32),
            achieved_goal=np.zeros((capacity_episodes, horizon + 1, goal_dim), np.float32),
            goal=np.zeros((capacity_episodes, horizon, goal_dim), np.float32),
            action=np.zeros((capacity_episodes, horizon, action_dim), np.float32),
            bonus_drawn=np.zeros((capacity_episodes, horizon), bool),
            success=np.zeros((capacity_episodes, horizon), np.float32),
            reward=np.zeros((capacity_episodes, horizon), np.float32),
        )
        self.size = 0

    def storage_slots(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """Where the next `count` episodes go (baselines replay_buffer._get_storage_idx)."""
        if self.size + count <= self.capacity:
            slots = np.arange(self.size, self.size + count)
        elif self.size < self.capacity:
            overflow = count - (self.capacity - self.size)
            slots = np.concatenate([np.arange(self.size, self.capacity), rng.integers(0, self.size, overflow)])
        else:
            slots = rng.integers(0, self.capacity, count)
        self.size = min(self.capacity, self.size + count)
        return slots

    def store(self, episodes: Episodes, rng: np.random.Generator) -> None:
        slots = self.storage_slots(len(episodes), rng)
        for name in Episodes.__dataclass_fields__:
            getattr(self.storage, name)[slots] = getattr(episodes, name)

    def sample(
        self, rng: np.random.Generator, batch_size: int, future_p: float, reward_function: RewardFunction, cell: Cell
    ) -> Transitions:
        indices = sample_her_indices(rng, self.size, self.horizon, batch_size, future_p)
        return her_transitions(self.storage, indices, reward_function, cell)

    def state_dict(self) -> dict:
        """The filled part of the buffer; views, since pickling a view stores just its data."""
        used = slice(0, self.size)
        return {"size": self.size, **{name: getattr(self.storage, name)[used] for name in Episodes.__dataclass_fields__}}

    def load_state_dict(self, state: dict) -> None:
        size = state["size"]
        if isinstance(size, bool) or not isinstance(size, int) or not 0 <= size <= self.capacity:
            raise ValueError(f"replay size {size!r} is not in 0..{self.capacity}")
        for name in Episodes.__dataclass_fields__:
            stored, target = state[name], getattr(self.storage, name)[:size]
            if stored.shape != target.shape:
                raise ValueError(f"replay array {name} has shape {stored.shape}, expected {target.shape}")
            target[...] = stored
        self.size = size


def sample_episodes(
    episodes: Episodes, rng: np.random.Generator, batch_size: int, future_p: float, reward_function: RewardFunction, cell: Cell
) -> Transitions:
    """HER-sample transitions from a batch of new episodes (used to update the normalisers)."""
    indices = sample_her_indices(rng, len(episodes), episodes.goal.shape[1], batch_size, future_p)
    return her_transitions(episodes, indices, reward_function, cell)
