"""Error rates and power of the claim tests, and coverage of the intervals, by simulation.

Run: python bench/calibration.py [--scale 1.0] [--permutations 999] [--out bench/out/calibration.json]

Synthetic studies of the study preset's cells with 16 training seeds (the seeds of its
design's second look; bonus_her.planning.simulate), under every scenario of its generator
family, go through the package's own claim tests (bonus_her.analysis.claims). The quick
preset (2 seeds) and the paper's grid (1 seed) are not simulated: a sign-flip p-value over
n units is at least 2^-n, so no claim can be decided below 8 seeds there (claim 3, whose
units are pairs of seeds, below 16). The sequential design of the study preset has its own bench
(bench/design.py). Prints four tables (markdown, as
pasted into docs/STATISTICS.md), each rate with its 95% Wilson interval over the
replications, and writes them as JSON:

1. false verdicts under no effect: the rate of supported + contradicted per claim, and of
   any false verdict in a study (the family-wise rate Holm controls), nominal 0.05;
2. power: the rate of supported for each claim in a scenario where it alone is true, at the
   paper's effect size and at two larger ones, with independent seeds and with a seed
   effect shared by the cells of a training seed;
3. the paper's table as the truth: every cell as far from the reference as the paper found;
4. coverage of the 95% t interval, of the prediction interval for one new seed and of the
   order-statistic interval for the median seed, by seed count.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from bonus_her import versions
from bonus_her.analysis import claim_data, stats
from bonus_her.planning import simulate
from bonus_her.common.atomic import write_json_atomic

NULL_REPLICATIONS = 10_000
POWER_REPLICATIONS = 4_000
SHAPE = simulate.with_seeds(simulate.SHAPES["study"], 16)
COVERAGE_REPLICATIONS = 20_000
COVERAGE_SEEDS = (2, 3, 5, 6, 13)
SHARED = next(scenario for scenario in simulate.NULL_SCENARIOS if scenario.shared)  # the shared seed effect
SEED = 20261214


def false_verdicts(scale: float, permutations: int) -> list[dict]:
    rows = []
    for scenario in simulate.NULL_SCENARIOS:
        rates = simulate.calibrate(SHAPE, scenario, round(scale * NULL_REPLICATIONS), SEED, permutations)
        rows.append(rates.as_dict())
        print(f"  {scenario.name}: done", file=sys.stderr, flush=True)
    return rows


def _power_row(scenario: simulate.Scenario, claim: int, size: float, generator: str, replications: int,
               permutations: int) -> dict:
    rates = simulate.calibrate(SHAPE, scenario, replications, SEED + claim, permutations)
    return {"claim": claim, "size": size, "generator": generator, "supported": int(rates.supported[claim - 1]),
            "contradicted": int(rates.contradicted[claim - 1]),
            "power": float(rates.supported[claim - 1] / rates.replications), "replications": rates.replications}


def power(scale: float, permutations: int) -> list[dict]:
    replications = round(scale * POWER_REPLICATIONS)
    rows = []
    for claim in range(1, claim_data.CLAIM_COUNT + 1):
        for size in simulate.EFFECT_SIZES:
            rows.append(_power_row(simulate.effect_scenario(claim, size), claim, size, "independent", replications,
                                   permutations))
        rows.append(_power_row(simulate.effect_scenario(claim, simulate.PAPER_SIZE, SHARED), claim,
                               simulate.PAPER_SIZE, "shared seed effect", replications, permutations))
        print(f"  claim {claim}: done", file=sys.stderr, flush=True)
    return rows


def paper_table(scale: float, permutations: int) -> list[dict]:
    rows = []
    for generator, base in (("independent", simulate.NULL_SCENARIOS[0]), ("shared seed effect", SHARED)):
        rates = simulate.calibrate(SHAPE, simulate.paper_scenario(base), round(scale * POWER_REPLICATIONS), SEED,
                                   permutations)
        rows.append({**rates.as_dict(), "generator": generator})
    return rows


def coverage(scale: float) -> list[dict]:
    rng = np.random.default_rng(SEED)
    rows = []
    for scenario in simulate.NULL_SCENARIOS:
        for seeds in COVERAGE_SEEDS:
            shape = simulate.with_seeds(SHAPE, seeds)
            found = simulate.interval_coverage(shape, scenario, round(scale * COVERAGE_REPLICATIONS), rng)
            rows.append({"scenario": scenario.name, "seeds": seeds, "t_interval": found.t_interval,
                         "prediction": found.prediction, "median": found.median})
    return rows


def _rate(count: int, total: int, interval: bool = False) -> str:
    if not interval:
        return f"{count / total:.3f}"
    low, high = stats.wilson_interval(np.array(count), np.array(total))
    return f"{count / total:.3f} ({float(low):.3f}-{float(high):.3f})"


def _coverage_cell(value: float, replications: int) -> str:
    if not np.isfinite(value):
        return "-"
    return _rate(round(value * replications), replications, interval=True)


def print_tables(result: dict) -> None:
    print("\n### False verdicts with no true claim (nominal 0.05; 16 training seeds)\n")
    print("| scenario | R | claim 1 | claim 2 | claim 3 | claim 4 | claim 5 | any claim (95% interval) |")
    print("|---|---|---|---|---|---|---|---|")
    for row in result["false_verdicts"]:
        total = row["replications"]
        cells = ["not run" if row["not_run"][i] == total else _rate(row["false"][i], total)
                 for i in range(claim_data.CLAIM_COUNT)]
        print(f"| {row['scenario']} | {total} | " + " | ".join(cells)
              + f" | {_rate(row['any_false'], total, interval=True)} |")
    print(f"\n### Power: rate of 'supported' when only that claim is true (95% interval; "
          f"size {simulate.PAPER_SIZE:g} is the paper's)\n")
    print("| claim | seeds | " + " | ".join(f"size {size:g}" for size in simulate.EFFECT_SIZES) + " |")
    print("|---|---|" + "---|" * len(simulate.EFFECT_SIZES))
    for claim in range(1, claim_data.CLAIM_COUNT + 1):
        for generator in ("independent", "shared seed effect"):
            chosen = {row["size"]: row for row in result["power"]
                      if row["claim"] == claim and row["generator"] == generator}
            cells = [_rate(row["supported"], row["replications"], True) if (row := chosen.get(size)) else ""
                     for size in simulate.EFFECT_SIZES]
            print(f"| {claim} | {generator} | " + " | ".join(cells) + " |")
    print("\n### The paper's table as the truth: rate of 'supported' per claim (claim 3 is false there)\n")
    print("| seeds | R | claim 1 | claim 2 | claim 3 | claim 4 | claim 5 |")
    print("|---|---|---|---|---|---|---|")
    for row in result["paper_table"]:
        total = row["replications"]
        cells = [_rate(row["supported"][i], total, interval=True) for i in range(claim_data.CLAIM_COUNT)]
        print(f"| {row['generator']} | {total} | " + " | ".join(cells) + " |")
    replications = round(result["scale"] * COVERAGE_REPLICATIONS)
    print(f"\n### Coverage of the 95% intervals (study shape, R = {replications} per row)\n")
    print("| scenario | seeds | t interval of the mean | prediction interval, one new seed | "
          "order statistics, the median seed |")
    print("|---|---|---|---|---|")
    for row in result["coverage"]:
        print(f"| {row['scenario']} | {row['seeds']} | {_coverage_cell(row['t_interval'], replications)} | "
              f"{_coverage_cell(row['prediction'], replications)} | {_coverage_cell(row['median'], replications)} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=float, default=1.0, help="multiply every replication count by this")
    parser.add_argument("--permutations", type=int, default=9999,
                        help="random sign patterns where there are more (of the 2^16 of 16 seeds)")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "out" / "calibration.json")
    args = parser.parse_args()
    start = time.perf_counter()
    result = {
        "alpha": claim_data.ALPHA, "permutations": args.permutations, "seed": SEED, "scale": args.scale,
        "replications": {"null": round(args.scale * NULL_REPLICATIONS),
                         "power": round(args.scale * POWER_REPLICATIONS),
                         "coverage": round(args.scale * COVERAGE_REPLICATIONS)},
        "paper_size": simulate.PAPER_SIZE,
        "false_verdicts": false_verdicts(args.scale, args.permutations),
        "power": power(args.scale, args.permutations),
        "paper_table": paper_table(args.scale, args.permutations),
        "coverage": coverage(args.scale),
        "versions": versions(),
    }
    result["seconds"] = round(time.perf_counter() - start, 1)
    print_tables(result)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out, result)
    print(f"\nwrote {args.out} ({result['seconds']} s)")


if __name__ == "__main__":
    main()
