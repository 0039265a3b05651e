"""Run complete episodes on a set of envs in lockstep, with one batched policy call per step."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from bonus_her.agent.episodes import Episodes

Policy = Callable[[np.ndarray, np.ndarray], np.ndarray]

# Rows per call of a fixed-shape policy. CPU matrix kernels pick their blocking by the
# batch's shape and the thread count: a 3x256 MLP gives a row other bits (1e-8 to 2e-7) in a
# batch of 3 than in a batch of 16, or at 2 threads than at 1. In batches of exactly this
# many rows a row's actions depend on that row alone (measured on this project's 2-core Xeon
# at 1 to 8 threads, any position in the block, any other rows).
POLICY_BLOCK_ROWS = 16


def fixed_shape_policy(policy: Policy, rows: int = POLICY_BLOCK_ROWS) -> Policy:
    """`policy`, always called on batches of exactly `rows` rows (zero padding, then cut), so
    that its actions do not depend on how many episodes run at once."""

    def blocked(obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        actions = []
        for start in range(0, len(obs), rows):
            count = min(rows, len(obs) - start)
            padded_obs = np.zeros((rows, *obs.shape[1:]), obs.dtype)
            padded_goal = np.zeros((rows, *goal.shape[1:]), goal.dtype)
            padded_obs[:count], padded_goal[:count] = obs[start : start + count], goal[start : start + count]
            actions.append(policy(padded_obs, padded_goal)[:count])
        return np.concatenate(actions)

    return blocked


def run_episodes(
    envs: Sequence,
    seeds: Sequence[int],
    horizon: int,
    policy: Policy,
    bonus_draws: np.ndarray | None = None,
) -> Episodes:
    """One episode per env, each reset with its seed, exactly `horizon` steps long.

    `policy` maps (obs, goal) batches to actions; `bonus_draws` is the (E, T) bool array of
    the steps whose bonus was drawn (stored with the episode, not applied here).
    """
    n = len(envs)
    first = [env.reset(seed=seed)[0] for env, seed in zip(envs, seeds)]
    obs_dim, goal_dim = first[0]["observation"].shape[0], first[0]["desired_goal"].shape[0]
    obs = np.empty((n, horizon + 1, obs_dim), np.float32)
    achieved = np.empty((n, horizon + 1, goal_dim), np.float32)
    goal = np.empty((n, horizon, goal_dim), np.float32)
    reward = np.empty((n, horizon), np.float32)
    success = np.empty((n, horizon), np.float32)
    action_dim = envs[0].action_space.shape[0]
    actions = np.empty((n, horizon, action_dim), np.float32)
    for i, observation in enumerate(first):
        obs[i, 0] = observation["observation"]
        achieved[i, 0] = observation["achieved_goal"]
        goal[i, :] = observation["desired_goal"]
    for t in range(horizon):
        actions[:, t] = policy(obs[:, t], goal[:, t])
        for i, env in enumerate(envs):
            observation, step_reward, _, _, info = env.step(actions[i, t])
            obs[i, t + 1] = observation["observation"]
            achieved[i, t + 1] = observation["achieved_goal"]
            reward[i, t] = step_reward
            success[i, t] = info["is_success"]
    if bonus_draws is None:
        bonus_draws = np.zeros((n, horizon), bool)
    return Episodes(
        obs=obs, achieved_goal=achieved, goal=goal, action=actions,
        bonus_drawn=bonus_draws, success=success, reward=reward,
    )


def test_episodes(envs: Sequence, seeds: Sequence[int], horizon: int, policy: Policy) -> tuple[np.ndarray, np.ndarray]:
    """One episode per seed, run len(envs) at a time: (returns, final-step successes)."""
    returns, successes = [], []
    for start in range(0, len(seeds), len(envs)):
        batch_seeds = seeds[start : start + len(envs)]
        batch = run_episodes(envs[: len(batch_seeds)], batch_seeds, horizon, policy)
        returns.append(batch.reward.sum(axis=1, dtype=np.float64))
        successes.append(batch.success[:, -1])
    return np.concatenate(returns), np.concatenate(successes)
