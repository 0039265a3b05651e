"""The order of baselines' training loop, recorded on a real short training (FetchReach physics).

Per cycle (baselines/her/experiment/train.py and ddpg.py): the workers roll out, each stores
its new episodes and updates the normalisers from a HER sample of those episodes, then
n_batches gradient steps, then one target update, after which the rollout actor takes the
new weights. After an epoch's last cycle, one set of test rollouts. The agent's, the buffers'
and the rollouts' calls are recorded by wrappers that call the real code through. The agent
rolls out with a copy of its actor, as on a GPU (on the CPU the rollout actor is the actor
itself, so a missing sync could not show).
"""

from __future__ import annotations

import copy
import io

import numpy as np
import pytest
import torch

from bonus_her.agent.ddpg import DDPG
from bonus_her.agent.replay import ReplayBuffer
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.training import train

CELL = Cell.parse("50:-1:B")
# 2 workers x 2 rollouts: 20 episodes are 5 cycles; epochs of 2 cycles end after cycles 2, 4, 5.
CONFIG = TrainConfig(env_id="FetchReach-v4", horizon=10, episodes=20, n_workers=2, rollouts_per_worker=2,
                     n_cycles=2, n_batches=3, batch_size=16, n_test_rollouts=1, hidden_units=16, buffer_size=10 * 40)
CYCLE = ["rollout", "store", "normalizers", "store", "normalizers", "update", "update", "update", "targets", "sync"]


class CopiedRolloutActor(DDPG):
    """What a GPU agent holds: a separate CPU copy of the actor for the rollouts, which only
    sync_rollout_actor brings up to date."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.rollout_actor = copy.deepcopy(self.actor)


def weights(network: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in network.parameters()]


def acting_weights(agent: DDPG) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    """(the rollout actor's weights, the trained actor's) when a rollout starts."""
    return weights(agent.rollout_actor), weights(agent.actor)


def record(monkeypatch, owner, name: str, calls: list, label: str, before=None):
    """Replace owner.name by a wrapper that appends (label, detail) and calls the original."""
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        calls.append((label, before(*args, **kwargs) if before else None))
        return original(*args, **kwargs)

    monkeypatch.setattr(owner, name, wrapper)


@pytest.fixture
def recorded(monkeypatch):
    calls: list = []
    monkeypatch.setattr(train, "DDPG", CopiedRolloutActor)
    # The training rollouts get the trainer's exploring policy, the test rollouts the agent's act.
    record(monkeypatch, train, "run_episodes", calls, "rollout",
           before=lambda envs, seeds, horizon, policy, draws: acting_weights(policy.__self__.agent))
    record(monkeypatch, train, "test_episodes", calls, "test",
           before=lambda envs, seeds, horizon, policy: acting_weights(policy.__self__))
    record(monkeypatch, ReplayBuffer, "store", calls, "store", before=lambda buffer, episodes, rng: episodes.obs.copy())
    record(monkeypatch, DDPG, "update_normalizers", calls, "normalizers",
           before=lambda agent, transitions: transitions.obs.copy())
    record(monkeypatch, DDPG, "update", calls, "update")
    record(monkeypatch, DDPG, "update_targets", calls, "targets", before=lambda agent: snapshot(agent))
    record(monkeypatch, DDPG, "sync_rollout_actor", calls, "sync")
    trainer = train.Trainer(CELL, CONFIG, seed=0)
    trainer.run(checkpoint_path=None, log=io.StringIO())
    return calls, trainer


def snapshot(agent: DDPG) -> dict[str, list[torch.Tensor]]:
    return {name: weights(getattr(agent, name)) for name in ("actor", "critic", "target_actor", "target_critic")}


def test_each_cycle_and_epoch_runs_in_baselines_order(recorded):
    calls, _ = recorded
    order = [label for label, _ in calls]
    expected = CYCLE * 2 + ["test"] + CYCLE * 2 + ["test"] + CYCLE + ["test"]
    assert order == expected


def test_every_rollout_acts_with_the_weights_the_last_cycle_trained(recorded):
    """Training and test rollouts act with the rollout actor: each starts with it holding the
    trained actor's weights, which change from cycle to cycle."""
    calls, trainer = recorded
    assert trainer.agent.rollout_actor is not trainer.agent.actor
    starts = [detail for label, detail in calls if label in ("rollout", "test")]
    assert len(starts) == 5 + 3
    for rollout_weights, trained_weights in starts:
        for copied, trained in zip(rollout_weights, trained_weights, strict=True):
            torch.testing.assert_close(copied, trained, rtol=0, atol=0)
    cycles = [detail[1] for label, detail in calls if label == "rollout"]
    assert all(not torch.equal(before[0], after[0]) for before, after in zip(cycles, cycles[1:]))


def test_the_normalizers_learn_from_the_episodes_just_stored(recorded):
    """Each normaliser update sees T transitions per new episode of its own worker, taken from
    the episodes that worker has just stored, before any gradient step of the cycle."""
    calls, _ = recorded
    for index, (label, sampled_obs) in enumerate(calls):
        if label != "normalizers":
            continue
        stored_label, stored_obs = calls[index - 1]
        assert stored_label == "store"
        assert sampled_obs.shape == (len(stored_obs) * CONFIG.horizon, stored_obs.shape[-1])
        stored_rows = {row.tobytes() for row in stored_obs[:, :-1].reshape(-1, stored_obs.shape[-1])}
        assert all(row.tobytes() in stored_rows for row in sampled_obs)


def test_targets_move_once_per_cycle_by_polyak_averaging(recorded):
    """Each target update starts from the targets the previous one left and ends at
    polyak * target + (1 - polyak) * main with the cycle's trained weights."""
    calls, trainer = recorded
    before = [detail for label, detail in calls if label == "targets"]
    assert len(before) == 5
    after = before[1:] + [snapshot(trainer.agent)]
    polyak = CONFIG.polyak
    for start, end in zip(before, after):
        for main, target in (("actor", "target_actor"), ("critic", "target_critic")):
            for p, old, new in zip(start[main], start[target], end[target]):
                torch.testing.assert_close(new, polyak * old + (1 - polyak) * p, rtol=0, atol=1e-6)
    # The targets lag the trained networks: they are not the main weights.
    assert not all(torch.equal(p, t) for p, t in zip(after[-1]["actor"], after[-1]["target_actor"]))


def test_the_policy_acts_with_the_trained_actor_not_its_target(recorded):
    _, trainer = recorded
    agent = trainer.agent
    obs = np.zeros((1, trainer.envs[0].observation_space["observation"].shape[0]), np.float32)
    goal = np.zeros((1, trainer.envs[0].observation_space["desired_goal"].shape[0]), np.float32)
    with torch.no_grad():
        expected = agent.actor(torch.from_numpy(agent.normalized_inputs(obs, goal))).numpy()
    np.testing.assert_array_equal(agent.act(obs, goal), expected)
