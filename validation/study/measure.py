"""The spread of a study's real trainings: the figures its sequential design is sized from.

Run: python validation/study/measure.py [--run study-pilot] [--out validation/study/study-pilot-spread.json]

Reads the run records of every finished training of the run under results/<run>/cells/
(written once a training is evaluated; `bonus-her restore <run>` puts an archived run's
trainings back first), so that a run still training is measured on what it has, and builds
its per-seed table, evaluations and curves as the pipeline's aggregate does. It prints, as
markdown tables for docs/VALIDATION.md:
each cell's seed-to-seed spread per quantity a claim tests, the correlation of the cells of
one training seed (with its lower confidence bound, which the design's fit takes), the
spread between test seeds beyond binomial, each cell's effect-to-noise ratio against the
reference, and the same ratio at earlier points of the learning curves (what a smaller
budget would have measured). Writes them as JSON (bonus_her.planning.spread).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from bonus_her import versions
from bonus_her.planning import spread
from bonus_her.analysis.aggregate import Runs, per_run_tables
from bonus_her.common.atomic import write_json_atomic
from bonus_her.study.layout import results_dir


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", default="study-pilot")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    results = results_dir(args.run)
    records = sorted((results / "cells").glob("*/seed*/run.json"))
    if not records:
        print(f"error: no finished training under {results / 'cells'}", file=sys.stderr)
        return 1
    curves, evaluations, seeds = per_run_tables(Runs.read(records))

    spreads = spread.seed_spreads(seeds)
    counts = ", ".join(f"{cell} {count}" for cell, count in seeds.groupby("cell", sort=False).size().items())
    print(f"## {args.run}: {len(seeds)} trainings (training seeds per cell: {counts})\n")
    print("| cell | quantity | seeds | mean | sd over seeds |\n|---|---|---|---|---|")
    for row in spreads.itertuples():
        print(f"| {row.cell} | {row.quantity} | {row.seeds} | {row.mean:.3f} | {row.sd:.3f} |")
    pooled = {quantity: spread.pooled_sd(seeds, quantity) for quantity in spread.QUANTITIES}
    correlations = {quantity: spread.cell_correlations(seeds, quantity) for quantity in spread.QUANTITIES}
    mean_correlations = {quantity: spread.mean_correlation(table) for quantity, table in correlations.items()}
    shared_seeds = {quantity: spread.fewest_shared_seeds(seeds, quantity) for quantity in spread.QUANTITIES}
    lower_bounds = {quantity: spread.correlation_lower_bound(mean_correlations[quantity], shared_seeds[quantity])
                    for quantity in spread.QUANTITIES}
    print("\n| quantity | pooled sd over seeds | mean correlation of a seed's cells | fewest seeds two cells share "
          "| its one-sided 95% lower bound |\n|---|---|---|---|---|")
    for quantity in spread.QUANTITIES:
        print(f"| {quantity} | {pooled[quantity]:.3f} | {mean_correlations[quantity]:.3f} | {shared_seeds[quantity]} "
              f"| {lower_bounds[quantity]:.3f} |")
    dispersion = spread.test_seed_overdispersion(evaluations)
    print(f"\nTest seeds: chi-square {dispersion['chi_square']:.1f} on {dispersion['df']:.0f} df, dispersion "
          f"{dispersion['dispersion']:.2f} (1 = binomial), a test seed's logit sd {dispersion['logit_sd']:.3f}")
    effects = spread.effect_to_noise(seeds)
    print("\n| cell | quantity | mean of cell - reference | sd over seeds | ratio |\n|---|---|---|---|---|")
    for row in effects.itertuples():
        print(f"| {row.cell} | {row.quantity} | {row.mean:+.3f} | {row.sd:.3f} | {row.ratio:+.2f} |")
    points = spread.curve_effects(curves)
    ratio_columns = [column for column in points.columns if column.startswith("ratio ")]
    every = max(1, len(points) // 10)
    print("\n| episodes | reference success | reference logit sd | " + " | ".join(ratio_columns) + " |")
    print("|---" * (3 + len(ratio_columns)) + "|")
    for values in points.iloc[every - 1::every].to_dict("records"):
        print(f"| {values['episodes']} | {values['reference_success']:.3f} | {values['reference_logit_sd']:.3f} | "
              + " | ".join(f"{values[column]:+.2f}" for column in ratio_columns) + " |")
    budget = float(curves["episodes"].max())
    reference = seeds[seeds["cell"] == "100:0:REF"]
    log_time_fraction = float(np.mean(np.log(reference["episodes_to_50"])) / np.log(budget))
    cost = spread.training_cost(results)
    print(f"\nReference: mean log time to 50% = {log_time_fraction:.3f} of log(budget {budget:.0f})")
    if cost:
        print(f"Cost per training (CPU time from the jobs' benchmark files, over the {cost['trainings']} trainings "
              f"run in one job; {cost['resumed_trainings_left_out']} resumed ones left out): training "
              f"{cost['train_cpu_hours']:.3f} core-hours (wall {cost['train_wall_hours']:.3f} h), its evaluations "
              f"{cost['evaluate_cpu_hours']:.3f}")
    out = args.out or Path("validation/study") / f"{args.run}-spread.json"
    write_json_atomic(out, {
        "run": args.run, "seeds": int(seeds["train_seed"].nunique()),
        "trainings": seeds[["cell", "train_seed"]].to_dict("records"), "spreads": spreads.to_dict("records"),
        "pooled_sd": pooled, "mean_correlation": mean_correlations,
        "fewest_shared_seeds": shared_seeds, "correlation_lower_bound": lower_bounds,
        "correlations": {quantity: table.to_dict() for quantity, table in correlations.items()},
        "test_seeds": dispersion, "effect_to_noise": effects.to_dict("records"),
        "curve_effects": points.to_dict("records"), "budget": budget,
        "reference_log_time_fraction": log_time_fraction, "cost": cost, "versions": versions(),
    })
    print(f"\nwritten: {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
