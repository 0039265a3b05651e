"""The critic probe: its summary by hand, and a probe of a real (tiny) trained model whose
numbers follow from the cell's rule and the clip."""

from __future__ import annotations

import io

import numpy as np
import pytest

from bonus_her.files.run_files import TrainOutputs
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.training.critic_probe import critic_summary, probe_model
from bonus_her.training.train import train_cell

TINY = {"episodes": 4, "n_cycles": 1, "n_batches": 2, "batch_size": 16, "n_test_rollouts": 1,
        "hidden_units": 16, "buffer_size": 600, "env_id": "FetchReach-v4", "horizon": 10}


def test_critic_summary_by_hand() -> None:
    """Four transitions, the last two relabelled; floor -10. Original goal: targets -10
    (at the clip) and -4, unclipped -12 and -4; relabelled: targets -1 and 0, unclipped -1
    and 0.5 (above the upper clip)."""
    q = np.array([-9.0, -5.0, -1.5, 0.5])
    target = np.array([-10.0, -4.0, -1.0, 0.0])
    unclipped = np.array([-12.0, -4.0, -1.0, 0.5])
    gradient = np.array([0.2, 0.4, 1.0, 3.0])
    reward = np.array([-6.0, -1.0, -1.0, 0.0])
    relabelled = np.array([False, False, True, True])
    summary = critic_summary(q, target, unclipped, gradient, reward, relabelled, floor=-10.0)
    assert summary["original goal"] == pytest.approx({
        "transitions": 2, "at_clip": 0.5, "cut_by_clip": 0.5, "above_zero": 0.0, "reward": -3.5, "target": -7.0,
        "q": -7.0, "critic_error": 1.0, "action_gradient": 0.3})
    assert summary["relabelled"] == pytest.approx({
        "transitions": 2, "at_clip": 0.0, "cut_by_clip": 0.0, "above_zero": 0.5, "reward": -0.5, "target": -0.5,
        "q": -0.5, "critic_error": 0.5, "action_gradient": 2.0})
    only_original = critic_summary(q, target, unclipped, gradient, reward, np.zeros(4, bool), floor=-10.0)
    assert set(only_original) == {"original goal"}


@pytest.mark.parametrize("label", ["100:0:REF", "0:-15:NG"])
def test_a_probe_of_a_trained_model_follows_the_cells_rule(tmp_path, label) -> None:
    """A few FetchReach episodes of training, then the probe: its transitions split as
    replay_k = 4 splits them, a relabelled transition never has a reward below -1, and the
    reference's original-goal rewards are -1 or 0 while 0:-15:NG's average lies below -1 (its
    failing steps get -16). Probing twice gives the same numbers."""
    cell = Cell.parse(label)
    train_cell(cell, TrainConfig(**TINY), seed=0, outputs=TrainOutputs.in_directory(tmp_path), log=io.StringIO())
    found = probe_model(tmp_path / "model.safetensors", episodes=4, transitions=2000, seed=1)
    assert (found["cell"], found["seed"], found["episodes"]) == (label, 0, 4)
    original, relabelled = found["original goal"], found["relabelled"]
    assert original["transitions"] + relabelled["transitions"] == 2000
    assert 0.15 < original["transitions"] / 2000 < 0.25
    assert -1.0 <= relabelled["reward"] <= 0.0
    assert (-16.0 <= original["reward"] < -1.0) if cell.bonus < 0 else (-1.0 <= original["reward"] <= 0.0)
    assert all(np.isfinite(value) for part in (original, relabelled) for value in part.values())
    assert probe_model(tmp_path / "model.safetensors", episodes=4, transitions=2000, seed=1) == found
