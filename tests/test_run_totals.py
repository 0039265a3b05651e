"""The run's totals that train.json reports and the bonus-rule check reads: each pinned on
small hand-made arrays, where every count and sum can be worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from bonus_her.agent.episodes import Episodes, Transitions
from bonus_her.files.run_files import REPLAY_KEYS
from bonus_her.study.cells import Cell
from bonus_her.training.progress import EpochTotals, ReplayTotals, StageTotals, add_replay_totals, episode_statistics


def transitions(relabelled, original_reward, reward) -> Transitions:
    n = len(relabelled)
    return Transitions(
        obs=np.zeros((n, 2), np.float32), next_obs=np.zeros((n, 2), np.float32), goal=np.zeros((n, 1), np.float32),
        action=np.zeros((n, 1), np.float32), reward=np.array(reward, np.float32),
        relabelled=np.array(relabelled, bool), original_reward=np.array(original_reward, np.float32),
        episode=np.zeros(n, np.int64), t=np.arange(n),
    )


def test_replay_totals_are_split_by_goal_and_stage_and_accumulate():
    # Cell 0:+3:B, so a transition replayed with its original goal and a drawn bonus has r + 3.
    batch = transitions(
        relabelled=[False, False, False, False, True, True, True],
        original_reward=[-1, 0, -1, -1, 0, -1, 0],
        reward=[2, 3, -1, -1, 0, -1, 0],
    )
    drawn = np.array([True, True, False, False, True, False, True])
    replay = {key: ReplayTotals() for key in REPLAY_KEYS}
    add_replay_totals(replay, batch, drawn)
    add_replay_totals(replay, batch, drawn)
    assert replay == {
        "original/NG": ReplayTotals(transitions=6, reward_sum=0.0, bonus_transitions=2, drawn_transitions=2),
        "original/G": ReplayTotals(transitions=2, reward_sum=6.0, bonus_transitions=2, drawn_transitions=2),
        "relabelled/NG": ReplayTotals(transitions=2, reward_sum=-2.0, bonus_transitions=0, drawn_transitions=0),
        "relabelled/G": ReplayTotals(transitions=4, reward_sum=0.0, bonus_transitions=0, drawn_transitions=4),
    }


def test_epoch_totals_accumulate_over_cycles():
    totals = EpochTotals()
    totals.add(np.array([-60.0, -12.0, 3.0]), np.array([0, 1, 1], np.float32))
    totals.add(np.array([-5.0, -60.0]), np.array([1, 0], np.float32))
    assert totals == EpochTotals(episodes=5, reward=-134.0, successes=3.0)
    assert totals.mean_reward() == -134.0 / 5 and totals.success_rate() == 3.0 / 5


def test_stage_totals_sum_in_float64_where_float32_would_round():
    # 20,001 steps of 1001 sum to 20,021,001, past float32's exact integers (2^24).
    training_reward = np.full(20_001, 1001.0, np.float32)
    assert float(training_reward.sum()) != 20_021_001, "float32 happens to be exact here"
    totals = StageTotals()
    totals.add(np.ones(20_001, bool), training_reward, np.zeros(20_001, bool))
    assert totals.reward_sum == 20_021_001


def test_replay_totals_sum_in_float64_where_float32_would_round():
    n = 20_001
    batch = transitions(relabelled=np.zeros(n, bool), original_reward=np.full(n, -1), reward=np.full(n, 1001))
    assert float(batch.reward.sum()) != 1001 * n, "float32 happens to be exact here"
    replay = {key: ReplayTotals() for key in REPLAY_KEYS}
    add_replay_totals(replay, batch, np.ones(n, bool))
    assert replay["original/NG"].reward_sum == 1001 * n


def test_episode_statistics_give_bonus_returns_and_the_final_steps_success():
    horizon = 4
    episodes = Episodes(
        obs=np.zeros((2, horizon + 1, 2), np.float32), achieved_goal=np.zeros((2, horizon + 1, 1), np.float32),
        goal=np.zeros((2, horizon, 1), np.float32), action=np.zeros((2, horizon, 1), np.float32),
        bonus_drawn=np.array([[True, True, False, True], [False, True, True, True]]),
        # Episode 0 reaches the goal and leaves it at the last step; episode 1 reaches it at the end.
        success=np.array([[0, 1, 1, 0], [0, 0, 0, 1]], np.float32),
        reward=np.array([[-1, 0, 0, -1], [-1, -1, -1, 0]], np.float32),
    )
    returns, successes = episode_statistics(episodes, Cell.parse("0:+2:NG"))
    np.testing.assert_array_equal(returns, [1 + 0 + 0 + 1, -1 + 1 + 1 + 0])
    np.testing.assert_array_equal(successes, [0, 1])
    assert returns.dtype == np.float64


def test_the_memory_check_counts_exactly_the_replay_buffers_bytes(monkeypatch):
    import os

    from bonus_her.agent.replay import ReplayBuffer
    from bonus_her.common.errors import UserError
    from bonus_her.study.config import TrainConfig
    from bonus_her.training.train import check_replay_fits

    # 75 // 10 = 7 episodes a worker: a true division would count 7.5.
    config = TrainConfig(env_id="FetchReach-v4", horizon=10, n_workers=3, buffer_size=75)
    dims = (10, 3, 4)
    storage = ReplayBuffer(7, 10, *dims).storage
    needed = 3 * sum(getattr(storage, name).nbytes for name in Episodes.__dataclass_fields__)
    for memory, fits in ((needed, True), (needed - 1, False)):
        monkeypatch.setattr(os, "sysconf", {"SC_PAGE_SIZE": 1, "SC_PHYS_PAGES": memory}.get)
        if fits:
            check_replay_fits(config, *dims)
        else:
            with pytest.raises(UserError, match="buffer_size = 75 is not allowed here"):
                check_replay_fits(config, *dims)
