"""The five claims of the paper's abstract, each a declared hypothesis test on this run's data.

The unit of replication is the training seed: each (cell, training seed) run contributes
one test success rate pooled over all its test episodes, one normalised area under its
learning curve and one time to reach the reference's success (bonus_her.analysis.stats). Test
seeds only measure one fixed policy, so they never count as replicates.

Each claim has two one-sided tests, each giving a p-value: one whose rejection supports
the claim (p_support) and one whose rejection contradicts it (p_contradict). The claim's
p-value is min(1, 2 min(p_support, p_contradict)), the five p-values are Holm-adjusted as
one family (claims whose test could not run do not count), and the verdict is

* **supported** / **contradicted**: adjusted p-value <= ALPHA, on the side of the smaller
  one-sided p-value;
* **inconclusive**: adjusted p-value > ALPHA;
* **inconclusive: needs N training seeds**: the test cannot run (or cannot reach ALPHA
  whatever the data) with this many training seeds per cell.

So in a study where no claim is true, the chance of any false supported or contradicted
verdict is at most ALPHA; bonus_her.analysis.simulate checks this on synthetic studies. The tests
are functions of numpy arrays with any leading axes (one study or thousands), so the
simulation runs this very code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from bonus_her.analysis import stats
from bonus_her.analysis.claim_data import ALPHA, ClaimTest, StudyArrays, study_arrays
from bonus_her.analysis.claim_tests import N_PERMUTATIONS, PLATEAU_MARGIN, run_tests
from bonus_her.common.errors import UserError
from bonus_her.study.cells import Cell

SUPPORTED = "supported"
CONTRADICTED = "contradicted"
INCONCLUSIVE = "inconclusive"
CLAIM_COLUMNS = (
    "claim", "statement", "test", "method", "estimate", "p_support", "p_contradict", "p_value", "p_adjusted",
    "n", "n_unit", "min_seeds", "verdict", "note",
)


@dataclass(frozen=True)
class Claim:
    number: int
    statement: str
    test: str
    method: str


CLAIMS = (
    Claim(
        1,
        "Sample efficiency grows with the adversity (negative bonus pressure) met in training.",
        "Spearman rank correlation between the nominal pressure -B(1-P/100) (0 for the reference) and "
        "the cell's mean area under its test-success curve, over the negative-bonus cells and the "
        "reference. H0: the areas of all (cell, seed) runs are exchangeable; p-value from permutations "
        "of the runs among the cells (pressure fixed by design). Supported: rho > 0.",
        "permutation test of Spearman's rho",
    ),
    Claim(
        2,
        "Some bonus rule reaches a higher performance in less time (fewer training episodes) than plain HER.",
        "Per non-reference cell, two one-sided Welch tests against the reference over training seeds: "
        "higher final test success, and fewer training episodes to reach half the reference's final "
        "success (a running mean that stays above it; censored runs count at the budget); a cell "
        "counts when both hold (intersection-union), cells Holm-corrected. Contradicted: every cell "
        "is worse or slower.",
        "Welch tests per cell, intersection-union, Holm over cells",
    ),
    Claim(
        3,
        "Negative bonuses make the results vary less from seed to seed.",
        "Seed-to-seed variance of test success on the arcsine scale asin(sqrt(p)) (where binomial noise "
        "is 1/(4n + 2) at any success rate, so the ceiling does not shrink it), pooled within the negative-"
        "bonus cells, against the reference's, each with its binomial evaluation variance subtracted; "
        "p-value from the chi-square laws of both sample variances at equal seed variance, the largest "
        "over leaving each run of these cells out in turn (intersection-union), so that one failed seed "
        "cannot decide it. Estimate: the difference of the seed standard deviations. Supported: < 0. "
        "Needs 5 seeds.",
        "variance-component test (chi-square), robust to one run",
    ),
    Claim(
        4,
        "Past some point, more pressure stops helping: each negative-bonus series peaks or levels off.",
        "Per negative-bonus series, for some cell k other than the most adverse one (lowest P): k beats "
        f"the reference, and the most adverse cell does not beat k by {PLATEAU_MARGIN:g} or more (Welch, "
        "non-superiority); Bonferroni over k, required in every series. Contradicted: in some series the "
        "most adverse cell beats all others and the reference.",
        "Welch tests, intersection-union over series",
    ),
    Claim(
        5,
        "Random positive bonuses make learning worse and slower.",
        "Per positive-bonus cell, one-sided Welch tests against the reference over training seeds: lower "
        "final test success and more episodes to reach half the reference's final success; required "
        "for every positive cell (intersection-union). Contradicted: some positive cell is better or "
        "faster (Bonferroni).",
        "Welch tests, intersection-union over cells",
    ),
)


def two_sided(p_support: np.ndarray, p_contradict: np.ndarray) -> np.ndarray:
    return np.minimum(1.0, 2 * np.minimum(p_support, p_contradict))


def verdict_codes(results: list[ClaimTest], alpha: float = ALPHA) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p-values, Holm-adjusted p-values, codes) with a last axis of one entry per claim;
    code +1 supported, -1 contradicted, 0 inconclusive (NaN p-value: the test did not run)."""
    p_support = np.stack([result.p_support for result in results], axis=-1)
    p_contradict = np.stack([result.p_contradict for result in results], axis=-1)
    p_values = two_sided(p_support, p_contradict)
    adjusted = stats.holm(p_values)
    significant = np.isfinite(adjusted) & (adjusted <= alpha)
    codes = np.where(significant, np.where(p_support <= p_contradict, 1, -1), 0)
    return p_values, adjusted, codes


def verdict_text(code: int, result: ClaimTest) -> str:
    if result.needs_seeds:
        return f"{INCONCLUSIVE}: needs {result.needs_seeds} training seeds"
    return {1: SUPPORTED, -1: CONTRADICTED, 0: INCONCLUSIVE}[int(code)]


def _realised_note(seeds: pd.DataFrame, data: StudyArrays) -> str:
    """Claim 1 with the pressure each run actually met. Descriptive only: how often a step
    meets its stage depends on the learning it would explain, so it is no design variable."""
    rows = data.index(lambda cell: cell.is_reference or cell.bonus < 0)
    realised = seeds.assign(cell=[Cell.parse(str(label)) for label in seeds["cell"]]).groupby("cell")[
        "realised_pressure"].mean()
    x = np.array([realised.get(data.cells[row], np.nan) for row in rows])
    if len(rows) < 3 or not np.all(np.isfinite(x)):
        return ""
    rho = float(stats.spearman(x, stats.seed_mean(data.auc[rows])))
    return f"realised pressure: rho = {rho:.3f} (descriptive)"


def _strongest_cell_note(result: ClaimTest) -> str:
    per_cell = np.asarray(result.details["per_cell"], float)
    if np.isnan(per_cell).all():
        return "no cell could be compared: no spread over seeds nor evaluation noise in success or speed"
    best = int(np.nanargmin(per_cell))
    return f"strongest cell {result.details['cells'][best].label} (both tests: p = {per_cell[best]:.3g})"


def _spread_note(result: ClaimTest) -> str:
    return (f"seed sd, arcsine scale: negative-bonus cells {float(result.details['sd_negative']):.4f}, "
            f"reference {float(result.details['sd_reference']):.4f}")


def _series_note(result: ClaimTest) -> str:
    return "p per series: " + "; ".join(
        f"{name} {p:.3g}" for name, p in zip(result.details["series"], np.asarray(result.details["per_series"])))


def _positive_cells_note(result: ClaimTest) -> str:
    below = int(np.sum(np.asarray(result.details["losses"]) < 0))
    return f"{below} of {len(result.details['cells'])} positive cells below the reference"


def _note(number: int, result: ClaimTest, seeds: pd.DataFrame, data: StudyArrays) -> str:
    if result.needs_seeds:
        return f"needs {result.needs_seeds} training seeds per cell; this run has {data.seeds_of(list(range(len(data.cells))))}"
    if result.missing:
        return f"needs {result.missing}"
    if number == 1:
        return _realised_note(seeds, data)
    return {2: _strongest_cell_note, 3: _spread_note, 4: _series_note, 5: _positive_cells_note}[number](result)


def check_claims(seeds: pd.DataFrame, curves: pd.DataFrame, seed: int = 0,
                 n_permutations: int = N_PERMUTATIONS) -> pd.DataFrame:
    """One row per claim (1..5): its test, estimate, one-sided and two-sided p-values, the
    Holm-adjusted p-value, the data used and the verdict (see the module docstring). `seed`
    fixes claim 1's permutations, so the table is a function of the data and the seed."""
    if n_permutations < 1:
        raise UserError(f"n_permutations must be a positive number of permutations; got {n_permutations}")
    data = study_arrays(seeds, curves)
    results = run_tests(data, n_permutations, seed)
    p_values, adjusted, codes = verdict_codes(results)
    rows = []
    for index, (claim, result) in enumerate(zip(CLAIMS, results)):
        rows.append({
            "claim": claim.number, "statement": claim.statement, "test": claim.test, "method": claim.method,
            "estimate": float(result.estimate), "p_support": float(result.p_support),
            "p_contradict": float(result.p_contradict), "p_value": float(p_values[index]),
            "p_adjusted": float(adjusted[index]), "n": int(result.runs), "n_unit": "training runs",
            "min_seeds": int(result.min_seeds), "verdict": verdict_text(codes[index], result),
            "note": _note(claim.number, result, seeds, data),
        })
    return pd.DataFrame(rows, columns=list(CLAIM_COLUMNS))
