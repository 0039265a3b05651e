"""Real gymnasium-robotics environments, seeded per episode.

Each episode resets its env with its own seed, derived from (base seed, stream, index)
with numpy's SeedSequence. The Fetch envs call mj_resetData on reset, so an episode
depends on its seed alone: not on which env instance ran it, on how many run in
parallel, or on the episodes before it. That makes training resumable without saving
simulator state and evaluation independent of its batching.
"""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np

from bonus_her.study.tasks import check_env_id
from bonus_her.training.lean_fetch import gymnasium_robotics, lean_or_own_step

gymnasium.register_envs(gymnasium_robotics)

TRAIN_STREAM = 1
EPOCH_TEST_STREAM = 2
EVALUATION_STREAM = 3
PROBE_STREAM = 4  # bonus_her.training.critic_probe's episodes and draws


def make_env(env_id: str, lean_step: bool = True):
    """The env that rollouts step: its lean step (lean_fetch) where `lean_step` and verified,
    else the unwrapped goal env itself. No time limit either way, since every caller runs its
    own number of steps per episode (the config's horizon)."""
    check_env_id(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gymnasium.make(env_id).unwrapped
    return lean_or_own_step(env) if lean_step else env


def episode_seed(base_seed: int, stream: int, index: int) -> int:
    """A reset seed for one episode, independent for every (base, stream, index)."""
    return int(np.random.SeedSequence([base_seed, stream, index, 0]).generate_state(1)[0])


def env_dimensions(env) -> tuple[int, int, int]:
    """(observation, goal, action) sizes."""
    spaces = env.observation_space.spaces
    return (
        spaces["observation"].shape[0],
        spaces["desired_goal"].shape[0],
        env.action_space.shape[0],
    )
