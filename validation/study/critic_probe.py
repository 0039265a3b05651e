"""What the critics of a run's finished trainings say about their own targets.

Run: python validation/study/critic_probe.py [--run study-pilot] [--episodes 100] [--out validation/study/study-pilot-critic.json]

For every trained model under results/<run>/cells/ (`bonus-her restore <run>` puts an
archived run's back first), bonus_her.training.critic_probe rolls out fresh exploring
episodes of its cell, samples HER transitions as training does, and reports per kind of
transition (original goal, relabelled) the share of critic targets at the lower clip
-1/(1 - gamma), the share of unclipped ones above the upper clip, 0, the mean target and
critic value, and the mean |dQ/du| at the policy's action. Prints a markdown table for
docs/VALIDATION.md and writes the figures as JSON.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bonus_her import versions
from bonus_her.common.atomic import write_json_atomic
from bonus_her.study.layout import results_dir
from bonus_her.training.critic_probe import probe_model

KINDS = ("original goal", "relabelled")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", default="study-pilot")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    models = sorted((results_dir(args.run) / "cells").glob("*/seed*/model.safetensors"))
    if not models:
        print(f"error: no trained model under {results_dir(args.run) / 'cells'}", file=sys.stderr)
        return 1
    probes = [probe_model(path, episodes=args.episodes) for path in models]
    print("| cell | seed | " + " | ".join(f"{kind}: {name}" for kind in KINDS
                                         for name in ("reward", "at clip", "above 0", "Q", "abs dQ/du")) + " |")
    print("|---|---|" + "---|" * 5 * len(KINDS))
    for probe in probes:
        figures = [f"{probe[kind][name]:.3f}" for kind in KINDS
                   for name in ("reward", "at_clip", "above_zero", "q", "action_gradient")]
        print(f"| {probe['cell']} | {probe['seed']} | " + " | ".join(figures) + " |")
    out = args.out or Path(__file__).parent / f"{args.run}-critic.json"
    write_json_atomic(out, {"run": args.run, "episodes": args.episodes, "probes": probes, "versions": versions()})
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
