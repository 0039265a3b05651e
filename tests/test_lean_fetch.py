"""The lean Fetch step gives gymnasium-robotics' env.step bits, on every supported task.

Two copies of one task are driven side by side, one with the env's own reset and step, the
other with lean_fetch's, on the same seeds and actions: random actions (beyond the action
box, to be clipped, and signed zeros), a scripted controller that pushes and grasps the
object, and an untrained DDPG actor with its exploration noise. Observations, achieved and
desired goals, rewards and successes must be the same bytes and types at every step, and the
whole simulator state and the env's np_random the same after every episode.
"""

import numpy as np
import pytest
import torch

from bonus_her.agent.ddpg import DDPG
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.study.tasks import SUPPORTED_ENV_IDS
from bonus_her.training import lean_fetch
from bonus_her.training.envs import env_dimensions, make_env
from bonus_her.training.lean_fetch import LeanFetchEnv
from bonus_her.training import rollout
from bonus_her.training.train import Trainer

# Everything of MjData that one step carries into the next, and what it reads out.
SIMULATOR_STATE = ("time", "qpos", "qvel", "act", "ctrl", "mocap_pos", "mocap_quat", "qacc_warmstart", "qacc",
                   "xpos", "xquat", "site_xpos", "site_xmat")


def random_actions(rng: np.random.Generator, horizon: int) -> np.ndarray:
    actions = rng.uniform(-1.5, 1.5, (horizon, 4)).astype(np.float32)
    actions[rng.random((horizon, 4)) < 0.05] = -0.0
    actions[rng.random((horizon, 4)) < 0.05] = 1.0
    return actions


def scripted_action(observation: dict, rng: np.random.Generator) -> np.ndarray:
    """Behind the object, then through it towards the goal, the fingers opening and closing:
    contacts on every task with an object."""
    obs, goal = observation["observation"], observation["desired_goal"]
    grip = obs[:3]
    target = goal
    if obs.shape[0] > 10:
        block = obs[3:6]
        behind = block + 0.05 * (block - goal) / (np.linalg.norm(block - goal) + 1e-9)
        target = behind if np.linalg.norm(grip[:2] - behind[:2]) > 0.02 else goal
    return np.append(np.clip(10 * (target - grip), -1.2, 1.2), rng.uniform(-1, 1)).astype(np.float32)


def ddpg_policy(env_id: str):
    config = TrainConfig(env_id=env_id, hidden_units=64)
    agent = DDPG(config, *env_dimensions(make_env(env_id)), torch.Generator().manual_seed(3))
    noise = np.random.default_rng(4)
    return lambda observation: agent.explore(
        agent.act(observation["observation"][None].astype(np.float32),
                  observation["desired_goal"][None].astype(np.float32)), noise)[0]


def assert_same_bits(expected, actual, where: str) -> None:
    assert type(actual) is type(expected), where
    if isinstance(expected, dict):
        assert expected.keys() == actual.keys(), where
        for key in expected:
            assert_same_bits(expected[key], actual[key], f"{where} {key}")
    elif isinstance(expected, tuple):
        assert len(actual) == len(expected), where
        for index, (one, other) in enumerate(zip(expected, actual)):
            assert_same_bits(one, other, f"{where} [{index}]")
    elif isinstance(expected, (np.ndarray, np.generic)):
        assert (actual.dtype, actual.shape) == (expected.dtype, expected.shape), where
        assert actual.tobytes() == expected.tobytes(), f"{where}: {expected} != {actual}"
    else:
        assert actual == expected, where


def assert_same_state(own, lean: LeanFetchEnv, where: str) -> None:
    for name in SIMULATOR_STATE:
        assert_same_bits(np.asarray(getattr(own.data, name)), np.asarray(getattr(lean.env.data, name)),
                         f"{where} MjData.{name}")
    assert own.np_random.bit_generator.state == lean.env.np_random.bit_generator.state, f"{where} np_random"


def compare_episodes(env_id: str, seeds, episodes_per_seed: int, horizon: int = 50) -> int:
    """Drive both paths through the episodes; returns how many steps were compared."""
    own, lean = make_env(env_id, lean_step=False), make_env(env_id)
    assert isinstance(lean, LeanFetchEnv) and not isinstance(own, LeanFetchEnv)
    policy = ddpg_policy(env_id)
    steps = 0
    for seed in seeds:
        rng = np.random.default_rng(seed)
        for episode in range(episodes_per_seed):
            reset_seed = seed * 1000 + episode
            expected = own.reset(seed=reset_seed)
            assert_same_bits(expected, lean.reset(seed=reset_seed), f"{env_id} reset {reset_seed}")
            assert_same_state(own, lean, f"{env_id} after reset {reset_seed}")
            kind = episode % 3
            actions = random_actions(rng, horizon)
            observation = expected[0]
            for t in range(horizon):
                action = (actions[t] if kind == 0 else scripted_action(observation, rng) if kind == 1
                          else policy(observation))
                expected = own.step(action)
                assert_same_bits(expected, lean.step(action), f"{env_id} seed {reset_seed} step {t}")
                observation = expected[0]
                steps += 1
            assert_same_state(own, lean, f"{env_id} after episode {reset_seed}")
    return steps


@pytest.mark.parametrize("env_id", SUPPORTED_ENV_IDS)
def test_a_few_episodes_of_every_task_give_env_step_bits(env_id):
    assert compare_episodes(env_id, seeds=[0], episodes_per_seed=3) == 150


@pytest.mark.slow
@pytest.mark.parametrize("env_id", SUPPORTED_ENV_IDS)
def test_thousands_of_steps_of_every_task_give_env_step_bits(env_id):
    assert compare_episodes(env_id, seeds=[1, 2, 3, 4], episodes_per_seed=12) == 2400


def test_the_objects_move_and_goals_are_reached_in_the_compared_episodes():
    """The comparison covers contacts and successes, not a gripper waving in the air."""
    own = make_env("FetchPush-v4", lean_step=False)
    rng = np.random.default_rng(0)
    moved, successes = 0.0, 0
    for seed in range(3):
        observation, _ = own.reset(seed=seed)
        start = observation["achieved_goal"].copy()
        for _ in range(50):
            observation, _, _, _, info = own.step(scripted_action(observation, rng))
            successes += int(info["is_success"])
        moved = max(moved, float(np.linalg.norm(observation["achieved_goal"] - start)))
    assert moved > 0.05 and successes > 0


def test_rollouts_and_test_episodes_are_the_same_with_either_step():
    env_id = "FetchPickAndPlace-v4"
    policy = lambda obs, goal: np.tanh(obs[:, :4] * 7 - goal[:, :1]).astype(np.float32)  # noqa: E731
    seeds = [11, 12, 13]
    own = rollout.run_episodes([make_env(env_id, lean_step=False) for _ in seeds], seeds, 30, policy)
    lean = rollout.run_episodes([make_env(env_id) for _ in seeds], seeds, 30, policy)
    for name in own.__dataclass_fields__:
        assert_same_bits(getattr(own, name), getattr(lean, name), name)
    own_tests = rollout.test_episodes([make_env(env_id, lean_step=False) for _ in range(2)], seeds, 30, policy)
    lean_tests = rollout.test_episodes([make_env(env_id) for _ in range(2)], seeds, 30, policy)
    assert_same_bits(own_tests, lean_tests, "test episodes")


def test_a_short_training_has_the_same_tensors_with_either_step(tiny_config):
    """Two cycles, their updates and a test epoch with env.step, with the lean step, and with
    env.step for the first cycle then resumed from its state with the lean step (a training
    that resumes across the change): every tensor and array of the trainer's state (networks,
    optimisers, normalisers, replay, random streams, progress)."""
    cell = Cell.parse("50:-1:B")
    states = {}
    for lean_step in (False, True):
        trainer = Trainer(cell, tiny_config, seed=3, lean_step=lean_step)
        assert isinstance(trainer.envs[0], LeanFetchEnv) == lean_step
        for _ in range(tiny_config.n_cycles):
            trainer.run_cycle()
        trainer.finish_epoch()
        states[lean_step] = trainer.state_dict()
    before = Trainer(cell, tiny_config, seed=3, lean_step=False)
    before.run_cycle()
    resumed = Trainer(cell, tiny_config, seed=3, lean_step=True)
    resumed.load_state_dict(before.state_dict())
    for _ in range(tiny_config.n_cycles - 1):
        resumed.run_cycle()
    resumed.finish_epoch()
    resumed.progress.code_parts.pop()  # the record of the resumption itself
    assert_same_tree(states[False], states[True], "lean")
    assert_same_tree(states[False], resumed.state_dict(), "resumed")


WALL_TIME = {"timings", "seconds"}  # the progress's wall times, the only part of a state that may differ


def assert_same_tree(expected, actual, where: str) -> None:
    if isinstance(expected, dict):
        assert expected.keys() == actual.keys(), where
        for key in expected.keys() - WALL_TIME:
            assert_same_tree(expected[key], actual[key], f"{where}.{key}")
    elif isinstance(expected, (list, tuple)):
        assert len(expected) == len(actual), where
        for index, (one, other) in enumerate(zip(expected, actual)):
            assert_same_tree(one, other, f"{where}[{index}]")
    elif isinstance(expected, torch.Tensor):
        assert expected.dtype == actual.dtype and torch.equal(expected, actual), where
    elif isinstance(expected, np.ndarray):
        assert_same_bits(expected, actual, where)
    else:
        assert expected == actual, where


def test_gymnasium_robotics_computes_what_the_lean_step_was_checked_against():
    """A gymnasium-robotics whose Fetch code differs (another version, a patch) fails here: the
    lean step must be checked against it again (this file) and VERIFIED_SOURCES_SHA256 updated."""
    import gymnasium_robotics

    assert gymnasium_robotics.__version__ == "1.4.2"
    assert lean_fetch.mirrored_sources_sha256() == lean_fetch.VERIFIED_SOURCES_SHA256


def test_other_gymnasium_robotics_code_gets_the_envs_own_step(monkeypatch, capsys):
    monkeypatch.setattr(lean_fetch, "VERIFIED_SOURCES_SHA256", "0" * 64)
    lean_fetch.lean_step_verified.cache_clear()
    try:
        env = make_env("FetchReach-v4")
        assert not isinstance(env, LeanFetchEnv) and env.unwrapped is env
        assert "rollouts use the env's own step" in capsys.readouterr().err
    finally:
        monkeypatch.undo()
        lean_fetch.lean_step_verified.cache_clear()
    assert isinstance(make_env("FetchReach-v4"), LeanFetchEnv)


def test_the_lean_step_refuses_what_it_does_not_drive():
    with pytest.raises(ValueError, match="unwrapped, unrendered MujocoFetchEnv"):
        LeanFetchEnv(make_env("FetchReach-v4"))  # already lean
    with pytest.raises(ValueError, match="Action dimension mismatch"):
        make_env("FetchReach-v4").step(np.zeros(3, np.float32))
