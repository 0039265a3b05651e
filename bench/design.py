"""The study's sequential design by simulation: each claim's verdicts look by look, the false
verdicts under every null, and the cost, at the spread the pilot measured.

Run: python bench/design.py --choose [--scale 1] [--out bench/out/design-choice.json]
     python bench/design.py [--scale 1] [--out bench/out/design.json]

Synthetic studies of the study preset's cells (bonus_her.planning.simulate), drawn at the
pilot's measured spread (bonus_her.planning.design_calibration.fitted_scenario: the fitted
reference ends at the pilot's median final success) and run look by look to the design's
stopping rule by bonus_her.analysis.sequential (the code a real study runs), the speed's level
fixed by the first block as the pipeline fixes it. The truths:
- the paper's shifts: each cell's median final success as far (logit) from the reference's
  as in the paper's table, at the reference's speeds;
- the pilot's pattern: each cell's shift as the pilot measured it (the mean over its seeds of
  the cell's logit success minus the reference's);
- the pilot's pattern shrunk halfway to no effect;
- every null: the generator's family of nulls and the pilot's spread with no effect.

The rule (--choose), fixed before it ran. The candidates are blocks of 10, 12, 16, 20 or 24
training seeds (every block holds the 10 seeds trained before the rule ran), 1 to 4 looks,
the level 0.05 spent evenly or rising. A candidate qualifies when it decides claims 2, 4 and
5 (each supported or contradicted) by its last look with probability DECIDE_GOAL or more
under the pilot's pattern shrunk halfway. The chosen one has the lowest expected cost there
(within COST_TIE core-hours, the highest such probability) among the qualifying candidates
whose chance of any false verdict over all looks and claims is NULL_LIMIT or less under every
null, checked in that order until one passes. If none qualifies, the candidate with the
highest probability is chosen, and the output says so. Its verdicts under the paper's shifts
are reported beside it, whatever they are.

Without --choose, the design reported is config/study.yaml's (--only: under one truth alone;
"pilot, own spreads" is the pilot's pattern with its bonus cells' own, smaller, seed spread,
which the rule does not use). Both print, per truth and look,
each claim's supported / contradicted / inconclusive rates with the expected and the largest
core-hours (the pilot's measured cost of a training with its evaluations, 4 cells a seed), as
markdown tables, and write them as JSON.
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
from bonus_her.planning import design_calibration, simulate
from bonus_her.analysis.claim_data import CLAIM_COUNT
from bonus_her.common.atomic import write_json_atomic
from bonus_her.study.design import ALPHA, Design
from bonus_her.study.preset import read_study

REPO = Path(__file__).resolve().parents[1]
SEED = 20261225
CHOICE_REPLICATIONS = 200  # per candidate, under the pilot's pattern shrunk halfway
NULL_REPLICATIONS = 500  # per null, for the candidate being checked
REPORT_REPLICATIONS = 500  # per truth, for the design reported
BLOCKS = (10, 12, 16, 20, 24)
MAX_LOOKS = 4
TARGET_CLAIMS = (2, 4, 5)
DECIDE_GOAL = 0.9  # the chance of deciding claims 2, 4 and 5 a chosen design must reach
NULL_LIMIT = ALPHA  # the chance of any false verdict it may have under each null
# Expected costs this close count as equal (about two standard errors of a candidate's
# expected cost over CHOICE_REPLICATIONS synthetic studies); the more decisive design is then chosen.
COST_TIE = 2.0


def _cost(design: Design, rates: design_calibration.DesignRates, cells: int, hours: float) -> tuple[float, float]:
    per_block = design.block_seeds * cells * hours
    return rates.expected_blocks * per_block, design.max_blocks * per_block


def candidates() -> list[Design]:
    designs = []
    for block in BLOCKS:
        for looks in range(1, MAX_LOOKS + 1):
            even = tuple([ALPHA / looks] * looks)
            rising = tuple(ALPHA * (k + 1) / sum(range(1, looks + 1)) for k in range(looks))
            for spending in dict.fromkeys((even, rising)):
                designs.append(Design(block_seeds=block, spending=spending, stop_claims=TARGET_CLAIMS))
    return designs


def truths(measured: simulate.Scenario, spread: dict) -> dict[str, simulate.Scenario]:
    pattern = design_calibration.measured_pattern(spread)
    # The pilot's bonus cells, near the floor, varied far less than its reference (logit sd).
    own_spreads = replace(measured, seed_sd=design_calibration.pooled_cell_sd(spread), reference_sd=measured.seed_sd)
    return {
        "paper": simulate.paper_scenario(measured),
        "pilot": simulate.pattern_scenario(measured, "the pilot's pattern", pattern),
        "pilot, halfway": simulate.pattern_scenario(measured, "the pilot's pattern shrunk halfway", pattern, 0.5),
        "pilot, own spreads": simulate.pattern_scenario(
            own_spreads, "the pilot's pattern, its cells' own spreads", pattern),
    }


def nulls(measured: simulate.Scenario) -> list[simulate.Scenario]:
    return [*simulate.NULL_SCENARIOS, replace(measured, name=f"{measured.name}, no effect")]


def _describe(design: Design) -> str:
    return f"blocks of {design.block_seeds}, levels {', '.join(f'{a:.4f}' for a in design.spending)}"


def rate_rows(design: Design, rates: design_calibration.DesignRates, cells: int, hours: float) -> dict:
    expected, largest = _cost(design, rates, cells, hours)
    return {**rates.as_dict(), "expected_hours": expected, "largest_hours": largest}


def print_rates_header() -> None:
    claims = " | ".join(f"claim {claim} S / C / I" for claim in range(1, CLAIM_COUNT + 1))
    print(f"| truth | look (seeds) | {claims} | 2, 4, 5 decided | stopped | any false | expected (largest) "
          "core-hours |\n|---|---|" + "---|" * CLAIM_COUNT + "---|---|---|---|")


def print_rates(design: Design, row: dict, false_counts: bool) -> None:
    """One row per look: each claim's share supported, contradicted and still inconclusive by then."""
    for look in range(design.max_blocks):
        supported, contradicted = (np.asarray(row[key])[look] for key in ("supported_by_look", "contradicted_by_look"))
        claims = " | ".join(f"{s:.3f} / {c:.3f} / {1 - s - c:.3f}" for s, c in zip(supported, contradicted))
        last = look == design.max_blocks - 1
        print(f"| {row['scenario']} | {look + 1} ({(look + 1) * design.block_seeds}) | {claims} | "
              f"{row['all_decided_by_look'][look]:.3f} | {row['stopped_by_look'][look]:.3f} | "
              + (f"{row['any_false']:.3f}" if false_counts and last else "") + " | "
              + (f"{row['expected_hours']:.0f} ({row['largest_hours']:.0f})" if last else "") + " |", flush=True)


def report(shape: simulate.Shape, design: Design, scenarios: list[simulate.Scenario], replications: int,
           permutations: int, hours: float, false_counts: bool) -> list[dict]:
    rows = []
    for scenario in scenarios:
        rates = design_calibration.calibrate_design(shape, design, scenario, replications, SEED, permutations)
        rows.append(rate_rows(design, rates, len(shape.cells), hours))
        print_rates(design, rows[-1], false_counts)
    return rows


def passes_nulls(shape: simulate.Shape, design: Design, scenarios: list[simulate.Scenario], replications: int,
                 permutations: int, hours: float) -> tuple[bool, list[dict]]:
    """Whether the design's chance of any false verdict is NULL_LIMIT or less under each null
    (stopping at the first that exceeds it), and the nulls' rows."""
    rows = []
    for scenario in scenarios:
        rates = design_calibration.calibrate_design(shape, design, scenario, replications, SEED, permutations)
        rows.append(rate_rows(design, rates, len(shape.cells), hours))
        print_rates(design, rows[-1], True)
        if rates.any_false > NULL_LIMIT:
            return False, rows
    return True, rows


def choose(shape: simulate.Shape, halfway: simulate.Scenario, null_scenarios: list[simulate.Scenario],
           replications: int, null_replications: int, permutations: int, hours: float) -> dict:
    """The rule of the module docstring: every candidate under the pilot's pattern shrunk
    halfway, then the nulls of the qualifying ones in order of cost until one passes."""
    print("| block seeds | looks | spending | claims 2, 4, 5 decided by the last look | expected core-hours | "
          "largest core-hours |\n|---|---|---|---|---|---|")
    rows = []
    for design in candidates():
        rates = design_calibration.calibrate_design(shape, design, halfway, replications, SEED, permutations)
        row = {"design": design, "decided": float(rates.all_decided_by_look[-1]),
               **rate_rows(design, rates, len(shape.cells), hours)}
        rows.append(row)
        print(f"| {design.block_seeds} | {design.max_blocks} | {', '.join(f'{a:.4f}' for a in design.spending)} | "
              f"{row['decided']:.3f} | {row['expected_hours']:.0f} | {row['largest_hours']:.0f} |", flush=True)
    remaining = [row for row in rows if row["decided"] >= DECIDE_GOAL]
    qualified = bool(remaining)
    if not qualified:
        remaining = [max(rows, key=lambda row: (row["decided"], -row["expected_hours"]))]
    print(f"\n{len(remaining)} candidates {'qualify' if qualified else 'qualify: none; the most decisive one'}; "
          "nulls of each in order of expected cost until one passes:\n")
    print_rates_header()
    chosen, null_rows = None, []
    while remaining and chosen is None:
        cheapest = min(row["expected_hours"] for row in remaining)
        row = max((row for row in remaining if row["expected_hours"] <= cheapest + COST_TIE),
                  key=lambda row: row["decided"])
        remaining.remove(row)
        print(f"| **{_describe(row['design'])}** |" + " |" * (CLAIM_COUNT + 6))
        passed, null_rows = passes_nulls(shape, row["design"], null_scenarios, null_replications, permutations, hours)
        if passed:
            chosen = row
    if chosen is None:
        print("\nno candidate passes every null: nothing is chosen")
        return {"candidates": _plain(rows), "chosen": None}
    design = chosen["design"]
    reason = (f"the lowest expected cost, within {COST_TIE:g} core-hours the most decisive, deciding claims 2, 4 "
              f"and 5 with probability {DECIDE_GOAL:g} or more" if qualified
              else f"no candidate decides claims 2, 4 and 5 with probability {DECIDE_GOAL:g}: the most decisive")
    print(f"\nchosen ({reason}, any false verdict {NULL_LIMIT:g} or less under every null): {_describe(design)}, "
          f"deciding claims 2, 4 and 5 with probability {chosen['decided']:.3f}, expected "
          f"{chosen['expected_hours']:.0f} and largest {chosen['largest_hours']:.0f} core-hours")
    return {"candidates": _plain(rows), "qualified": qualified, "reason": reason, "chosen": _plain([chosen])[0],
            "nulls": null_rows, "design": design}


def _plain(rows: list[dict]) -> list[dict]:
    return [{**{key: value for key, value in row.items() if key != "design"},
             "block_seeds": row["design"].block_seeds, "spending": list(row["design"].spending)} for row in rows]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scale", type=float, default=1.0, help="multiply every replication count by this")
    parser.add_argument("--permutations", type=int, default=9999, help="random sign patterns beyond exact")
    parser.add_argument("--choose", action="store_true", help="choose the design by the rule first")
    parser.add_argument("--spread", type=Path, default=REPO / "validation" / "study" / "study-pilot-spread.json",
                        help="the pilot's measured spread (validation/study/measure.py)")
    parser.add_argument("--out", type=Path, help="default bench/out/design.json (design-choice.json with --choose)")
    parser.add_argument("--only", help="report config/study.yaml's design under this one truth alone "
                                       "(paper; pilot; pilot, halfway; pilot, own spreads)")
    args = parser.parse_args()
    if not (np.isfinite(args.scale) and args.scale > 0) or args.permutations < 1:
        parser.error(f"--scale must be a positive number and --permutations 1 or more; got {args.scale}, "
                     f"{args.permutations}")
    start = time.time()
    shape = simulate.SHAPES["study"]
    spread = json.loads(args.spread.read_text())
    measured = design_calibration.fitted_scenario(spread, shape)
    hours = spread["cost"]["train_cpu_hours"] + spread["cost"]["evaluate_cpu_hours"]
    shown = args.spread.resolve().relative_to(REPO) if args.spread.resolve().is_relative_to(REPO) else args.spread
    print(f"Fitted to {shown}: {measured}; {hours:.3f} core-hours per training with its evaluations\n")
    scaled = {name: max(1, round(args.scale * count)) for name, count in
              (("choice", CHOICE_REPLICATIONS), ("null", NULL_REPLICATIONS), ("report", REPORT_REPLICATIONS))}
    truth = truths(measured, spread)
    result = {"measured": {**measured.__dict__}, "training_core_hours": hours, "permutations": args.permutations,
              "replications": scaled, "truths": {name: {**scenario.__dict__} for name, scenario in truth.items()}}
    null_scenarios = nulls(measured)
    if args.only is not None:
        if args.only not in truth or args.choose:
            parser.error(f"--only {args.only!r} is not allowed: one of {', '.join(truth)}, without --choose")
        truth = {args.only: truth[args.only]}
    if args.choose:
        print(f"### Candidates under the pilot's pattern shrunk halfway (R = {scaled['choice']} each)\n")
        choice = choose(shape, truth["pilot, halfway"], null_scenarios, scaled["choice"], scaled["null"],
                        args.permutations, hours)
        design = choice.pop("design", None)
        result.update(choice)
        if design is None:
            return _write(args.out or REPO / "bench" / "out" / "design-choice.json", result, start)
        out = args.out or REPO / "bench" / "out" / "design-choice.json"
    elif args.only is not None:
        design = read_study(REPO, [REPO / "config" / "study.yaml"]).design
        out = args.out or REPO / "bench" / "out" / "design-truth.json"
    else:
        design = read_study(REPO, [REPO / "config" / "study.yaml"]).design
        out = args.out or REPO / "bench" / "out" / "design.json"
        print(f"### Every null (R = {scaled['null']} each): config/study.yaml's design, {_describe(design)}\n")
        print_rates_header()
        result["nulls"] = report(shape, design, null_scenarios, scaled["null"], args.permutations, hours, True)
    result["design"] = {"block_seeds": design.block_seeds, "spending": list(design.spending),
                        "stop_when_decided": list(design.stop_claims)}
    print(f"\n### The truths (R = {scaled['report']} each): {_describe(design)}\n")
    print_rates_header()
    result["truth_rates"] = report(shape, design, list(truth.values()), scaled["report"], args.permutations, hours,
                                   False)
    return _write(out, result, start)


def _write(out: Path, result: dict, start: float) -> int:
    result["seconds"] = time.time() - start
    result["versions"] = versions()
    write_json_atomic(out, result)
    print(f"\nwrote {out.resolve().relative_to(REPO) if out.resolve().is_relative_to(REPO) else out} "
          f"({result['seconds']:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
