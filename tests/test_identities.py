"""Identities of the paper's own table, on real FetchSlide-v4 episodes with a training agent."""

import dataclasses

import numpy as np
import pytest

from bonus_her.cells import Cell
from bonus_her.train import Trainer, episode_statistics


def cycle_returns(config, label: str, cycles: int = 3):
    trainer = Trainer(Cell.parse(label), config, seed=3)
    returns, plain = [], []
    for _ in range(cycles):
        episodes = trainer.run_cycle()
        returns.append(episode_statistics(episodes, trainer.cell)[0])
        plain.append(episodes.reward.sum(axis=1, dtype=np.float64))
    return np.concatenate(returns), np.concatenate(plain), trainer


def test_always_minus_one_at_the_goal_gives_exactly_minus_60(tiny_config):
    returns, plain, trainer = cycle_returns(tiny_config, "0:-1:G")
    np.testing.assert_array_equal(returns, -60.0)
    assert trainer.progress.run.mean_reward == -60.0
    assert len(returns) == 12 and tiny_config.horizon == 60


def test_always_plus_one_off_the_goal_gives_exactly_zero(tiny_config):
    returns, _, trainer = cycle_returns(tiny_config, "0:+1:NG")
    np.testing.assert_array_equal(returns, 0.0)
    assert trainer.progress.run.mean_reward == 0.0


def test_reference_cell_is_the_plain_env_return(tiny_config):
    returns, plain, _ = cycle_returns(tiny_config, "100:0:REF")
    np.testing.assert_array_equal(returns, plain)
    assert (plain >= -60).all() and (plain <= 0).all()


def test_stored_draws_rate_and_effect(tiny_config):
    """90:-15:NG: about 10% of failing steps cost -16 instead of -1."""
    config = dataclasses.replace(tiny_config, n_batches=1)
    trainer = Trainer(Cell.parse("90:-15:NG"), config, seed=4)
    drawn, steps = 0, 0
    for _ in range(4):
        episodes = trainer.run_cycle()
        returns, _ = episode_statistics(episodes, trainer.cell)
        failing_drawn = (episodes.bonus_drawn & (episodes.reward < 0)).sum(axis=1)
        np.testing.assert_array_equal(returns, episodes.reward.sum(axis=1) - 15 * failing_drawn)
        drawn += episodes.bonus_drawn.sum()
        steps += episodes.bonus_drawn.size
    assert abs(drawn / steps - 0.1) < 5 * np.sqrt(0.09 / steps)


@pytest.mark.parametrize("label", ["0:-1:G", "100:0:REF"])
def test_episodes_are_real_physics(tiny_config, label):
    _, _, trainer = cycle_returns(tiny_config, label, cycles=1)
    assert type(trainer.envs[0]).__name__ == "MujocoFetchSlideEnv"


def test_stage_totals_count_every_step_once(tiny_config):
    trainer = Trainer(Cell.parse("30:-2:NG"), tiny_config, seed=5)
    episodes = [trainer.run_cycle() for _ in range(2)]
    stages = trainer.progress.stages
    steps = sum(len(batch) * tiny_config.horizon for batch in episodes)
    assert stages["NG"].steps + stages["G"].steps == steps
    assert stages["NG"].reward_sum + stages["G"].reward_sum == trainer.progress.run.reward
    # The bonus only applies to NG steps here, and those are all -1: reward = -steps - 2 * bonus steps.
    assert stages["G"].bonus_steps == 0
    assert stages["NG"].reward_sum == -stages["NG"].steps - 2 * stages["NG"].bonus_steps
