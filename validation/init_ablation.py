"""Ablation of the learning benchmark: this trainer with PyTorch's default layer initialisation
instead of baselines' Xavier (Glorot-uniform weights, zero biases).

The PyTorch port of baselines' HER whose published curve the benchmark compares with keeps
torch.nn.Linear's default initialisation; baselines (TensorFlow) uses Xavier, as this
trainer does. Running the same training with the port's initialisation tells whether that
departure explains the gap between the curves. Run from the repository root:

    .venv/bin/python validation/init_ablation.py --config config/benchmark-push.yaml --seed 0 \
        --episodes 9600 --out validation/benchmark/init-ablation/seed0
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from bonus_her.agent import ddpg
from bonus_her.files.run_files import TrainOutputs
from bonus_her.study.cells import REFERENCE
from bonus_her.study.preset import read_study
from bonus_her.training import train


def pytorch_default_init_(module: torch.nn.Module, generator: torch.Generator) -> None:
    """torch.nn.Linear's own reset_parameters (Kaiming-uniform, a = sqrt(5), and uniform
    biases), drawn from a generator seeded like the trainer's."""
    torch.manual_seed(int(torch.randint(0, 2**31 - 1, (1,), generator=generator)))
    for layer in module.modules():
        if isinstance(layer, torch.nn.Linear):
            layer.reset_parameters()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, required=True, help="a benchmark preset, e.g. config/benchmark-push.yaml")
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--episodes", type=int, required=True)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    study = read_study(Path("."), [args.config])
    config = study.training.with_overrides(episodes=args.episodes)
    # DDPG initialises its networks with the xavier_init_ it imported; this run swaps it.
    ddpg.xavier_init_ = pytorch_default_init_
    outputs = TrainOutputs.in_directory(args.out)
    train.train_cell(REFERENCE, config, args.seed, outputs, checkpoint=args.out / ".checkpoint.ckpt")


if __name__ == "__main__":
    main()
