"""The CUDA path, checked against the CPU on one GPU node: one command, a few minutes.

Run: python bench/gpu_check.py [--episodes 400] [--out bench/out/gpu_check.json]

1. Same start: a CPU and a CUDA trainer of one cell and seed begin with the same weights
   (initialised on the CPU from the seed's generator, then moved).
2. Same update: both agents take the same replayed batches (HER-relabelled, bonus applied)
   for a few gradient steps; their weights must then agree within TOLERANCE (relative to
   the largest weight). They are not bit-identical: CUDA's matrix kernels sum in another order.
3. Speed and sanity: a short training of the same cell on each device (episodes/s), the
   CUDA model evaluated on fresh test episodes; every weight must stay finite.

A training on CUDA is deterministic on its own device (same GPU model, same seed, same
bytes) but is not the CPU's run: after thousands of updates the rounding differences
change the episodes. Prints a table and writes JSON; exits 1 if a check fails and 2 where
CUDA is not usable (only the CPU part then runs, and the JSON says why).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

from bonus_her import versions
from bonus_her.agent.device import torch_cuda
from bonus_her.common.atomic import write_json_atomic
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.training.evaluate import evaluate_policy
from bonus_her.training.train import Trainer

CELL = Cell.parse("50:-1:B")
SEED = 7
# fp32 on both devices (no TF32: torch leaves it off for matmuls by default): a few updates
# agree to about 1e-6 of the largest weight; the bound leaves room for Adam's divisions.
TOLERANCE = 1e-4
COMPARED_UPDATES = 5
TEST_EPISODES = 100


def config_for(device: str, episodes: int) -> TrainConfig:
    return TrainConfig(env_id="FetchSlide-v4", episodes=episodes, n_cycles=10, device=device)


def weights(trainer: Trainer) -> list[torch.Tensor]:
    agent = trainer.agent
    return [p.detach().cpu().clone() for net in (agent.actor, agent.critic) for p in net.parameters()]


def relative_difference(a: list[torch.Tensor], b: list[torch.Tensor]) -> float:
    scale = max(float(x.abs().max()) for x in a)
    return max(float((x - y).abs().max()) for x, y in zip(a, b)) / scale


def same_update(episodes: int) -> dict:
    """Steps 1 and 2: the same start and the same batches on both devices."""
    cpu, gpu = (Trainer(CELL, config_for(device, episodes), SEED) for device in ("cpu", "cuda"))
    start = relative_difference(weights(cpu), weights(gpu))
    cpu.run_cycle()  # fills the CPU trainer's buffers (and makes its own updates)
    gpu.agent.load_state_dict(cpu.agent.state_dict())
    rng = np.random.default_rng(SEED)
    for _ in range(COMPARED_UPDATES):
        batches = [buffer.sample(rng, cpu.config.batch_size, cpu.sampler) for buffer in cpu.buffers]
        cpu.agent.update(batches)
        gpu.agent.update(batches)
    after = relative_difference(weights(cpu), weights(gpu))
    return {"start_difference": start, "after_updates_difference": after, "updates": COMPARED_UPDATES,
            "tolerance": TOLERANCE, "passed": start == 0.0 and after <= TOLERANCE}


def short_training(device: str, episodes: int) -> tuple[Trainer, float]:
    trainer = Trainer(CELL, config_for(device, episodes), SEED)
    start = time.perf_counter()
    trainer.run(checkpoint_path=None, log=sys.stderr)
    return trainer, episodes / (time.perf_counter() - start)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=400, help="training episodes of each short training")
    parser.add_argument("--out", type=Path, default=Path("bench/out/gpu_check.json"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    cuda = torch_cuda()
    report: dict = {"versions": versions(), "cell": CELL.label, "seed": SEED, "episodes": args.episodes,
                    "cuda_available": cuda.usable, "cuda": cuda.describe()}
    _, report["cpu_episodes_per_s"] = short_training("cpu", args.episodes)
    rows = [("CPU training", f"{report['cpu_episodes_per_s']:.2f} episodes/s")]
    if not cuda.usable:
        rows.append(("CUDA", f"the CUDA checks did not run: {cuda.describe()}"))
        code = 2
    else:
        report["gpu_name"] = torch.cuda.get_device_name()
        report["same_update"] = same_update(args.episodes)
        trainer, report["gpu_episodes_per_s"] = short_training("cuda", args.episodes)
        finite = all(bool(torch.isfinite(w).all()) for w in weights(trainer))
        tested = evaluate_policy(trainer.agent, trainer.config.env_id, trainer.config.horizon, seed=1001,
                                 episodes=TEST_EPISODES)
        report["gpu_model_finite"] = finite
        report["gpu_test_success_rate"] = tested["test_success_rate"]
        same = report["same_update"]
        rows += [
            ("GPU", report["gpu_name"]),
            ("same start weights", f"relative difference {same['start_difference']:.1e} (must be 0)"),
            (f"after {COMPARED_UPDATES} identical updates", f"relative difference {same['after_updates_difference']:.1e} "
                                                         f"(tolerance {TOLERANCE:.0e})"),
            ("CUDA training", f"{report['gpu_episodes_per_s']:.2f} episodes/s, "
                              f"{report['gpu_episodes_per_s'] / report['cpu_episodes_per_s']:.2f}x the CPU"),
            ("CUDA model", f"weights finite: {finite}; test success {tested['test_success_rate']:.3f} "
                           f"on {TEST_EPISODES} episodes"),
        ]
        code = 0 if same["passed"] and finite else 1
    report["exit_code"] = code
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    write_json_atomic(args.out, report)
    return code


if __name__ == "__main__":
    sys.exit(main())
