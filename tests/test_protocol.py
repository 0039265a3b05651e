"""The normalisers' data path during training, and the evaluation protocol.

Normalisers (baselines ddpg.store_episode): after each batch of new episodes is stored, the
statistics take in a HER sample of T transitions per new episode, drawn from those new
episodes only, with relabelled goals, and with the raw values clipped to +-clip_obs first.

Evaluation (docs/SEMANTICS.md sections 2 and 3): the deterministic policy with no exploration noise, the
unmodified env reward (no bonus), success read at the final step, and episodes that depend
on (test seed, index) alone, not on how many envs run side by side.
"""

from __future__ import annotations

import dataclasses
import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bonus_her.agent.episodes import Episodes
from bonus_her.common.errors import UserError
from bonus_her.files.model import ModelFileError, load_model, save_model
from bonus_her.files.run_files import TrainOutputs
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.training.envs import EVALUATION_STREAM, episode_seed, make_env
from bonus_her.training.evaluate import evaluate_model, evaluate_policy, load_policy
from bonus_her.training.rollout import POLICY_BLOCK_ROWS, run_episodes
from bonus_her.training.train import Trainer, train_cell

HORIZON = 500
CONFIG = TrainConfig(env_id="FetchReach-v4", horizon=HORIZON, n_workers=2, rollouts_per_worker=2, hidden_units=8,
                     hidden_layers=1, buffer_size=HORIZON * 8, clip_obs=200.0)


def constant_episodes(count: int, obs: float, achieved: float, goal: float, obs_dim: int, goal_dim: int) -> Episodes:
    return Episodes(
        obs=np.full((count, HORIZON + 1, obs_dim), obs, np.float32),
        achieved_goal=np.full((count, HORIZON + 1, goal_dim), achieved, np.float32),
        goal=np.full((count, HORIZON, goal_dim), goal, np.float32),
        action=np.zeros((count, HORIZON, 4), np.float32),
        bonus_drawn=np.zeros((count, HORIZON), bool),
        success=np.zeros((count, HORIZON), np.float32),
        reward=np.full((count, HORIZON), -1.0, np.float32),
    )


@pytest.fixture
def trainer() -> Trainer:
    return Trainer(Cell.parse("100:0:REF"), CONFIG, seed=0)


def test_normaliser_statistics_come_from_her_samples_of_the_new_episodes(trainer):
    obs_dim = trainer.agent.obs_normalizer.sum.shape[0]
    goal_dim = trainer.agent.goal_normalizer.sum.shape[0]
    # Raw values beyond clip_obs = 200: only clipped values may reach the statistics. The
    # original goal (1e4 -> 200) is kept by a share 1 - future_p = 0.2 of the sample and
    # relabelled to an achieved goal (0.5) for the rest.
    trainer.store(constant_episodes(4, 1e4, 0.5, 1e4, obs_dim, goal_dim))
    count = 4 * HORIZON
    assert trainer.agent.obs_normalizer.count == count and trainer.agent.goal_normalizer.count == count
    np.testing.assert_allclose(trainer.agent.obs_normalizer.mean, 200.0)
    goal_mean = trainer.agent.goal_normalizer.mean
    expected, spread = 0.2 * 200 + 0.8 * 0.5, 199.5 * 0.4 / np.sqrt(count)
    assert np.all(np.abs(goal_mean - expected) < 5 * spread), goal_mean
    # A second batch: its sample must come from it alone, not from the buffer so far.
    trainer.store(constant_episodes(4, -1e4, -0.5, -1e4, obs_dim, goal_dim))
    np.testing.assert_allclose(trainer.agent.obs_normalizer.mean, 0.0, atol=1e-9)
    np.testing.assert_allclose(trainer.agent.goal_normalizer.mean, 0.0, atol=5 * spread)
    assert trainer.agent.obs_normalizer.count == 2 * count


def test_each_worker_stores_its_own_episodes(trainer):
    obs_dim = trainer.agent.obs_normalizer.sum.shape[0]
    goal_dim = trainer.agent.goal_normalizer.sum.shape[0]
    episodes = constant_episodes(4, 0.0, 0.0, 0.0, obs_dim, goal_dim)
    episodes.obs[:, :, 0] = np.arange(4)[:, None]
    trainer.store(episodes)
    first, second = trainer.buffers
    assert first.size == second.size == 2
    np.testing.assert_array_equal(first.storage.obs[:2, 0, 0], [0, 1])
    np.testing.assert_array_equal(second.storage.obs[:2, 0, 0], [2, 3])


# ---- evaluation ------------------------------------------------------------------------


class ScriptedAgent:
    """Moves the FetchReach gripper to the goal; after `leave_after` steps it moves away.
    The rollout calls the policy once per step for all its episodes at once, so the step of
    an episode is the call count modulo the horizon."""

    def __init__(self, horizon: int, leave_after: int | None = None) -> None:
        self.horizon, self.leave_after, self.calls = horizon, leave_after, 0

    @property
    def step(self) -> int:
        return self.calls % self.horizon

    def act(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        step = self.step
        self.calls += 1
        action = np.zeros((len(obs), 4), np.float32)
        direction = goal - obs[:, :3]
        if self.leave_after is not None and step >= self.leave_after:
            direction = -direction + 0.3
        action[:, :3] = np.clip(4 * direction, -1, 1)
        return action


def test_success_is_read_at_the_final_step():
    reaches = evaluate_policy(ScriptedAgent(30), "FetchReach-v4", 30, seed=7, episodes=6, parallel=6)
    leaves = evaluate_policy(ScriptedAgent(30, leave_after=20), "FetchReach-v4", 30, seed=7, episodes=6, parallel=6)
    assert reaches["test_success_rate"] == 1.0
    assert leaves["test_success_rate"] == 0.0
    # Leaving the goal after reaching it: the returns show the goal steps, the success does not.
    assert max(leaves["returns"]) > -30
    # Leaving at the last action only: at the goal one step before the end, not at the end.
    last = evaluate_policy(ScriptedAgent(30, leave_after=29), "FetchReach-v4", 30, seed=7, episodes=6, parallel=6)
    assert last["test_success_rate"] == 0.0
    assert [r - 1 for r in last["returns"]] == [r for r in evaluate_policy(
        ScriptedAgent(30, leave_after=28), "FetchReach-v4", 30, seed=7, episodes=6, parallel=6)["returns"]]


def test_the_epoch_test_reward_is_the_exact_mean_of_its_episodes_returns():
    config = TrainConfig(env_id="FetchReach-v4", horizon=12, n_workers=1, rollouts_per_worker=3, n_test_rollouts=1,
                         hidden_units=16, buffer_size=120)
    trainer = Trainer(Cell.parse("100:0:REF"), config, seed=0)
    trainer.agent.act = ScriptedAgent(12).act
    test_reward, _ = trainer.test_epoch(0)
    # Three integer returns: their float64 mean times 3 is an integer, a float32 mean's is not.
    assert test_reward * 3 == round(test_reward * 3)
    assert test_reward * 3 != round(test_reward) * 3, "the returns happen to have a mean of whole steps"


def test_episodes_do_not_depend_on_how_many_run_at_once():
    one = evaluate_policy(ScriptedAgent(20, leave_after=12), "FetchReach-v4", 20, seed=3, episodes=7, parallel=1)
    seven = evaluate_policy(ScriptedAgent(20, leave_after=12), "FetchReach-v4", 20, seed=3, episodes=7, parallel=7)
    assert one["returns"] == seven["returns"] and one["successes"] == seven["successes"]


def test_episode_j_of_a_test_seed_starts_from_its_own_seed():
    goals = []

    class Recording(ScriptedAgent):
        def act(self, obs, goal):
            if self.step == 0:
                # The evaluation pads each call to a fixed shape with all-zero rows: no real goal is 0.
                goals.extend(row.copy() for row in goal if row.any())
            return super().act(obs, goal)

    evaluate_policy(Recording(5), "FetchReach-v4", 5, seed=1234, episodes=5, parallel=2)
    env = make_env("FetchReach-v4")
    assert len(goals) == 5
    for index, goal in enumerate(goals):
        expected = env.reset(seed=episode_seed(1234, EVALUATION_STREAM, index))[0]["desired_goal"]
        np.testing.assert_array_equal(goal, expected.astype(np.float32))


@pytest.fixture(scope="module")
def bonus_model(tmp_path_factory):
    """A short training of 0:+10:B: its training reward is far above 0 at every step."""
    out = tmp_path_factory.mktemp("bonus")
    config = TrainConfig(env_id="FetchReach-v4", horizon=20, episodes=8, n_cycles=2, n_batches=2, batch_size=32,
                         n_test_rollouts=1, hidden_units=16, buffer_size=20 * 16)
    summary = train_cell(Cell.parse("0:+10:B"), config, seed=1, outputs=TrainOutputs.in_directory(out))
    assert summary["train_reward"] > 0
    return out / "model.safetensors"


def test_an_evaluation_builds_the_policy_alone_and_never_imports_the_compiler(bonus_model, tmp_path):
    """An evaluation job is mostly start-up: building the critic's and actor's optimisers made
    torch import its compiler (torch._dynamo), more CPU time than loading torch itself. The
    policy it tests needs the actor and the normalisers only."""
    script = ("import sys; from pathlib import Path; from bonus_her.training.evaluate import evaluate_to_file; "
              f"evaluate_to_file(Path({str(bonus_model)!r}), 5, 2, Path({str(tmp_path / 'e.json')!r})); "
              "print(sorted(name for name in sys.modules if name.startswith('torch._dynamo'))[:1])")
    found = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert found.strip() == "[]"
    agent, _ = load_policy(bonus_model)
    assert not hasattr(agent, "critic") and not hasattr(agent, "actor_optimizer")


def test_the_tested_policy_acts_as_the_trained_agent_bit_for_bit(bonus_model):
    """The evaluation's policy and a training agent with the same weights give the same bits."""
    import torch

    from bonus_her.agent.ddpg import DDPG

    policy, model = load_policy(bonus_model)
    trained = DDPG(policy.config, 10, 3, 4, generator=torch.Generator().manual_seed(1))
    trained.actor.load_state_dict(model.actor)
    trained.obs_normalizer.load_state_dict(model.obs_normalizer)
    trained.goal_normalizer.load_state_dict(model.goal_normalizer)
    rng = np.random.default_rng(4)
    obs, goal = rng.normal(size=(16, 10)).astype(np.float32), rng.normal(size=(16, 3)).astype(np.float32)
    np.testing.assert_array_equal(policy.act(obs, goal), trained.act(obs, goal))


def test_evaluation_uses_the_unmodified_reward(bonus_model):
    result = evaluate_model(bonus_model, seed=5, episodes=8)
    assert all(-20 <= value <= 0 for value in result["returns"]), result["returns"]
    assert all(float(value).is_integer() for value in result["returns"])


def test_evaluation_is_deterministic_and_steps_with_the_policys_own_actions(bonus_model, monkeypatch):
    import bonus_her.training.evaluate

    agent, _ = load_policy(bonus_model)
    chosen, stepped = [], []
    original_act = agent.act

    def recording_act(obs, goal):
        actions = original_act(obs, goal)
        chosen.append(actions.copy())
        return actions

    def recording_env(env_id):
        env = make_env(env_id)
        step = env.step
        env.step = lambda action: (stepped.append(np.array(action, copy=True)), step(action))[1]
        return env

    monkeypatch.setattr(agent, "act", recording_act)
    monkeypatch.setattr(bonus_her.training.evaluate, "make_env", recording_env)
    np.random.seed(1)
    first = evaluate_policy(agent, "FetchReach-v4", 20, seed=9, episodes=4, parallel=4)
    np.random.seed(2)
    second = evaluate_policy(agent, "FetchReach-v4", 20, seed=9, episodes=4, parallel=4)
    assert first == second
    # One policy call of a fixed-shape block per step, and each env steps with its row of
    # it, unchanged; the block's padding rows act nowhere.
    assert all(len(actions) == POLICY_BLOCK_ROWS for actions in chosen)
    np.testing.assert_array_equal(np.concatenate([actions[:4] for actions in chosen]), np.stack(stepped))


def test_the_evaluation_record_names_its_model_env_and_episodes(bonus_model):
    result = evaluate_model(bonus_model, seed=5, episodes=3)
    assert set(result) == {"test_reward", "test_success_rate", "episodes", "seed", "env", "horizon", "returns",
                           "successes", "cell", "train_seed", "config_sha256", "model_sha256", "policy_block_rows"}
    assert result["policy_block_rows"] == POLICY_BLOCK_ROWS
    # The model it evaluated: the file's bytes, and the settings of the training in it.
    assert result["model_sha256"] == hashlib.sha256(Path(bonus_model).read_bytes()).hexdigest()
    assert result["config_sha256"] == load_model(bonus_model).config.sha256()
    assert (result["cell"], result["train_seed"], result["seed"], result["episodes"]) == ("0:+10:B", 1, 5, 3)
    assert (result["env"], result["horizon"]) == ("FetchReach-v4", 20)
    assert len(result["returns"]) == len(result["successes"]) == 3
    assert all(type(value) is int and value in (0, 1) for value in result["successes"])
    assert result["test_success_rate"] == np.mean(result["successes"])
    assert result["test_reward"] == np.mean(result["returns"])


@pytest.mark.parametrize("episodes", [0, -3])
def test_evaluating_no_episodes_is_refused(bonus_model, episodes):
    with pytest.raises(UserError, match=f"episodes = {episodes} is not allowed"):
        evaluate_model(bonus_model, seed=5, episodes=episodes)


def test_a_model_whose_tensors_do_not_fit_its_settings_names_them_before_building_the_networks(bonus_model, tmp_path):
    model = load_model(bonus_model)
    wider = dataclasses.replace(model, config=model.config.with_overrides(hidden_units=32))
    save_model(tmp_path / "model.safetensors", wider)
    with pytest.raises(ModelFileError, match=r"has actor weights that do not fit its own settings \(3 hidden layers "
                                             r"of 32 units on FetchReach-v4\)"):
        load_policy(tmp_path / "model.safetensors")


def test_a_reason_without_a_message_is_named_by_its_type(bonus_model, monkeypatch):
    from bonus_her.agent.normalizer import Normalizer

    def refuses(self, state):
        raise KeyError()

    monkeypatch.setattr(Normalizer, "load_state_dict", refuses)
    with pytest.raises(ModelFileError, match=r"does not fit its own settings \(KeyError\)"):
        load_policy(bonus_model)


def test_a_model_is_evaluated_on_another_env_of_the_same_sizes_and_refused_on_others(tmp_path):
    out = tmp_path / "push"
    config = TrainConfig(env_id="FetchPush-v4", horizon=10, episodes=4, n_cycles=1, n_batches=1, batch_size=16,
                         n_test_rollouts=1, hidden_units=8, buffer_size=10 * 8)
    train_cell(Cell.parse("100:0:REF"), config, seed=0, outputs=TrainOutputs.in_directory(out))
    # FetchSlide has FetchPush's observation, goal and action sizes.
    result = evaluate_model(out / "model.safetensors", seed=5, episodes=2, env_id="FetchSlide-v4")
    assert result["env"] == "FetchSlide-v4" and len(result["returns"]) == 2
    with pytest.raises(UserError, match="'FetchReach-v4' has other observation/goal/action sizes than 'FetchPush-v4'"):
        evaluate_model(out / "model.safetensors", seed=5, episodes=2, env_id="FetchReach-v4")


def test_a_model_trained_on_a_gpu_is_evaluated_on_the_cpu(bonus_model, tmp_path):
    model = load_model(bonus_model)
    save_model(tmp_path / "model.safetensors", dataclasses.replace(model, config=model.config.with_overrides(device="cuda")))
    agent, _ = load_policy(tmp_path / "model.safetensors")
    assert agent.device.type == "cpu" and next(agent.actor.parameters()).device.type == "cpu"


def test_evaluation_means_are_exact_fractions_of_the_episodes(bonus_model, monkeypatch):
    """47 of 50 is 0.94 exactly as the episodes say, not float32's 0.9399999976 (which the
    pipeline's file check rejects as not the mean of its episodes)."""
    import bonus_her.training.evaluate

    successes = np.array([1.0] * 47 + [0.0] * 3, np.float32)
    returns = np.linspace(-50, -3, 50).astype(np.float32)
    monkeypatch.setattr(bonus_her.training.evaluate, "test_episodes", lambda envs, seeds, horizon, act: (returns, successes))
    agent, _ = load_policy(bonus_model)
    result = evaluate_policy(agent, "FetchReach-v4", 20, seed=9, episodes=50, parallel=1)
    assert result["test_success_rate"] == 47 / 50
    assert result["test_reward"] == sum(result["returns"]) / 50


def test_the_policy_acts_on_the_float32_observations_that_are_stored():
    """baselines' rollout worker keeps o and g in float32 arrays and feeds the policy those."""
    seen = []

    def policy(obs, goal):
        seen.append((obs.copy(), goal.copy()))
        return np.full((len(obs), 4), 0.5, np.float32)

    episodes = run_episodes([make_env("FetchReach-v4") for _ in range(2)], [1, 2], 4, policy)
    for name in ("obs", "goal", "achieved_goal", "action", "reward", "success"):
        assert getattr(episodes, name).dtype == np.float32, name
    for index, seed in enumerate([1, 2]):  # the first achieved goal is the reset's, as baselines stores it
        first = make_env("FetchReach-v4").reset(seed=seed)[0]
        np.testing.assert_array_equal(episodes.achieved_goal[index, 0], first["achieved_goal"].astype(np.float32))
    assert len(seen) == 4
    for t, (obs, goal) in enumerate(seen):
        assert obs.dtype == goal.dtype == np.float32
        np.testing.assert_array_equal(obs, episodes.obs[:, t])
        np.testing.assert_array_equal(goal, episodes.goal[:, t])
