"""Evaluate a trained policy: deterministic actions in the unmodified env and reward.

Episode j of test seed s is reset with episode_seed(s, EVALUATION_STREAM, j), and the
policy always runs on blocks of the same shape (rollout.fixed_shape_policy), so the results
do not depend on how many envs run in parallel nor on the torch thread count.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from bonus_her.agent.ddpg import Policy
from bonus_her.common.atomic import write_json_atomic
from bonus_her.common.errors import UserError
from bonus_her.files.model import (
    ModelFileError,
    ModelIdentity,
    SavedModel,
    check_model_fits,
    check_model_identity,
    load_model,
)
from bonus_her.files.run_files import file_sha256
from bonus_her.study.tasks import check_env_id
from bonus_her.training.envs import EVALUATION_STREAM, env_dimensions, episode_seed, make_env
from bonus_her.training.provenance import code_version, provenance
from bonus_her.training.rollout import POLICY_BLOCK_ROWS, fixed_shape_policy, test_episodes

# Ten thousand times the paper's 1,000 per test seed: a bound that stops a typo (an extra
# zero, an exponent) from running for years.
MAX_TEST_EPISODES = 10_000_000


def load_trained(model_path: Path, build: Callable[..., Policy] = Policy) -> tuple[Policy, SavedModel]:
    """The model file's contents and the agent `build(config, obs_dim, goal_dim, action_dim)`
    makes on the CPU, holding what of the model it takes (its `load_saved`)."""
    model = load_model(model_path)
    config = model.config.with_overrides(device="cpu")
    dimensions = env_dimensions(make_env(config.env_id))
    check_model_fits(model, model_path, *dimensions)
    agent = build(config, *dimensions)
    try:
        agent.load_saved(model)
    except (KeyError, TypeError, ValueError, RuntimeError) as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ModelFileError(model_path, f"does not fit its own settings ({reason})") from None
    return agent, model


def load_policy(model_path: Path, threads: int = 1) -> tuple[Policy, SavedModel]:
    """The trained policy (actor and normalisers on the CPU) and the model file's contents."""
    torch.set_num_threads(threads)
    return load_trained(model_path, Policy)


def evaluate_policy(agent: Policy, env_id: str, horizon: int, seed: int, episodes: int, parallel: int = 10) -> dict:
    """Per-episode returns and final-step successes of `episodes` test episodes."""
    envs = [make_env(env_id) for _ in range(min(parallel, episodes))]
    seeds = [episode_seed(seed, EVALUATION_STREAM, index) for index in range(episodes)]
    returns, successes = test_episodes(envs, seeds, horizon, fixed_shape_policy(agent.act))
    return {
        # In float64: a float32 mean of 47 successes in 50 is 0.9399999976, not the 0.94 that
        # the episodes give, and the run's file check compares the two.
        "test_reward": float(np.mean(returns, dtype=np.float64)),
        "test_success_rate": float(np.mean(successes, dtype=np.float64)),
        "episodes": episodes,
        "seed": seed,
        "env": env_id,
        "horizon": horizon,
        "policy_block_rows": POLICY_BLOCK_ROWS,
        "returns": returns.tolist(),
        "successes": successes.astype(int).tolist(),
    }


def evaluate_model(model_path: Path, seed: int, episodes: int, env_id: str | None = None, threads: int = 1,
                   trained_as: ModelIdentity | None = None) -> dict:
    """The evaluation of a model file, with the sha256 of the file and the cell, training seed
    and settings' hash of the model in it; `trained_as`, when given, is the training the
    model must come from (the pipeline's cell folder and study)."""
    if not 0 < episodes <= MAX_TEST_EPISODES:
        raise UserError(f"episodes = {episodes} is not allowed; it must be an integer in 1..{MAX_TEST_EPISODES}")
    if env_id is not None:
        check_env_id(env_id)
    agent, model = load_policy(model_path, threads)
    if trained_as is not None:
        check_model_identity(model, model_path, trained_as)
    model_sha256 = file_sha256(model_path)
    env_id = env_id or agent.config.env_id
    trained_on = agent.config.env_id
    if env_id != trained_on and env_dimensions(make_env(env_id)) != env_dimensions(make_env(trained_on)):
        raise UserError(f"env id {env_id!r} has other observation/goal/action sizes than {trained_on!r}, the model's env")
    result = evaluate_policy(agent, env_id, agent.config.horizon, seed, episodes)
    result["cell"] = model.cell.label
    result["train_seed"] = model.seed
    result["config_sha256"] = model.config.sha256()
    result["model_sha256"] = model_sha256
    return result


# Not mutated: writing the result file and its provenance (the CLI and pipeline tests).
# pragma: no mutate start
def evaluate_to_file(model_path: Path, seed: int, episodes: int, out: Path, threads: int = 1,
                     env_id: str | None = None, trained_as: ModelIdentity | None = None) -> dict:
    """Evaluate and write the result JSON (atomically), with where it was computed: the code
    version taken when the evaluation starts, as a training's is, not when it ends."""
    code = code_version()
    result = evaluate_model(model_path, seed, episodes, env_id, threads, trained_as)
    result["provenance"] = provenance("cpu", code=code)
    write_json_atomic(out, result)
    return result
# pragma: no mutate end
