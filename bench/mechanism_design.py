"""Sizing config/mechanism.yaml's study: the power of its interaction tests by simulation, at
the spread the pilot measured, for a range of training seeds; and its cost.

Run: python bench/mechanism_design.py [--replications 2000] [--out bench/out/mechanism-design.json]

bench/design.py sizes the confirmatory study's claims 1-5 on its four cells; it has no clip
factor and no contrast of contrasts, so it cannot size this study. Here each hypothesis is a
contrast per training seed of final success on the logit scale: of four runs, (a - b) - (c -
d), for the cell x clip and the scale x clip interactions, or of two, a - b, for the scale's
effect without the clip; tested by a two-sided sign-flip test over the training seeds
(bonus_her.analysis.stats.sign_flip_greater, both ways) with Holm's adjustment over the
family. A run's logit success is drawn as its arm's mean plus normal noise of the pilot's
seed spread (the reference's, 1.38 on the logit scale, for every run, as the confirmatory
design takes it), independent between runs: the pilot's seeds showed no shared seed effect
(the one-sided 95% lower bound of the mean correlation, floored at 0). One contrast of four
such runs then has sd 2 x 1.38, one of two sqrt(2) x 1.38. Power is given at the family's smallest Holm level (alpha /
family, the first test) and at alpha (the last), which bracket every test's.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from bonus_her import versions
from bonus_her.analysis.mechanism import two_sided_sign_flip
from bonus_her.common.atomic import write_json_atomic

REPO = Path(__file__).resolve().parents[1]
SEED = 20261225
ALPHA = 0.05
FAMILY = 7  # five cell x clip interactions, the scale x clip one, and the scale's effect without the clip
SEEDS = (8, 12, 16, 20, 24)
# Interactions on the logit scale: 1, a medium one, and the single noclip diagnostic's
# logit(0.48) - logit(0.092) = 2.2 (the reference taken as unchanged by the clip).
EFFECTS = (1.0, 1.5, 2.2)
TRAININGS_PER_SEED = 14  # 6 cells x 2 clip settings, and the scale control x 2


def power(effect: float, runs: int, seeds: int, sd: float, replications: int, n_flips: int,
          rng: np.random.Generator, levels: tuple[float, ...]) -> list[float]:
    """The share of synthetic studies whose test of one contrast of `runs` runs (4 or 2), of
    true size `effect`, gives p <= each level."""
    noise = rng.normal(0.0, sd, (replications, runs, seeds))
    signs = np.array([1.0, -1.0, -1.0, 1.0][:runs])
    contrast = effect + np.einsum("r,nrs->ns", signs, noise)
    p = two_sided_sign_flip(contrast, n_flips, int(rng.integers(2**31)))
    return [float(np.mean(p <= level)) for level in levels]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--replications", type=int, default=2000)
    parser.add_argument("--permutations", type=int, default=9999, help="random sign patterns beyond exact")
    parser.add_argument("--spread", type=Path, default=REPO / "validation" / "study" / "study-pilot-spread.json")
    parser.add_argument("--out", type=Path, default=Path("bench/out/mechanism-design.json"))
    args = parser.parse_args()
    start = time.time()
    spread = json.loads(args.spread.read_text())
    sd = next(row["sd"] for row in spread["spreads"]
              if row["cell"] == "100:0:REF" and row["quantity"] == "logit success")
    hours = spread["cost"]["train_cpu_hours"] + spread["cost"]["evaluate_cpu_hours"]
    levels = (ALPHA / FAMILY, ALPHA)
    print(f"Pilot's spread ({args.spread.name}): reference logit sd {sd:.4f}, one contrast of four runs sd "
          f"{2 * sd:.3f}; {hours:.3f} core-hours a training with its evaluations, {TRAININGS_PER_SEED} a seed; "
          f"R = {args.replications}\n")
    print("| training seeds | runs in the contrast | effect (logit) | power at alpha/7 (first Holm step) | power at "
          "alpha = 0.05 | core-hours |\n|---|---|---|---|---|---|")
    rng = np.random.default_rng(SEED)
    rows = []
    for seeds in SEEDS:
        cost = seeds * TRAININGS_PER_SEED * hours
        for runs in (4, 2):
            for effect in EFFECTS:
                first, last = power(effect, runs, seeds, sd, args.replications, args.permutations, rng, levels)
                rows.append({"seeds": seeds, "runs": runs, "effect": effect, "power_first_holm_step": first,
                             "power_at_alpha": last, "core_hours": cost})
                print(f"| {seeds} | {runs} | {effect:g} | {first:.3f} | {last:.3f} | {cost:.0f} |", flush=True)
    null_first, null_last = power(0.0, 4, 16, sd, args.replications, args.permutations, rng, levels)
    print(f"\nno interaction (4 runs), 16 seeds: rejected at alpha/7 {null_first:.4f}, at alpha {null_last:.4f}")
    result = {"reference_logit_sd": sd, "contrast_sd": 2 * sd, "training_core_hours": hours,
              "trainings_per_seed": TRAININGS_PER_SEED, "family": FAMILY, "alpha": ALPHA,
              "replications": args.replications, "permutations": args.permutations, "rows": rows,
              "null_16_seeds": {"at_first_holm_step": null_first, "at_alpha": null_last},
              "seconds": time.time() - start, "versions": versions()}
    write_json_atomic(args.out, result)
    print(f"\nwrote {args.out} ({result['seconds']:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
