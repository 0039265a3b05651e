"""Fig. 1's illustrative episode: a real episode's -1/0 rewards, with and without +1 bonuses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from bonus_her.agent.reward import bonus_reward, draw_bonus
from bonus_her.common.frames import write_csv
from bonus_her.study.cells import Cell
from bonus_her.training.envs import EVALUATION_STREAM, episode_seed, make_env
from bonus_her.training.evaluate import load_policy
from bonus_her.training.rollout import fixed_shape_policy, run_episodes

ILLUSTRATED_CELL = Cell(50, 1, "B")  # the paper's Fig. 1: +1 bonuses half of the time


def episode_example(model_path: Path, seed: int) -> pd.DataFrame:
    """The trained policy's first evaluation episode of `seed`, and a 50% draw of +1 bonuses."""
    agent, _ = load_policy(model_path)
    config = agent.config
    env = make_env(config.env_id)
    episode = run_episodes([env], [episode_seed(seed, EVALUATION_STREAM, 0)], config.horizon,
                           fixed_shape_policy(agent.act))
    drawn = draw_bonus(np.random.default_rng(seed).random(config.horizon), ILLUSTRATED_CELL.probability)
    reward = episode.reward[0]
    return pd.DataFrame(
        {
            "step": np.arange(1, config.horizon + 1),
            "reward": reward,
            "bonus_drawn": drawn.astype(int),
            "reward_with_bonus": bonus_reward(reward, drawn, ILLUSTRATED_CELL),
        }
    )


def write_episode_example(model_path: Path, seed: int, out: Path) -> None:
    write_csv(episode_example(model_path, seed), out)
