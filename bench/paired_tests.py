"""The paired test of the claim tests: a sign-flip test against the paired t test it replaced.

Run: python bench/paired_tests.py [--replications 20000] [--out bench/out/paired_tests.json]

Synthetic studies of the study preset's cells (bonus_her.planning.simulate), under every null
scenario of the generator family and at the paper's effect size, give per training seed the
contrasts claims 2 and 5 test (the negative cells' mean minus the reference, the reference
minus the positive cell; in final success and in minus the log time to half the reference's
success). Each contrast goes through both one-sided tests:

* t: the paired t test over training seeds, its variance floored at the contrast's binomial
  evaluation variance (success) or at the epoch resolution's (h / t)^2 / 12 (log time), as the
  claim tests had it until this bench;
* sign flip: bonus_her.analysis.stats.sign_flip_greater, exact over all 2^n sign patterns.

Printed: the rejection rate as a multiple of the level at 0.05, 0.005 and 0.0025 (0.005 and
0.0025 are the levels a claim's one-sided test meets at the first Holm steps), the largest
multiple of each test over all null scenarios and contrasts, and the power of each at the
levels under the paper's effect. A last case is no scenario of the family: the reference fails
1 run in 4 (success 0.02) and otherwise beats the positive cell, whose mean it equals; the
contrast is then skewed, and no test of a mean over 13 seeds can hold its level there (a
mean's test cannot be distribution-free, Bahadur and Savage 1956): the bench says how far each
test is off.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats as scipy_stats
from scipy.special import expit, logit

from bonus_her import versions
from bonus_her.analysis import claim_tests, stats
from bonus_her.planning import simulate
from bonus_her.common.atomic import write_json_atomic

LEVELS = (0.05, 0.005, 0.0025)
SEED = 20261222


def paired_t_greater(d: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """One-sided paired t p-value for mean(d) > 0 over the last axis, variance floored."""
    n = d.shape[-1]
    variance = np.maximum(d.var(axis=-1, ddof=1), floor)
    return scipy_stats.t.sf(d.mean(axis=-1) / np.sqrt(variance / n), n - 1)


def _contrasts(data, shape: simulate.Shape) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Name -> (per-seed contrast, the t test's variance floor), both directions of each."""
    reference = data.reference()
    negatives = data.index(lambda cell: cell.bonus < 0)
    positives = data.index(lambda cell: cell.bonus > 0)
    variance = stats.evaluation_variance(data.successes, data.trials)
    log_floor = (shape.epoch_episodes / data.time) ** 2 / 12
    found = {}
    for name, weights in (("claim 2", claim_tests.difference(negatives, [reference])),
                          ("claim 5", claim_tests.difference([reference], positives))):
        for side, sign in (("support", 1.0), ("contradict", -1.0)):
            signed = {row: sign * weight for row, weight in weights.items()}
            squared = {row: weight**2 for row, weight in weights.items()}
            found[f"{name} success, {side}"] = (claim_tests._per_seed(data.success, signed),
                                                stats.seed_mean(claim_tests._per_seed(variance, squared)))
            found[f"{name} speed, {side}"] = (-claim_tests._per_seed(np.log(data.time), signed),
                                              stats.seed_mean(claim_tests._per_seed(log_floor, squared)))
    return found


def _rates(contrasts: dict, levels=LEVELS) -> dict[str, dict[str, list[float]]]:
    rows = {}
    for name, (d, floor) in contrasts.items():
        t = paired_t_greater(d, floor)
        flip = stats.sign_flip_greater(d, n_flips=9999)
        rows[name] = {"t": [float(np.mean(t <= a)) for a in levels], "sign flip": [float(np.mean(flip <= a)) for a in levels]}
    return rows


def skewed_failure_contrast(replications: int, seeds: int, rng: np.random.Generator) -> np.ndarray:
    """Reference minus positive cell per seed: the reference fails 1 run in 4 (0.02) and
    otherwise plateaus at expit(logit(0.7) + 0.4 z); the positive cell never fails and its
    logit is shifted so that the two means agree; 500 test episodes each."""
    z = rng.standard_normal(1_000_000)
    target = 0.25 * simulate.FAILED_SUCCESS + 0.75 * float(np.mean(expit(logit(0.7) + 0.4 * z)))
    low, high = -5.0, 5.0
    for _ in range(60):  # bisection for the positive cell's logit
        middle = (low + high) / 2
        low, high = (middle, high) if np.mean(expit(middle + 0.4 * z)) < target else (low, middle)
    size = (replications, seeds)
    reference = np.where(rng.random(size) < 0.25, simulate.FAILED_SUCCESS, expit(logit(0.7) + 0.4 * rng.standard_normal(size)))
    positive = expit(low + 0.4 * rng.standard_normal(size))
    return (rng.binomial(500, reference) - rng.binomial(500, positive)) / 500


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--replications", type=int, default=20_000)
    parser.add_argument("--out", type=Path, default=Path("bench/out/paired_tests.json"))
    args = parser.parse_args()
    start = time.time()
    shape = simulate.with_seeds(simulate.SHAPES["study"], 13)  # the shape docs/STATISTICS.md reports
    rng = np.random.default_rng(SEED)
    null_rows, worst = [], {"t": 0.0, "sign flip": 0.0}
    print(f"Rejection rate / level, {shape.seeds} training seeds, {args.replications} studies per scenario\n")
    print("| scenario | contrast | t at 0.05 / 0.005 / 0.0025 | sign flip at 0.05 / 0.005 / 0.0025 |")
    print("|---|---|---|---|")
    for scenario in simulate.NULL_SCENARIOS:
        rates = _rates(_contrasts(simulate.draw_studies(shape, scenario, args.replications, rng), shape))
        for name, row in rates.items():
            # A reference of its own spread reaches half its mean success later: speed is no null there.
            if scenario.reference_sd is not None and "speed" in name:
                continue
            multiples = {test: [rate / level for rate, level in zip(row[test], LEVELS)] for test in row}
            for test in worst:
                worst[test] = max(worst[test], *multiples[test])
            null_rows.append({"scenario": scenario.name, "contrast": name, **row})
            print(f"| {scenario.name} | {name} | " + " | ".join(
                " / ".join(f"{m:.2f}" for m in multiples[test]) for test in ("t", "sign flip")) + " |")
        print(f"  {scenario.name}: done", file=sys.stderr, flush=True)
    print(f"\nLargest multiple of the level over every null and contrast: t {worst['t']:.2f}, "
          f"sign flip {worst['sign flip']:.2f}\n")
    power_rows = []
    print("| effect (paper's size) | contrast | t: power at 0.05 / 0.005 / 0.0025 | sign flip |")
    print("|---|---|---|---|")
    for claim in (2, 5):
        data = simulate.draw_studies(shape, simulate.effect_scenario(claim, simulate.PAPER_SIZE), args.replications, rng)
        for name, row in _rates(_contrasts(data, shape)).items():
            if name.startswith(f"claim {claim}") and name.endswith("support"):
                power_rows.append({"claim": claim, "contrast": name, **row})
                print(f"| claim {claim} true | {name} | " + " | ".join(
                    " / ".join(f"{rate:.3f}" for rate in row[test]) for test in ("t", "sign flip")) + " |")
    skewed = skewed_failure_contrast(args.replications, shape.seeds, rng)
    zero_floor = np.zeros(skewed.shape[0])
    skew_rows = {}
    print("\nThe reference fails 1 run in 4, equal means (rate / level at 0.05 / 0.005 / 0.0025):")
    for side, d in (("reference better", skewed), ("positive cell better", -skewed)):
        t, flip = paired_t_greater(d, zero_floor), stats.sign_flip_greater(d, n_flips=9999)
        skew_rows[side] = {"t": [float(np.mean(t <= a)) for a in LEVELS],
                           "sign flip": [float(np.mean(flip <= a)) for a in LEVELS]}
        print(f"  {side}: t " + " / ".join(f"{np.mean(t <= a) / a:.2f}" for a in LEVELS)
              + "; sign flip " + " / ".join(f"{np.mean(flip <= a) / a:.2f}" for a in LEVELS))
    seconds = time.time() - start
    print(f"\n{seconds:.0f} s", file=sys.stderr)
    write_json_atomic(args.out, {"replications": args.replications, "seeds": shape.seeds, "levels": list(LEVELS),
                                 "nulls": null_rows, "worst_multiple": worst, "power": power_rows,
                                 "skewed_failures": skew_rows, "seconds": seconds, "versions": versions()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
