"""Identities of the paper's own table, on real FetchSlide-v4 episodes with a training agent."""

import dataclasses

import numpy as np
import pytest

from bonus_her.study.cells import Cell
from bonus_her.training.progress import episode_statistics
from bonus_her.training.train import Trainer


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
    assert trainer.progress.run.mean_reward() == -60.0
    assert len(returns) == 12 and tiny_config.horizon == 60


def test_always_plus_one_off_the_goal_gives_exactly_zero(tiny_config):
    returns, _, trainer = cycle_returns(tiny_config, "0:+1:NG")
    np.testing.assert_array_equal(returns, 0.0)
    assert trainer.progress.run.mean_reward() == 0.0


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
    assert type(trainer.envs[0].env).__name__ == "MujocoFetchSlideEnv"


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


# ---- real episodes that reach the goal: G-stage steps on real physics ----------------------

REACH = {"env_id": "FetchReach-v4", "horizon": 30, "episodes": 8, "n_cycles": 1, "n_batches": 1, "batch_size": 16,
         "n_test_rollouts": 1, "hidden_units": 16, "buffer_size": 30 * 40}


def reach_the_goal(obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """A scripted controller: the gripper (obs[:3]) moves to the goal and stays there, so every
    episode has failing steps first and goal steps after, in the real simulator."""
    action = np.zeros((len(obs), 4), np.float32)
    action[:, :3] = np.clip(4 * (goal - obs[:, :3]), -1, 1)
    return action


def scripted_cycle(label: str, seed: int = 11):
    from bonus_her.study.config import TrainConfig

    trainer = Trainer(Cell.parse(label), TrainConfig(**REACH), seed=seed)
    trainer.exploring_policy = reach_the_goal
    episodes = trainer.run_cycle()
    reached = episodes.reward == 0
    assert (reached.any(axis=1) & (~reached).any(axis=1)).sum() >= 2, "the identities need episodes of both stages"
    return trainer, episodes, reached


@pytest.mark.parametrize(
    ("label", "expected_return"),
    [
        ("0:-1:G", lambda g, ng, drawn: -(g + ng)),  # every step -1, whatever the stage
        ("0:+1:B", lambda g, ng, drawn: g),  # NG steps -1 + 1 = 0, G steps 0 + 1
        ("0:+1:G", lambda g, ng, drawn: g - ng),
        ("0:+1:NG", lambda g, ng, drawn: 0 * g),
        ("0:-5:B", lambda g, ng, drawn: -5 * g - 6 * ng),
        ("0:+10:G", lambda g, ng, drawn: 10 * g - ng),
        ("100:0:REF", lambda g, ng, drawn: -ng),
    ],
)
def test_training_returns_with_goal_steps(label, expected_return):
    trainer, episodes, reached = scripted_cycle(label)
    g, ng = reached.sum(axis=1), (~reached).sum(axis=1)
    returns, successes = episode_statistics(episodes, trainer.cell)
    np.testing.assert_array_equal(returns, expected_return(g, ng, episodes.bonus_drawn))
    np.testing.assert_array_equal(successes, episodes.success[:, -1])
    assert trainer.progress.run.reward == returns.sum()
    assert trainer.progress.stages["G"].steps == g.sum() and trainer.progress.stages["NG"].steps == ng.sum()


def test_partial_bonus_lands_on_drawn_goal_steps_only():
    trainer, episodes, reached = scripted_cycle("50:-3:G")
    drawn = episodes.bonus_drawn
    returns, _ = episode_statistics(episodes, trainer.cell)
    np.testing.assert_array_equal(returns, -(~reached).sum(axis=1) - 3 * (reached & drawn).sum(axis=1))
    assert (reached & drawn).any() and (reached & ~drawn).any() and (~reached & drawn).any()
    stages = trainer.progress.stages
    assert stages["G"].bonus_steps == (reached & drawn).sum() and stages["NG"].bonus_steps == 0


def test_success_is_the_final_steps_success():
    trainer, episodes, _ = scripted_cycle("100:0:REF")
    assert episodes.success[:, -1].all()
    assert trainer.progress.run.success_rate() == 1.0


def test_replayed_rewards_on_real_episodes():
    """Original-goal transitions carry r + B where drawn and the stage matches; relabelled ones
    carry exactly the env's reward for (ag', future goal): both stages occur among them."""
    trainer, episodes, _ = scripted_cycle("50:-4:NG")
    env = trainer.envs[0]
    buffer = trainer.buffers[0]
    batch = buffer.sample(np.random.default_rng(0), 4000, trainer.sampler)
    relabelled = batch.relabelled
    storage = buffer.storage
    rows, t = batch.episode, batch.t
    original_goal_reward = env.compute_reward(storage.achieved_goal[rows, t + 1], storage.goal[rows, t], None)
    keeps = ~relabelled
    np.testing.assert_array_equal(batch.goal[keeps], storage.goal[rows, t][keeps])
    expected = original_goal_reward + np.where(storage.bonus_drawn[rows, t] & (original_goal_reward < 0), -4.0, 0.0)
    np.testing.assert_array_equal(batch.reward[keeps], expected[keeps])
    relabelled_reward = env.compute_reward(storage.achieved_goal[rows, t + 1], batch.goal, None)
    np.testing.assert_array_equal(batch.reward[relabelled], relabelled_reward[relabelled])
    assert set(np.unique(batch.reward[relabelled])) == {-1.0, 0.0}
    assert (batch.reward[keeps] == -5).any()
