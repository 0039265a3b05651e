"""What a checkpoint carries: the agent, the replay buffer and the normalisers restore every
piece of their state, so a resumed run continues exactly where it stopped. The slow tests
check this end to end (a run killed with SIGKILL gives the same bits); these pin each piece
down in the fast suite, with a fresh object that differs before the load."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from test_ddpg import random_batch
from test_her import T, episodes_far_from_goal

from bonus_her.agent.ddpg import DDPG
from bonus_her.agent.normalizer import Normalizer
from bonus_her.agent.replay import ReplayBuffer
from bonus_her.study.config import TrainConfig

CONFIG = TrainConfig(hidden_units=16, hidden_layers=2)


def trained_agent(rng, seed: int) -> DDPG:
    agent = DDPG(CONFIG, 6, 3, 2, torch.Generator().manual_seed(seed))
    for _ in range(3):
        batch = random_batch(rng, 32)
        agent.update_normalizers(batch)
        agent.update([batch, random_batch(rng, 32)])
    agent.update_targets()
    return agent


def tensors_of(agent: DDPG) -> dict[str, torch.Tensor]:
    """Every parameter of the four networks and every Adam moment, by name."""
    found = {}
    for name in ("actor", "critic", "target_actor", "target_critic", "rollout_actor"):
        for key, value in getattr(agent, name).state_dict().items():
            found[f"{name}.{key}"] = value
    for name in ("actor_optimizer", "critic_optimizer"):
        for index, values in getattr(agent, name).state_dict()["state"].items():
            for key, value in values.items():
                found[f"{name}.{index}.{key}"] = torch.as_tensor(value)
    for name in ("obs_normalizer", "goal_normalizer"):
        normalizer = getattr(agent, name)
        found[f"{name}.mean"], found[f"{name}.std"] = torch.from_numpy(normalizer.mean), torch.from_numpy(normalizer.std)
    return found


def assert_same_tensors(first: DDPG, second: DDPG) -> None:
    ours, theirs = tensors_of(first), tensors_of(second)
    assert ours.keys() == theirs.keys()
    for key in ours:
        torch.testing.assert_close(ours[key], theirs[key], rtol=0, atol=0, msg=key)


def test_a_restored_agent_continues_exactly_like_the_original(rng):
    original = trained_agent(rng, seed=1)
    restored = trained_agent(np.random.default_rng(99), seed=2)
    with pytest.raises(AssertionError):
        assert_same_tensors(original, restored)
    # A deep copy, as a checkpoint file gives: torch's optimizer state_dict holds references to
    # the live moment tensors, which the two agents would otherwise share.
    restored.load_state_dict(copy.deepcopy(original.state_dict()))
    assert_same_tensors(original, restored)
    # The next update uses Adam's moments and step count and the normalisers: equal only if
    # all of them came across.
    batches = [random_batch(rng, 32), random_batch(rng, 32)]
    for agent in (original, restored):
        agent.update_normalizers(batches[0])
        agent.update(batches)
        agent.update_targets()
    assert_same_tensors(original, restored)
    probe = random_batch(rng, 5)
    np.testing.assert_array_equal(original.act(probe.obs, probe.goal), restored.act(probe.obs, probe.goal))


def test_a_restored_agent_acts_with_the_restored_actor_where_it_rolls_out_with_a_copy(rng):
    """On a GPU the rollouts act with a CPU copy of the actor (on the CPU it is the actor
    itself): a resumed run must act with the restored weights, not the fresh agent's."""
    original = trained_agent(rng, seed=1)
    restored = trained_agent(np.random.default_rng(99), seed=2)
    restored.rollout_actor = copy.deepcopy(restored.actor)  # what a CUDA agent holds
    restored.load_state_dict(copy.deepcopy(original.state_dict()))
    assert_same_tensors(original, restored)
    probe = random_batch(rng, 5)
    np.testing.assert_array_equal(original.act(probe.obs, probe.goal), restored.act(probe.obs, probe.goal))


def test_optimizer_moments_for_unknown_parameters_are_refused(rng):
    agent = trained_agent(rng, seed=1)
    state = agent.state_dict()
    state["actor_optimizer"]["99"] = state["actor_optimizer"]["0"]
    with pytest.raises(ValueError, match=r"unknown parameters \['99'\]"):
        DDPG(CONFIG, 6, 3, 2, torch.Generator().manual_seed(1)).load_state_dict(state)


def test_a_restored_replay_buffer_holds_and_samples_the_same_episodes(rng):
    buffer = ReplayBuffer(10, T, 5, 3, 4)
    buffer.store(episodes_far_from_goal(rng, 6, rng.random((6, T)) < 0.5), rng)
    restored = ReplayBuffer(10, T, 5, 3, 4)
    restored.store(episodes_far_from_goal(rng, 2, np.zeros((2, T), bool)), rng)
    restored.load_state_dict(buffer.state_dict())
    assert restored.size == buffer.size == 6
    for name in buffer.storage.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(restored.storage, name), getattr(buffer.storage, name), err_msg=name)
    # Where the next episodes go depends on the size alone, as in the original.
    np.testing.assert_array_equal(restored.storage_slots(5, np.random.default_rng(3)),
                                  buffer.storage_slots(5, np.random.default_rng(3)))


@pytest.mark.parametrize("size", [-1, 11, 2.0, True])
def test_a_replay_size_out_of_range_is_refused(rng, size):
    buffer = ReplayBuffer(10, T, 5, 3, 4)
    buffer.store(episodes_far_from_goal(rng, 2, np.zeros((2, T), bool)), rng)
    state = buffer.state_dict() | {"size": size}
    with pytest.raises(ValueError, match="replay size"):
        ReplayBuffer(10, T, 5, 3, 4).load_state_dict(state)


def test_a_replay_array_of_another_shape_is_refused(rng):
    buffer = ReplayBuffer(10, T, 5, 3, 4)
    buffer.store(episodes_far_from_goal(rng, 2, np.zeros((2, T), bool)), rng)
    with pytest.raises(ValueError, match="replay array obs has shape"):
        ReplayBuffer(10, T, 6, 3, 4).load_state_dict(buffer.state_dict())


def test_a_restored_normaliser_has_the_same_statistics_and_keeps_counting(rng):
    normalizer = Normalizer(3, eps=0.01, clip_range=5.0)
    normalizer.update(rng.normal(2.0, 3.0, (40, 3)))
    restored = Normalizer(3, eps=0.01, clip_range=5.0)
    restored.update(rng.normal(-1.0, 1.0, (10, 3)))
    restored.load_state_dict(normalizer.state_dict())
    more = rng.normal(0.0, 1.0, (25, 3))
    for each in (normalizer, restored):
        each.update(more)
    for name in ("mean", "std", "sum", "sumsq"):
        np.testing.assert_array_equal(getattr(restored, name), getattr(normalizer, name), err_msg=name)
    assert restored.count == normalizer.count == 65


@pytest.mark.parametrize(
    "change, complaint",
    [({"count": -1}, "count -1"), ({"count": 2.5}, "count 2.5"), ({"count": True}, "count True"),
     ({"sum": np.zeros(4)}, "statistics of shape"), ({"sumsq": np.zeros(2)}, "statistics of shape")],
)
def test_damaged_normaliser_statistics_are_refused(rng, change, complaint):
    normalizer = Normalizer(3, eps=0.01, clip_range=5.0)
    normalizer.update(rng.normal(size=(5, 3)))
    with pytest.raises(ValueError, match=complaint):
        Normalizer(3, eps=0.01, clip_range=5.0).load_state_dict(normalizer.state_dict() | change)


def test_normaliser_statistics_load_as_float64_whatever_the_file_holds_and_from_zero_count(rng):
    fresh = Normalizer(3, eps=0.01, clip_range=5.0)
    restored = Normalizer(3, eps=0.01, clip_range=5.0)
    restored.load_state_dict(fresh.state_dict())  # a normaliser that has seen nothing yet
    assert restored.count == 0
    state = {"sum": np.ones(3, np.float32), "sumsq": np.full(3, 2.0, np.float32), "count": 2}
    restored.load_state_dict(state)
    assert restored.sum.dtype == restored.sumsq.dtype == np.float64


@pytest.mark.parametrize("episodes", [0, 10])
def test_an_empty_or_full_replay_buffer_restores(rng, episodes):
    buffer = ReplayBuffer(10, T, 5, 3, 4)
    if episodes:
        buffer.store(episodes_far_from_goal(rng, episodes, np.zeros((episodes, T), bool)), rng)
    restored = ReplayBuffer(10, T, 5, 3, 4)
    restored.load_state_dict(buffer.state_dict())
    assert restored.size == episodes


def test_episode_bytes_are_what_a_replay_buffer_allocates():
    from bonus_her.agent.replay import episode_bytes

    buffer = ReplayBuffer(7, 13, 25, 3, 4)
    allocated = sum(getattr(buffer.storage, name).nbytes for name in buffer.storage.__dataclass_fields__)
    assert allocated == 7 * episode_bytes(13, 25, 3, 4)


def test_a_full_checkpoint_is_within_its_bound_and_close_to_it(tmp_path):
    """The train rule's disk request comes from this bound: a checkpoint with full buffers
    must fit under it, and the bound must not overstate it by more than its header allowance.
    (At the paper budget the bound is 308 MB: 2 buffers of 16,666 FetchSlide episodes.)"""
    from bonus_her.files.sizes import checkpoint_bytes_bound, header_bytes_bound
    from bonus_her.study.cells import Cell
    from bonus_her.study.tasks import TASK_DIMENSIONS
    from bonus_her.training.train import Trainer

    config = TrainConfig(env_id="FetchReach-v4", horizon=10, episodes=16, n_cycles=2, n_batches=1, batch_size=8,
                         n_test_rollouts=1, hidden_units=16, buffer_size=40)
    trainer = Trainer(Cell.parse("50:-1:B"), config, seed=0)
    trainer.run(checkpoint_path=tmp_path / "checkpoint", log=open(tmp_path / "log", "w"))
    assert all(buffer.size == buffer.capacity for buffer in trainer.buffers)
    size = (tmp_path / "checkpoint").stat().st_size
    bound = checkpoint_bytes_bound(config, *TASK_DIMENSIONS[config.env_id])
    assert bound - header_bytes_bound(config) < size <= bound


@pytest.mark.parametrize(
    "change, complaint",
    [({"sumsq": np.array([1.0, -0.5, 2.0])}, "negative sum of squares"),
     ({"count": 0}, "count of 0 beside non-zero sums")],
    ids=["negative-sumsq", "count-0-with-sums"],
)
def test_normaliser_statistics_no_data_could_give_are_refused(rng, change, complaint):
    """A checkpoint or model holding them would normalise with a mean and std that no data has."""
    normalizer = Normalizer(3, eps=0.01, clip_range=5.0)
    normalizer.update(rng.normal(size=(5, 3)))
    with pytest.raises(ValueError, match=complaint):
        Normalizer(3, eps=0.01, clip_range=5.0).load_state_dict(normalizer.state_dict() | change)
