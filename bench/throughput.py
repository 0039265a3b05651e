"""Throughput of the trainer on one core, as ratios to the raw env and matrix rates.

Run: python bench/throughput.py [--precision fp32|bf16] [--epochs 1] [--out bench/out/throughput.json]
Prints a table and writes JSON. Every number is measured in this one run, so ratios are
comparable even on a shared, noisy machine.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from bonus_her import versions
from bonus_her.common.atomic import write_json_atomic
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.training.envs import EVALUATION_STREAM, episode_seed, make_env
from bonus_her.training.evaluate import evaluate_policy
from bonus_her.training.rollout import run_episodes
from bonus_her.training.train import Trainer

# A widely used PyTorch port of baselines HER, whole loop on FetchSlide here (measured on this project's development machine).
REFERENCE_PORT_EPISODES_PER_S = 3.2
UPDATE_FLOP_PER_SAMPLE = 0.78e9 / 256  # baselines-sized DDPG update (NOTES.md)


def timed(function, *args, repeat: int = 1) -> float:
    start = time.perf_counter()
    for _ in range(repeat):
        function(*args)
    return (time.perf_counter() - start) / repeat


def raw_env_steps_per_s(env_id: str, steps: int) -> float:
    env = make_env(env_id)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, env.action_space.shape[0])).astype(np.float32)
    env.reset(seed=0)
    start = time.perf_counter()
    for t in range(steps):
        if t % 60 == 0:
            env.reset(seed=t)
        env.step(actions[t])
    return steps / (time.perf_counter() - start)


def replayed_env_steps_per_s(agent, config: TrainConfig, seed: int, episodes: int) -> float:
    """The env alone, stepping the evaluation's own actions from the same initial states."""
    envs = [make_env(config.env_id) for _ in range(10)]
    seeds = [episode_seed(seed, EVALUATION_STREAM, index) for index in range(episodes)]
    recorded = [
        run_episodes(envs, seeds[start : start + len(envs)], config.horizon, agent.act).action
        for start in range(0, episodes, len(envs))
    ]
    env = envs[0]
    start = time.perf_counter()
    for batch, actions in enumerate(recorded):
        for offset, episode_actions in enumerate(actions):
            env.reset(seed=seeds[batch * len(envs) + offset])
            for action in episode_actions:
                env.step(action)
    return episodes * config.horizon / (time.perf_counter() - start)


def matmul_gflops(dtype: torch.dtype) -> float:
    a = torch.randn(256, 256).to(dtype)
    b = torch.randn(256, 256).to(dtype)
    for _ in range(20):
        a @ b
    repeat = 400
    seconds = timed(lambda: a @ b, repeat=repeat)
    return 2 * 256**3 / seconds / 1e9


def measure(precision: str, epochs: int) -> dict:
    torch.set_num_threads(1)
    config = TrainConfig(precision=precision, episodes=epochs * 200)
    results: dict[str, float] = {}
    results["raw_env_steps_per_s"] = raw_env_steps_per_s(config.env_id, 3000)
    results["matmul_fp32_gflops"] = matmul_gflops(torch.float32)
    results["matmul_bf16_gflops"] = matmul_gflops(torch.bfloat16)

    trainer = Trainer(Cell.parse("50:-1:B"), config, seed=0)
    trainer.run_cycle()  # warm-up, and fills the buffers
    rollout_seconds = timed(
        lambda: run_episodes(trainer.envs, [1, 2, 3, 4], config.horizon, trainer.exploring_policy), repeat=5
    )
    results["rollout_steps_per_s"] = 4 * config.horizon / rollout_seconds

    def one_update():
        batches = [
            buffer.sample(trainer.rngs["her"], config.batch_size, trainer.sampler)
            for buffer in trainer.buffers
        ]
        trainer.agent.update(batches)

    update_seconds = timed(one_update, repeat=200)
    # One "update" here is one gradient step of both workers: 2 x 256 transitions.
    results["updates_per_s"] = 1 / update_seconds
    results["worker_updates_per_s"] = config.n_workers / update_seconds
    floor_seconds = config.n_workers * config.batch_size * UPDATE_FLOP_PER_SAMPLE / (results["matmul_fp32_gflops"] * 1e9)
    results["update_vs_matmul_floor"] = floor_seconds / update_seconds

    fresh = Trainer(Cell.parse("50:-1:B"), config, seed=0)
    start = time.perf_counter()
    with open(os.devnull, "w") as log:
        fresh.run(checkpoint_path=None, log=log)
    loop_seconds = time.perf_counter() - start
    results["whole_loop_episodes_per_s"] = fresh.progress.run.episodes / loop_seconds
    results["whole_loop_vs_reference_port"] = results["whole_loop_episodes_per_s"] / REFERENCE_PORT_EPISODES_PER_S

    # The floor of the whole loop: every env step (training and per-epoch test rollouts) at
    # the raw env rate, every update at the measured fp32 matrix peak.
    steps_per_episode = config.horizon * (1 + config.n_test_rollouts * config.episodes_per_cycle / config.episodes_per_epoch)
    updates_per_episode = config.n_batches / config.episodes_per_cycle
    floor_episode_seconds = steps_per_episode / results["raw_env_steps_per_s"] + updates_per_episode * floor_seconds
    results["whole_loop_floor_episodes_per_s"] = 1 / floor_episode_seconds
    results["whole_loop_vs_floor"] = results["whole_loop_episodes_per_s"] * floor_episode_seconds

    # Evaluation against the env stepping the very same actions: the policy's actions move the
    # arm and puck more than random ones (more contacts, slower physics), so the random-action
    # rate above is not the right denominator for the evaluator's own overhead.
    episodes = 200
    start = time.perf_counter()
    evaluate_policy(fresh.agent, config.env_id, config.horizon, seed=5, episodes=episodes)
    results["evaluation_steps_per_s"] = episodes * config.horizon / (time.perf_counter() - start)
    results["replayed_env_steps_per_s"] = replayed_env_steps_per_s(fresh.agent, config, seed=5, episodes=episodes)
    results["evaluation_vs_replayed_env"] = results["evaluation_steps_per_s"] / results["replayed_env_steps_per_s"]
    results["evaluation_vs_raw_env"] = results["evaluation_steps_per_s"] / results["raw_env_steps_per_s"]
    results["paper_cell_core_hours"] = 96_000 / results["whole_loop_episodes_per_s"] / 3600
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--precision", choices=("fp32", "bf16"), default="fp32")
    parser.add_argument("--epochs", type=int, default=1, help="whole-loop epochs to time (200 episodes each)")
    parser.add_argument("--out", type=Path, default=Path("bench/out/throughput.json"))
    args = parser.parse_args()
    results = measure(args.precision, args.epochs)
    print(f"{'measure':36s} {'value':>12s}")
    for name, value in results.items():
        print(f"{name:36s} {value:12.3f}")
    payload = {
        "precision": args.precision,
        "epochs": args.epochs,
        "machine": platform.processor() or platform.machine(),
        "python": sys.version.split()[0],
        "versions": versions(),
        "results": results,
    }
    write_json_atomic(args.out, payload)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
