"""Error rates and power of the claim tests, and coverage of the intervals, by simulation.

Run: python bench/calibration.py [--scale 1.0] [--permutations 999] [--out bench/out/calibration.json]

Synthetic studies at the shapes of the quick preset, of a 5-seed study and of the paper's
grid (bonus_her.analysis.simulate) go through the package's own claim tests (bonus_her.analysis.claims).
Prints three tables (markdown, as pasted into the README) and writes them as JSON:

1. false verdicts under no effect: the rate of supported + contradicted per claim, and of
   any false verdict in a study (the family-wise rate Holm controls), nominal 0.05;
2. power: the rate of supported for each claim in a scenario where it alone is true;
3. coverage of the 95% t interval over training seeds and of the prediction interval for
   one new seed, by seed count.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from bonus_her import versions
from bonus_her.analysis import claim_data, simulate
from bonus_her.common.atomic import write_json_atomic

REPLICATIONS = {"quick": 10_000, "study": 10_000, "paper": 5_000}
COVERAGE_REPLICATIONS = 20_000
COVERAGE_SEEDS = (2, 3, 5, 10)
SEED = 20261214


def _runs(shape: simulate.Shape, scenario: simulate.Scenario, permutations: int) -> list[bool]:
    """Which claim tests run at this shape (a property of the shape, so one study tells)."""
    rates = simulate.calibrate(shape, scenario, 1, SEED, permutations)
    return [not count for count in rates.not_run]


def false_verdicts(scale: float, permutations: int) -> list[dict]:
    rows = []
    for name, shape in simulate.SHAPES.items():
        for scenario in (*simulate.NULL_SCENARIOS, *simulate.STRESS_SCENARIOS):
            rates = simulate.calibrate(shape, scenario, round(scale * REPLICATIONS[name]), SEED, permutations)
            rows.append(rates.as_dict())
            print(f"  {name}, {scenario.name}: done", file=sys.stderr, flush=True)
    return rows


def power(scale: float, permutations: int) -> list[dict]:
    rows = []
    for name, shape in simulate.SHAPES.items():
        for claim in range(1, claim_data.CLAIM_COUNT + 1):
            for size in simulate.EFFECT_SIZES:
                scenario = simulate.effect_scenario(claim, size)
                row = {"shape": name, "claim": claim, "size": size}
                if not _runs(shape, scenario, permutations)[claim - 1]:
                    rows.append({**row, "power": None, "replications": 0})
                    continue
                rates = simulate.calibrate(shape, scenario, round(scale * REPLICATIONS[name]), SEED + claim, permutations)
                rows.append({**row, "power": float(rates.supported[claim - 1] / rates.replications),
                             "wrong_side": float(rates.contradicted[claim - 1] / rates.replications),
                             "replications": rates.replications})
            print(f"  {name}, claim {claim}: done", file=sys.stderr, flush=True)
    return rows


def coverage(scale: float) -> list[dict]:
    rng = np.random.default_rng(SEED)
    rows = []
    for scenario in (*simulate.NULL_SCENARIOS, *simulate.STRESS_SCENARIOS):
        for seeds in COVERAGE_SEEDS:
            shape = simulate.with_seeds(simulate.SHAPES["study"], seeds)
            t_cover, predicted = simulate.interval_coverage(shape, scenario, round(scale * COVERAGE_REPLICATIONS), rng)
            rows.append({"scenario": scenario.name, "seeds": seeds, "t_interval": t_cover, "prediction": predicted})
    return rows


def _rate(count: int, total: int) -> str:
    return f"{count / total:.3f}"


def print_tables(result: dict) -> None:
    print("\n### False verdicts with no true claim (nominal 0.05; supported + contradicted)\n")
    print("| shape | scenario | R | claim 1 | claim 2 | claim 3 | claim 4 | claim 5 | any claim |")
    print("|---|---|---|---|---|---|---|---|---|")
    for row in result["false_verdicts"]:
        total = row["replications"]
        cells = [
            "not run" if row["not_run"][i] == total else _rate(row["supported"][i] + row["contradicted"][i], total)
            for i in range(claim_data.CLAIM_COUNT)
        ]
        print(f"| {row['shape']} | {row['scenario']} | {total} | " + " | ".join(cells)
              + f" | {_rate(row['any_verdict'], total)} |")
    print("\n### Power: rate of 'supported' when only that claim is true\n")
    sizes = simulate.EFFECT_SIZES
    print("| shape | " + " | ".join(f"claim {c}, size {s:g}" for c in range(1, 6) for s in sizes) + " |")
    print("|---|" + "---|" * (claim_data.CLAIM_COUNT * len(sizes)))
    for name in simulate.SHAPES:
        cells = []
        for row in (r for r in result["power"] if r["shape"] == name):
            cells.append("not run" if row["power"] is None else f"{row['power']:.3f}")
        print(f"| {name} | " + " | ".join(cells) + " |")
    print("\n### Coverage of the 95% intervals (study shape, 5,000 test episodes per seed)\n")
    print("| scenario | seeds | t interval of the mean | prediction interval, one new seed |")
    print("|---|---|---|---|")
    for row in result["coverage"]:
        print(f"| {row['scenario']} | {row['seeds']} | {row['t_interval']:.3f} | {row['prediction']:.3f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=float, default=1.0, help="multiply every replication count by this")
    parser.add_argument("--permutations", type=int, default=999, help="permutations of claim 1's test")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "out" / "calibration.json")
    args = parser.parse_args()
    start = time.perf_counter()
    result = {
        "alpha": claim_data.ALPHA, "permutations": args.permutations, "seed": SEED,
        "replications": {name: round(args.scale * count) for name, count in REPLICATIONS.items()},
        "false_verdicts": false_verdicts(args.scale, args.permutations),
        "power": power(args.scale, args.permutations),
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
