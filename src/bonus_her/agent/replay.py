"""Episode replay buffer with HER sampling and the bonus applied at replay time.

As in baselines, whole episodes are stored and no reward is: every sampled transition's
reward is recomputed from (ag', g). What is stored besides is the per-step bonus draw, so
that a transition replayed with its original goal carries the bonus it was experienced
with, and a relabelled one carries none.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bonus_her.agent.episodes import Episodes, RewardFunction, Transitions
from bonus_her.agent.her import HerIndices, sample_her_indices
from bonus_her.agent.reward import bonus_reward
from bonus_her.study.cells import Cell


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


def episode_bytes(horizon: int, obs_dim: int, goal_dim: int, action_dim: int) -> int:
    """Bytes of one stored episode in ReplayBuffer's arrays: T + 1 observations and achieved
    goals, T goals, actions, successes and rewards (float32), T bonus draws (bool)."""
    return 4 * ((horizon + 1) * (obs_dim + goal_dim) + horizon * (goal_dim + action_dim + 2)) + horizon


class ReplayBuffer:
    """One worker's buffer: up to buffer_size // T episodes; when full, new ones overwrite random slots."""

    def __init__(self, capacity_episodes: int, horizon: int, obs_dim: int, goal_dim: int, action_dim: int):
        self.capacity = capacity_episodes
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

    def sample(self, rng: np.random.Generator, batch_size: int, sampler: "HerSampler") -> Transitions:
        return sampler.sample(self.storage, self.size, rng, batch_size)

    def state_dict(self) -> dict:
        """The filled part of the buffer, as views: the checkpoint writer copies out just those bytes."""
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


@dataclass(frozen=True)
class HerSampler:
    """baselines' make_sample_her_transitions: what stays fixed for a run (the reward
    function, the cell's bonus rule, future_p) bound once; each call draws a batch."""

    reward_function: RewardFunction
    cell: Cell
    future_p: float

    def sample(self, episodes: Episodes, n_episodes: int, rng: np.random.Generator, batch_size: int) -> Transitions:
        """A batch from the first n_episodes of `episodes` (a buffer's filled part or a new batch)."""
        indices = sample_her_indices(rng, n_episodes, episodes.goal.shape[1], batch_size, self.future_p)
        return her_transitions(episodes, indices, self.reward_function, self.cell)
