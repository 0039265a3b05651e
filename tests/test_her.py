import numpy as np

from bonus_her.agent.episodes import Episodes
from bonus_her.agent.her import future_probability, sample_her_indices
from bonus_her.agent.replay import HerSampler, ReplayBuffer, her_transitions
from bonus_her.study.cells import Cell

T = 60


def fake_reward(achieved, goal, info):
    """FetchSlide's sparse reward: 0 within 0.05 of the goal, -1 elsewhere."""
    return -(np.linalg.norm(achieved - goal, axis=-1) > 0.05).astype(np.float32)


def test_future_probability_of_replay_k_4_is_0_8():
    assert future_probability(4) == 0.8
    assert future_probability(0) == 0.0


def test_relabelled_fraction_and_future_index_range(rng):
    n = 100_000
    indices = sample_her_indices(rng, 7, T, n, 0.8)
    fraction = indices.relabelled.mean()
    assert abs(fraction - 0.8) < 5 * np.sqrt(0.8 * 0.2 / n)
    assert indices.t.min() == 0 and indices.t.max() == T - 1
    relabelled = indices.relabelled
    assert (indices.future_t[relabelled] >= indices.t[relabelled] + 1).all()
    assert (indices.future_t[relabelled] <= T).all()
    # Every reachable future index is drawn: the last step's future is always T.
    last = relabelled & (indices.t == T - 1)
    assert (indices.future_t[last] == T).all()
    assert (indices.future_t[relabelled] == T).any()


def episodes_far_from_goal(rng, count: int, drawn: np.ndarray) -> Episodes:
    """Episodes whose original goal is never reached, so r = -1 on every original-goal step.
    The achieved goals wander over 0.2, so a relabelled goal is reached (r = 0) or not (r = -1)."""
    achieved = rng.uniform(0, 0.2, (count, T + 1, 3)).astype(np.float32)
    return Episodes(
        obs=rng.standard_normal((count, T + 1, 5)).astype(np.float32),
        achieved_goal=achieved,
        goal=np.full((count, T, 3), 10.0, np.float32),
        action=rng.uniform(-1, 1, (count, T, 4)).astype(np.float32),
        bonus_drawn=drawn,
        success=np.zeros((count, T), np.float32),
        reward=np.full((count, T), -1.0, np.float32),
    )


def test_bonus_only_on_original_goal_transitions(rng):
    drawn = rng.random((20, T)) >= 0.5
    buffer = ReplayBuffer(50, T, 5, 3, 4)
    buffer.store(episodes_far_from_goal(rng, 20, drawn), rng)
    cell = Cell(50, -5, "NG")
    batch = buffer.sample(rng, 20_000, HerSampler(fake_reward, cell, 0.8))
    relabelled = batch.relabelled
    # Relabelled transitions carry the plain reward of (ag', new goal), never a bonus, though
    # many of them are NG steps where this NG cell's bonus would apply.
    plain = fake_reward(buffer.storage.achieved_goal[batch.episode, batch.t + 1], batch.goal, None)
    np.testing.assert_array_equal(batch.reward[relabelled], plain[relabelled])
    assert set(np.unique(batch.reward[relabelled])) == {-1.0, 0.0}
    # Original-goal transitions: -1 - 5 exactly where the stored draw says, else -1.
    original = batch.reward[~relabelled]
    assert set(np.unique(original)) == {-6.0, -1.0}
    assert abs((original == -6).mean() - 0.5) < 0.05


def test_original_goal_transitions_carry_their_own_stored_draw(rng):
    drawn = np.zeros((4, T), bool)
    drawn[2, 17] = True
    buffer = ReplayBuffer(10, T, 5, 3, 4)
    episodes = episodes_far_from_goal(rng, 4, drawn)
    buffer.store(episodes, rng)
    batch = buffer.sample(rng, 50_000, HerSampler(fake_reward, Cell(0, -3, "B"), 0.0))
    # With no relabelling, the bonus shows up exactly on the one transition drawn: (episode 2, t 17).
    with_bonus = batch.reward == -4
    assert with_bonus.any()
    np.testing.assert_array_equal(batch.obs[with_bonus][0], episodes.obs[2, 17])
    assert (batch.reward[~with_bonus] == -1).all()


def test_full_buffer_overwrites_random_slots(rng):
    buffer = ReplayBuffer(3, T, 5, 3, 4)
    np.testing.assert_array_equal(buffer.storage_slots(2, rng), [0, 1])
    slots = buffer.storage_slots(2, rng)
    assert slots[0] == 2 and 0 <= slots[1] < 2
    assert buffer.size == 3
    assert ((buffer.storage_slots(4, rng) >= 0) & (buffer.storage_slots(4, rng) < 3)).all()


def labelled_episodes(count: int, horizon: int) -> Episodes:
    """Every stored value says where it was stored: obs[e, t] = (e, t, 0), action[e, t] =
    (e, t, 1), goal[e, t] = (e, t, 2), achieved_goal[e, t] = (e, t, 3)."""
    e, t = np.meshgrid(np.arange(count), np.arange(horizon + 1), indexing="ij")

    def label(kind: int, steps: int) -> np.ndarray:
        return np.stack([e[:, :steps], t[:, :steps], np.full_like(e[:, :steps], kind)], axis=-1).astype(np.float32)

    return Episodes(obs=label(0, horizon + 1), achieved_goal=label(3, horizon + 1), goal=label(2, horizon),
                    action=label(1, horizon), bonus_drawn=np.zeros((count, horizon), bool),
                    success=np.zeros((count, horizon), np.float32), reward=np.zeros((count, horizon), np.float32))


def test_each_transition_is_gathered_from_its_own_episode_and_step(rng):
    horizon = 7
    episodes = labelled_episodes(5, horizon)
    indices = sample_her_indices(rng, 5, horizon, 2000, 0.5)
    seen = {}

    def recording_reward(achieved, goal, info):
        seen["achieved"], seen["goal"] = achieved.copy(), goal.copy()
        return np.zeros(len(achieved), np.float32)

    batch = her_transitions(episodes, indices, recording_reward, Cell(100, 0, "REF"))
    e, t, future = indices.episode, indices.t, indices.future_t

    def at(kind, steps):
        return np.stack([e, steps, np.full_like(e, kind)], axis=-1).astype(np.float32)

    np.testing.assert_array_equal(batch.obs, at(0, t))
    np.testing.assert_array_equal(batch.next_obs, at(0, t + 1))
    np.testing.assert_array_equal(batch.action, at(1, t))
    expected_goal = np.where(indices.relabelled[:, None], at(3, future), at(2, t))
    np.testing.assert_array_equal(batch.goal, expected_goal)
    # The reward is computed on (ag', the goal used): the achieved goal after the step.
    np.testing.assert_array_equal(seen["achieved"], at(3, t + 1))
    np.testing.assert_array_equal(seen["goal"], expected_goal)
    np.testing.assert_array_equal(batch.episode, e)
    np.testing.assert_array_equal(batch.t, t)


def test_stored_and_replayed_values_are_float32_as_in_baselines(rng):
    """baselines keeps its buffers in float32; a float64 buffer doubles the replay memory
    (docs/CLUSTER.md's 2 x 150 MB) and keeps digits the env's float32 path never had."""
    buffer = ReplayBuffer(4, T, 5, 3, 4)
    for name in ("obs", "achieved_goal", "goal", "action", "success", "reward"):
        assert getattr(buffer.storage, name).dtype == np.float32, name
    buffer.store(episodes_far_from_goal(rng, 4, np.zeros((4, T), bool)), rng)
    batch = buffer.sample(rng, 64, HerSampler(lambda a, g, i: -np.ones(len(a)), Cell(50, -5, "NG"), 0.8))
    for name in ("obs", "next_obs", "goal", "action", "reward", "original_reward"):
        assert getattr(batch, name).dtype == np.float32, name


def test_storage_slots_give_one_slot_per_episode_and_reach_every_slot_when_full(rng):
    buffer = ReplayBuffer(4, T, 5, 3, 4)
    np.testing.assert_array_equal(buffer.storage_slots(4, rng), [0, 1, 2, 3])  # exactly full: no draw
    assert buffer.size == 4
    crossing = ReplayBuffer(4, T, 5, 3, 4)
    crossing.storage_slots(3, rng)
    slots = crossing.storage_slots(3, rng)
    assert len(slots) == 3 and slots[0] == 3 and set(slots[1:]) <= {0, 1, 2}
    # Once full, new episodes overwrite uniformly random slots, the first and last included.
    drawn = buffer.storage_slots(4000, rng)
    assert len(drawn) == 4000
    counts = np.bincount(drawn, minlength=4)
    assert len(counts) == 4 and (np.abs(counts - 1000) < 5 * np.sqrt(1000 * 0.75)).all(), counts
    # A draw that crosses the end overwrites only slots already in use.
    partial = ReplayBuffer(4, T, 5, 3, 4)
    partial.storage_slots(2, rng)
    spill = partial.storage_slots(2 + 1000, np.random.default_rng(5))
    np.testing.assert_array_equal(spill[:2], [2, 3])
    assert set(spill[2:]) == {0, 1}
