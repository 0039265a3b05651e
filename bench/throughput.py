"""Whole-training throughput with gymnasium-robotics' env.step and with the lean step, and
the update against a floor measured on the update's own matrix shapes.

Run: python bench/throughput.py [--config config/study.yaml] [--repeats 5] [--cycles 2]
         [--out bench/out/throughput.json]

Two trainers of one cell and seed, one stepping its envs with env.step and one with
lean_fetch, train side by side in one process on one thread. They are bit-identical
(tests/test_lean_fetch.py), so both do exactly the same work: training cycles with their
updates, each followed by its share of the per-epoch test episodes (n_test_rollouts x
episodes_per_cycle per n_cycles cycles), the paths alternating cycle by cycle and taking
turns to go first. A repeat is `--cycles` cycles of each; its training episodes per second,
in process CPU time (the core time a one-thread training pays; less disturbed by the other
jobs of a shared machine than the wall clock, which is given too), is the whole training's
rate. The lean-to-env.step ratio of the rates is taken per repeat: its median, min and max
are `lean_ratio`, `lean_ratio_min` and `lean_ratio_max`. Only ratios of one run compare.

The floor: every matrix product of one update (forward, input and weight gradients of each
layer of the actor, the critic, their targets and the critic seen by the actor's loss, as
DDPG.update runs them) timed alone at its own shape, best of several, and summed. A 256 x
256 x 256 product that stays in cache, the floor this script used before, is also given.
bf16: the update timed in bfloat16 autocast against fp32, with whether this CPU has
bfloat16 units (avx512_bf16 or amx_bf16 in /proc/cpuinfo).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

from bonus_her import versions
from bonus_her.agent.ddpg import DDPG
from bonus_her.agent.device import cpu_bf16_flags
from bonus_her.common.atomic import write_json_atomic
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig, load_config
from bonus_her.training.envs import EPOCH_TEST_STREAM, env_dimensions, episode_seed, make_env
from bonus_her.training.provenance import cpu_model
from bonus_her.training.rollout import test_episodes
from bonus_her.training.train import Trainer

CELL = Cell.parse("50:-10:NG")  # a study cell; every cell's loop does the same work per episode
PATHS = {"env.step": False, "lean": True}
# The trainer is one thread: its process CPU time is the core time a training pays, and on a
# shared machine it counts less of the others' load than the wall clock does.
CLOCKS = ("cpu", "wall")


def best_seconds(function, repeat: int, rounds: int = 5) -> float:
    """The fastest of `rounds` timings of `repeat` calls, per call, in CPU seconds."""
    function()
    best = float("inf")
    for _ in range(rounds):
        start = time.process_time()
        for _ in range(repeat):
            function()
        best = min(best, (time.process_time() - start) / repeat)
    return best


def update_products(config: TrainConfig, obs_dim: int, goal_dim: int, action_dim: int) -> list[tuple[int, int, int]]:
    """(m, k, n) of every matrix product of one DDPG.update on the stacked batch of
    n_workers x batch_size rows: forward of each linear layer; in the backward pass the weight
    gradient of each trained layer and the input gradient of each layer the gradient flows
    through (not into the batch's own inputs)."""
    rows, hidden = config.n_workers * config.batch_size, config.hidden_units

    def widths(n_inputs: int, n_outputs: int) -> list[tuple[int, int]]:
        sizes = [n_inputs] + [hidden] * config.hidden_layers + [n_outputs]
        return list(zip(sizes[:-1], sizes[1:]))

    actor = widths(obs_dim + goal_dim, action_dim)
    critic = widths(obs_dim + goal_dim + action_dim, 1)
    products = []
    for layers in (actor, critic):  # the targets, without gradients
        products += [(rows, n_in, n_out) for n_in, n_out in layers]
    for layers in (actor, critic):  # trained: weight gradients, input gradients past the first layer
        products += [(rows, n_in, n_out) for n_in, n_out in layers]
        products += [(n_out, rows, n_in) for n_in, n_out in layers]
        products += [(rows, n_out, n_in) for n_in, n_out in layers[1:]]
    # The critic seen by the actor's loss (frozen weights): forward, and input gradients down
    # to its first layer's input, where the actor's action enters.
    products += [(rows, n_in, n_out) for n_in, n_out in critic]
    products += [(rows, n_out, n_in) for n_in, n_out in critic]
    return products


def products_floor_seconds(products: list[tuple[int, int, int]]) -> float:
    total = 0.0
    for m, k, n in products:
        a, b = torch.randn(m, k), torch.randn(k, n)
        total += best_seconds(lambda: torch.mm(a, b), repeat=5, rounds=3)
    return total


def cached_256_gflops() -> float:
    a, b = torch.randn(256, 256), torch.randn(256, 256)
    return 2 * 256**3 / best_seconds(lambda: a @ b, repeat=200) / 1e9


def update_seconds(agent: DDPG, trainer: Trainer, updates: int, rounds: int = 3) -> float:
    """DDPG.update of `agent` on batches from the trainer's replay, per update."""
    def one_update():
        batches = [buffer.sample(trainer.rngs["her"], trainer.config.batch_size, trainer.sampler)
                   for buffer in trainer.buffers]
        agent.update(batches)

    return best_seconds(one_update, repeat=updates, rounds=rounds)


def unit_seconds(trainer: Trainer, test_count: int, first_test: int) -> tuple[float, float]:
    """One training cycle and its share of test episodes: (CPU seconds, wall seconds)."""
    seeds = [episode_seed(trainer.seed, EPOCH_TEST_STREAM, first_test + index) for index in range(test_count)]
    cpu, wall = time.process_time(), time.perf_counter()
    trainer.run_cycle()
    test_episodes(trainer.envs, seeds, trainer.config.horizon, trainer.agent.act)
    return time.process_time() - cpu, time.perf_counter() - wall


def env_steps_per_s(lean_step: bool, env_id: str, steps: int, horizon: int) -> float:
    env = make_env(env_id, lean_step)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 4)).astype(np.float32)
    start = time.process_time()
    for t in range(steps):
        if t % horizon == 0:
            env.reset(seed=t)
        env.step(actions[t])
    return steps / (time.process_time() - start)


def measure(config: TrainConfig, repeats: int, cycles: int) -> dict:
    torch.set_num_threads(1)
    trainers = {name: Trainer(CELL, config, seed=0, lean_step=lean) for name, lean in PATHS.items()}
    for trainer in trainers.values():
        trainer.run_cycle()  # fills the replay buffers that the updates sample
    # A cycle's share of the per-epoch test episodes (8 of the study's 80 per 10 cycles).
    test_count = round(config.n_test_rollouts * config.episodes_per_cycle / config.n_cycles)
    episodes = cycles * config.episodes_per_cycle
    rates = {clock: {name: [] for name in PATHS} for clock in CLOCKS}
    unit = 0
    for index in range(repeats):
        seconds = {clock: dict.fromkeys(PATHS, 0.0) for clock in CLOCKS}
        for _ in range(cycles):  # the paths alternate cycle by cycle, each going first in turn
            for name in (list(PATHS) if unit % 2 == 0 else list(PATHS)[::-1]):
                for clock, taken in zip(CLOCKS, unit_seconds(trainers[name], test_count, unit * test_count)):
                    seconds[clock][name] += taken
            unit += 1
        for clock in CLOCKS:
            for name in PATHS:
                rates[clock][name].append(episodes / seconds[clock][name])
        print(f"repeat {index + 1}/{repeats}: " + ", ".join(
            f"{name} {rates['cpu'][name][-1]:.3f} episodes per CPU second ({rates['wall'][name][-1]:.3f} per wall "
            "second)" for name in PATHS), file=sys.stderr, flush=True)
    ratios = {clock: [lean / old for lean, old in zip(rates[clock]["lean"], rates[clock]["env.step"])]
              for clock in CLOCKS}

    env_rates = {name: [] for name in PATHS}
    for index in range(3):
        for name in (list(PATHS) if index % 2 == 0 else list(PATHS)[::-1]):
            env_rates[name].append(env_steps_per_s(PATHS[name], config.env_id, 300, config.horizon))

    trainer = trainers["lean"]
    products = update_products(config, *env_dimensions(trainer.envs[0]))
    floor = products_floor_seconds(products)
    update = update_seconds(trainer.agent, trainer, updates=5)
    flops = 2 * sum(m * k * n for m, k, n in products)
    bf16_agent = DDPG(config.with_overrides(precision="bf16"), *env_dimensions(trainer.envs[0]),
                      torch.Generator().manual_seed(0))
    bf16_update = update_seconds(bf16_agent, trainer, updates=1, rounds=1)  # emulated: seconds each

    # The whole loop's floor: every env step (training and its share of test episodes) at the
    # lean step's random-action rate, every update at the floor of its products.
    steps_per_episode = config.horizon * (1 + test_count / episodes)
    updates_per_episode = config.n_batches / config.episodes_per_cycle
    lean_env_rate = statistics.median(env_rates["lean"])
    floor_episode_seconds = steps_per_episode / lean_env_rate + updates_per_episode * floor
    lean_rate = statistics.median(rates["cpu"]["lean"])
    return {
        "lean_ratio": statistics.median(ratios["cpu"]),
        "lean_ratio_min": min(ratios["cpu"]),
        "lean_ratio_max": max(ratios["cpu"]),
        "lean_ratio_wall": statistics.median(ratios["wall"]),
        "lean_ratio_wall_min": min(ratios["wall"]),
        "lean_ratio_wall_max": max(ratios["wall"]),
        "ratios": ratios,
        "episodes_per_cpu_s": {name: statistics.median(values) for name, values in rates["cpu"].items()},
        "episodes_per_wall_s": {name: statistics.median(values) for name, values in rates["wall"].items()},
        "episodes_per_s_repeats": rates,
        "env_steps_per_s": {name: statistics.median(values) for name, values in env_rates.items()},
        "env_step_lean_ratio": statistics.median(env_rates["lean"]) / statistics.median(env_rates["env.step"]),
        "update_seconds": update,
        "update_gflops": flops / update / 1e9,
        "update_products": len(products),
        "update_products_floor_seconds": floor,
        "update_products_gflops": flops / floor / 1e9,
        "update_vs_products_floor": floor / update,
        "cached_256_matmul_gflops": cached_256_gflops(),
        "update_bf16_seconds": bf16_update,
        "update_bf16_vs_fp32": bf16_update / update,
        "whole_loop_floor_episodes_per_s": 1 / floor_episode_seconds,
        "whole_loop_vs_floor": lean_rate * floor_episode_seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, default=Path("config/study.yaml"),
                        help="training settings (a pipeline config's training: block)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cycles", type=int, default=2, help="training cycles per repeat and path")
    parser.add_argument("--out", type=Path, default=Path("bench/out/throughput.json"))
    args = parser.parse_args()
    if not 1 <= args.repeats <= 1000 or not 1 <= args.cycles <= 10_000:
        parser.error(f"--repeats {args.repeats} and --cycles {args.cycles} must be in 1..1000 and 1..10000")
    config = load_config(args.config)
    results = measure(config, args.repeats, args.cycles)
    print(f"{'measure':34s} {'value':>12s}")
    for name, value in results.items():
        if isinstance(value, float):
            print(f"{name:34s} {value:12.4f}")
        elif isinstance(value, dict):
            for key, item in value.items():
                if isinstance(item, float):
                    print(f"{name + ' ' + key:34s} {item:12.4f}")
    payload = {
        "config": str(args.config), "config_sha256": config.sha256(), "env_id": config.env_id,
        "repeats": args.repeats, "cycles_per_repeat": args.cycles,
        "cpu": cpu_model(), "cpu_bf16_flags": cpu_bf16_flags(), "cores": os.cpu_count(),
        "machine": platform.machine(), "python": sys.version.split()[0], "versions": versions(),
        "results": results,
    }
    write_json_atomic(args.out, payload)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
