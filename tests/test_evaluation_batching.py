"""Evaluation gives the same bits however many episodes run at once and at any thread count.

CPU matrix kernels choose their blocking by the batch's shape and the thread count, so a
real actor (baselines' 3 x 256 MLP) gives a row slightly different actions in batches of
different sizes. The evaluation therefore runs the policy on blocks of one fixed shape
(rollout.fixed_shape_policy); these tests use the real network, not a scripted agent.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from bonus_her.agent.ddpg import DDPG
from bonus_her.study.config import TrainConfig
from bonus_her.training.envs import env_dimensions, make_env
from bonus_her.training.evaluate import evaluate_policy
from bonus_her.training.rollout import POLICY_BLOCK_ROWS, fixed_shape_policy

ENV = "FetchReach-v4"


@pytest.fixture(scope="module")
def agent() -> DDPG:
    """Baselines-sized networks with their initial weights and normalisers fed real observations."""
    env = make_env(ENV)
    agent = DDPG(TrainConfig(env_id=ENV), *env_dimensions(env), generator=torch.Generator().manual_seed(3))
    observation = env.reset(seed=0)[0]
    rng = np.random.default_rng(0)
    obs = observation["observation"] + rng.normal(0, 0.1, (200, len(observation["observation"])))
    goal = observation["desired_goal"] + rng.normal(0, 0.1, (200, len(observation["desired_goal"])))
    agent.obs_normalizer.update(obs)
    agent.goal_normalizer.update(goal)
    return agent


@pytest.fixture
def inputs(agent) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1)
    return (rng.normal(0, 1, (37, agent.obs_normalizer.mean.shape[0])).astype(np.float32),
            rng.normal(0, 1, (37, agent.goal_normalizer.mean.shape[0])).astype(np.float32))


def actions_in_batches(policy, obs, goal, batch: int) -> np.ndarray:
    return np.concatenate([policy(obs[start:start + batch], goal[start:start + batch])
                           for start in range(0, len(obs), batch)])


@pytest.mark.parametrize("threads", [1, 2])
def test_a_rows_actions_do_not_depend_on_its_batch_or_the_threads(agent, inputs, threads):
    obs, goal = inputs
    policy = fixed_shape_policy(agent.act)
    previous = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        reference = policy(obs, goal)
        torch.set_num_threads(threads)
        for batch in (1, 2, 3, 4, 5, 10, 16, 17, 37):
            np.testing.assert_array_equal(actions_in_batches(policy, obs, goal, batch), reference,
                                          err_msg=f"batches of {batch} at {threads} threads")
    finally:
        torch.set_num_threads(previous)


def test_the_fixed_shape_policy_calls_blocks_of_its_rows_and_cuts_the_padding():
    calls = []

    def policy(obs, goal):
        calls.append(obs.shape[0])
        return obs[:, :2] + goal[:, :2]

    obs, goal = np.arange(40, dtype=np.float32).reshape(20, 2), np.ones((20, 2), np.float32)
    actions = fixed_shape_policy(policy, rows=8)(obs, goal)
    assert calls == [8, 8, 8]
    np.testing.assert_array_equal(actions, obs + 1)
    assert POLICY_BLOCK_ROWS == 16


def test_evaluation_acts_the_same_for_any_number_of_parallel_episodes_and_threads(agent, monkeypatch):
    """Every (observation, goal) the evaluation meets gets the same action bits; an action one
    bit off would lead the episode to other observations, so the records would differ."""
    previous, seen = torch.get_num_threads(), []
    original_act = DDPG.act

    def recording_act(self, obs, goal):
        actions = original_act(self, obs, goal)
        seen[-1].update((o.tobytes() + g.tobytes(), a.tobytes()) for o, g, a in zip(obs, goal, actions))
        return actions

    monkeypatch.setattr(DDPG, "act", recording_act)
    results = []
    try:
        for parallel, threads in ((1, 1), (3, 1), (10, 1), (4, 2), (7, 2)):
            torch.set_num_threads(threads)
            seen.append({})
            results.append(evaluate_policy(agent, ENV, 20, seed=5, episodes=7, parallel=parallel))
    finally:
        torch.set_num_threads(previous)
    padding = (np.zeros_like(agent.obs_normalizer.mean, np.float32).tobytes()
               + np.zeros_like(agent.goal_normalizer.mean, np.float32).tobytes())
    visited = [{key: value for key, value in record.items() if key != padding} for record in seen]
    assert len(visited[0]) == 7 * 20
    for record, result in zip(visited[1:], results[1:]):
        assert record == visited[0]
        assert result["returns"] == results[0]["returns"] and result["successes"] == results[0]["successes"]
