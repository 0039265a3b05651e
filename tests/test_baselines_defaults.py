"""Every training default pinned against its source, written out here independently of TrainConfig.

BASELINES is copied by hand from OpenAI baselines, `baselines/her/experiment/config.py`
(DEFAULT_PARAMS, and configure_ddpg's `clip_pos_returns`) at commit
152971d6d41ea494d852ee56c5b5329f9b03f42d. PAPER holds the values the paper's protocol sets
on top of them: episode length, budget and workers. EXECUTION holds the settings baselines
has no counterpart for. Together they must name every field of TrainConfig, so a setting
added later cannot go unpinned, and a changed default fails with the value it should have.
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import pytest
import yaml

from bonus_her.study.config import TrainConfig, discount_factor

ROOT = Path(__file__).resolve().parents[1]

# TrainConfig field: (baselines' DEFAULT_PARAMS key, its value there).
BASELINES = {
    "max_u": ("max_u", 1.0),
    "hidden_layers": ("layers", 3),
    "hidden_units": ("hidden", 256),
    "critic_lr": ("Q_lr", 0.001),
    "actor_lr": ("pi_lr", 0.001),
    "buffer_size": ("buffer_size", 1_000_000),
    "polyak": ("polyak", 0.95),
    "action_l2": ("action_l2", 1.0),
    "clip_obs": ("clip_obs", 200.0),
    "n_cycles": ("n_cycles", 50),
    "rollouts_per_worker": ("rollout_batch_size", 2),
    "n_batches": ("n_batches", 40),
    "batch_size": ("batch_size", 256),
    "n_test_rollouts": ("n_test_rollouts", 10),
    "random_eps": ("random_eps", 0.3),
    "noise_eps": ("noise_eps", 0.2),
    "replay_k": ("replay_k", 4),
    "norm_eps": ("norm_eps", 0.01),
    "norm_clip": ("norm_clip", 5.0),
    "clip_return": ("clip_return (configure_ddpg, on unless --clip_return 0)", True),
    "clip_pos_returns": ("clip_pos_returns (configure_ddpg)", True),
    "reward_scale": ("the reward as compute_reward gives it (times 1)", 1.0),
}

# The paper's protocol: FetchSlide, T = 60, 96,000 episodes, 2 workers of 2 parallel episodes.
PAPER = {
    "env_id": "FetchSlide-v4",
    "horizon": 60,
    "episodes": 96_000,
    "n_workers": 2,
}

# No baselines counterpart: baselines ran fp32 on the CPU.
EXECUTION = {"device": "cpu", "precision": "fp32"}


def test_every_setting_is_pinned_exactly_once():
    names = [spec.name for spec in fields(TrainConfig)]
    pinned = [*BASELINES, *PAPER, *EXECUTION]
    assert sorted(pinned) == sorted(names), "each TrainConfig field needs one pinned value in this file"
    assert len(set(pinned)) == len(pinned)


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_default_is_baselines_value(name):
    key, value = BASELINES[name]
    default = getattr(TrainConfig(), name)
    assert default == value and type(default) is type(value), (
        f"TrainConfig.{name} defaults to {default!r}; baselines' {key} is {value!r}")


@pytest.mark.parametrize("name", sorted({**PAPER, **EXECUTION}))
def test_default_is_the_papers_protocol(name):
    expected = {**PAPER, **EXECUTION}[name]
    default = getattr(TrainConfig(), name)
    assert default == expected, f"TrainConfig.{name} defaults to {default!r}; the paper's protocol is {expected!r}"


def test_discount_is_baselines_one_minus_one_over_t():
    # config.py's prepare_params: gamma = 1 - 1/T.
    assert TrainConfig().gamma == 1.0 - 1.0 / 60
    assert discount_factor(50) == 0.98


def test_config_yaml_trains_the_papers_protocol():
    """The pipeline's own config, read as the pipeline reads it, against the values written
    above (not against TrainConfig's defaults, which would compare the code with itself)."""
    training = yaml.safe_load((ROOT / "config.yaml").read_text())["training"]
    pinned = {**{name: value for name, (_, value) in BASELINES.items()}, **PAPER, **EXECUTION}
    for name, value in training.items():
        assert value == pinned[name], f"config.yaml sets {name} = {value!r}; the pinned value is {pinned[name]!r}"
    assert TrainConfig(**training) == TrainConfig(**pinned)
