"""The study's sequential design by simulation: its false verdicts, its power look by look,
and its cost, at the spread the pilot measured and across a range of seed spreads.

Run: python bench/design.py --choose [--scale 0.1] [--out bench/out/design-choice.json]
     python bench/design.py [--scale 1.0] [--out bench/out/design.json]

Synthetic studies of the study preset's cells (bonus_her.analysis.simulate), run look by look
to the design's stopping rule by bonus_her.analysis.sequential (the code a real study runs;
bonus_her.analysis.design_calibration). `--choose` compares candidate designs (blocks of 8
to 20 seeds, 1 to 5 looks, levels spent evenly or rising) at the measured spread with the
paper's table as the truth, prints the expected and the largest cost of each in core-hours
(the pilot's measured cost of a training, 4 cells a seed) and the one chosen, and stops.
Without it, the design calibrated is config/study.yaml's.

Tables (markdown, as pasted into docs/STATISTICS.md), each rate over the replications:
1. false verdicts over all looks and claims under every null scenario of the family, under
   the pilot's measured spread with no effect, and at seed spreads 0.4 to 1.5 on the logit
   scale;
2. power: the share of studies that have supported claims 2, 4 and 5 by each look, with the
   paper's table as the truth, at the measured spread and across the spreads;
3. how many blocks a study trains before it stops, and its expected and largest cost.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from bonus_her import versions
from bonus_her.analysis import design_calibration, simulate
from bonus_her.common.atomic import write_json_atomic
from bonus_her.study.design import ALPHA, Design
from bonus_her.study.preset import read_study

REPO = Path(__file__).resolve().parents[1]
SEED = 20261223
NULL_REPLICATIONS = 2000
POWER_REPLICATIONS = 1000
SPREADS = (0.4, 0.7, 1.0, 1.5)
TARGET_CLAIMS = (2, 4, 5)
POWER_GOAL = 0.8  # the chance of deciding claims 2, 4 and 5 a chosen design must reach
# Expected costs this close count as equal (about two standard errors of a candidate's
# expected cost over 500 synthetic studies); the more powerful design is then chosen.
COST_TIE = 1.0


def _cost(design: Design, rates: design_calibration.DesignRates, cells: int, hours: float) -> tuple[float, float]:
    per_block = design.block_seeds * cells * hours
    return rates.expected_blocks * per_block, design.max_blocks * per_block


def candidates() -> list[Design]:
    designs = []
    for block in (8, 10, 12, 16, 20):
        for looks in (1, 2, 3, 4, 5):
            even = tuple([ALPHA / looks] * looks)
            rising = tuple(ALPHA * (k + 1) / sum(range(1, looks + 1)) for k in range(looks))
            for spending in {even, rising}:
                designs.append(Design(block_seeds=block, spending=spending, stop_claims=TARGET_CLAIMS))
    return designs


def choose(shape: simulate.Shape, measured: simulate.Scenario, replications: int, permutations: int,
           hours: float) -> list[dict]:
    """Every candidate at the measured spread with the paper's table as the truth; the one
    chosen has the lowest expected cost (within COST_TIE, the highest power) among those that
    decide claims 2, 4 and 5 with probability POWER_GOAL or more, or, if none does, the
    highest such probability."""
    rows = []
    truth = simulate.paper_scenario(measured)
    print("| block seeds | looks | spending | claims 2, 4, 5 all supported by the last look | expected "
          "core-hours | largest core-hours |\n|---|---|---|---|---|---|")
    for design in candidates():
        rates = design_calibration.calibrate_design(shape, design, truth, replications, SEED, permutations)
        expected, largest = _cost(design, rates, len(shape.cells), hours)
        everything = float(rates.all_supported_by_look[-1])
        rows.append({"block_seeds": design.block_seeds, "spending": list(design.spending), "power_all": everything,
                     "power": rates.supported_by_look[-1].tolist(), "expected_hours": expected,
                     "largest_hours": largest})
        print(f"| {design.block_seeds} | {design.max_blocks} | {', '.join(f'{a:.4f}' for a in design.spending)} | "
              f"{everything:.3f} | {expected:.0f} | {largest:.0f} |", flush=True)
    enough = [row for row in rows if row["power_all"] >= POWER_GOAL]
    if enough:
        cheapest = min(row["expected_hours"] for row in enough)
        best = max((row for row in enough if row["expected_hours"] <= cheapest + COST_TIE),
                   key=lambda row: row["power_all"])
    else:
        best = max(rows, key=lambda row: (row["power_all"], -row["expected_hours"]))
    best["chosen"] = True
    reason = (f"the lowest expected cost, within {COST_TIE:g} core-hour the highest power, with power "
              f"{POWER_GOAL:g} or more" if enough
              else f"no candidate reaches power {POWER_GOAL:g}: the highest power")
    print(f"\nchosen ({reason}): blocks of {best['block_seeds']}, levels {best['spending']}, power "
          f"{best['power_all']:.3f}, expected {best['expected_hours']:.0f} and largest {best['largest_hours']:.0f} "
          "core-hours")
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scale", type=float, default=1.0, help="multiply every replication count by this")
    parser.add_argument("--permutations", type=int, default=9999, help="random sign patterns beyond exact")
    parser.add_argument("--choose", action="store_true", help="compare candidate designs first")
    parser.add_argument("--spread", type=Path, default=REPO / "validation" / "study" / "study-pilot-spread.json",
                        help="the pilot's measured spread (validation/study/measure.py)")
    parser.add_argument("--out", type=Path, help="default bench/out/design.json (design-choice.json with --choose)")
    args = parser.parse_args()
    start = time.time()
    shape = simulate.SHAPES["study"]
    spread = json.loads(args.spread.read_text())
    measured = design_calibration.fitted_scenario(spread, shape)
    hours = spread["cost"]["train_cpu_hours"] + spread["cost"]["evaluate_cpu_hours"]
    print(f"Fitted to {args.spread}: {measured}; {hours:.3f} core-hours per training with its evaluations\n")
    nulls = round(args.scale * NULL_REPLICATIONS)
    powers = round(args.scale * POWER_REPLICATIONS)
    result = {"measured": {**measured.__dict__}, "training_core_hours": hours, "permutations": args.permutations}
    if args.choose:
        result["candidates"] = choose(shape, measured, powers, args.permutations, hours)
        return _write(args.out or Path("bench/out/design-choice.json"), result, start)
    design = read_study(REPO, [REPO / "config" / "study.yaml"]).design
    result["design"] = {"block_seeds": design.block_seeds, "spending": list(design.spending),
                        "stop_when_decided": list(design.stop_claims)}
    print(f"\n### False verdicts over all looks and claims (design: blocks of {design.block_seeds}, levels "
          f"{', '.join(f'{a:g}' for a in design.spending)}; R = {nulls} per row)\n")
    print("| scenario | claim 1 | claim 2 | claim 3 | claim 4 | claim 5 | any claim |\n|---|---|---|---|---|---|---|")
    scenarios = [*simulate.NULL_SCENARIOS, replace(measured, name=f"{measured.name}, no effect"),
                 *(replace(measured, name=f"seed spread {sd:g}, no effect", seed_sd=sd) for sd in SPREADS)]
    false_rows = []
    for scenario in scenarios:
        rates = design_calibration.calibrate_design(shape, design, scenario, nulls, SEED, args.permutations)
        false_rows.append(rates.as_dict())
        print(f"| {scenario.name} | " + " | ".join(f"{rate:.3f}" for rate in rates.false)
              + f" | {rates.any_false:.3f} |", flush=True)
    result["false_verdicts"] = false_rows
    print(f"\n### Power with the paper's table as the truth: supported by each look (R = {powers} per row)\n")
    looks = design.max_blocks
    print("| seed spread | look (seeds) | claim 2 | claim 4 | claim 5 | 2, 4 and 5 | stopped | expected blocks | "
          "expected core-hours |\n|---|---|---|---|---|---|---|---|---|")
    power_rows = []
    for label, base in ((f"measured ({measured.seed_sd:g})", measured),
                        *((f"{sd:g}", replace(measured, seed_sd=sd)) for sd in SPREADS)):
        rates = design_calibration.calibrate_design(shape, design, simulate.paper_scenario(base), powers, SEED,
                                                    args.permutations)
        expected, largest = _cost(design, rates, len(shape.cells), hours)
        power_rows.append({"spread": label, **rates.as_dict(), "expected_hours": expected, "largest_hours": largest})
        for look in range(looks):
            supported = rates.supported_by_look[look]
            print(f"| {label} | {look + 1} ({(look + 1) * design.block_seeds}) | "
                  + " | ".join(f"{supported[claim - 1]:.3f}" for claim in TARGET_CLAIMS)
                  + f" | {rates.all_supported_by_look[look]:.3f} | {rates.stopped_by_look[look]:.3f} | "
                  + (f"{rates.expected_blocks:.2f} | {expected:.0f} (largest {largest:.0f})" if look == looks - 1
                     else " | ") + " |", flush=True)
    result["power"] = power_rows
    return _write(args.out or Path("bench/out/design.json"), result, start)


def _write(out: Path, result: dict, start: float) -> int:
    result["seconds"] = time.time() - start
    result["versions"] = versions()
    write_json_atomic(out, result)
    print(f"\nwrote {out} ({result['seconds']:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
