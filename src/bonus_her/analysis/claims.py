"""The five claims of the paper's abstract, each a declared hypothesis test on this run's data.

The unit of replication is the training seed: each (cell, training seed) run contributes
one test success rate pooled over all its test episodes, one normalised area under its
learning curve and one time to reach the reference's success (bonus_her.analysis.stats). Test
seeds only measure one fixed policy, so they never count as replicates. Each test reduces a
training seed (claim 3: a pair of training seeds) to one number and flips the signs of those
numbers (bonus_her.analysis.claim_tests).

Each claim has two one-sided tests, each giving a p-value: one whose rejection supports
the claim (p_support) and one whose rejection contradicts it (p_contradict). The claim's
p-value is min(1, 2 min(p_support, p_contradict)), the five p-values are Holm-adjusted as
one family (claims whose test could not run do not count), and the verdict is

* **supported** / **contradicted**: adjusted p-value <= ALPHA, on the side of the smaller
  one-sided p-value;
* **inconclusive**: adjusted p-value > ALPHA;
* **inconclusive: needs N training seeds**: the test cannot reach ALPHA whatever the data
  with this many training seeds per cell;
* **not tested**: the run did not train the cells the claim compares (the note says which).

So in a study where no claim is true, the chance of any false supported or contradicted
verdict is at most ALPHA; bonus_her.planning.simulate checks this on synthetic studies. The tests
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
from bonus_her.analysis.sequential import decide, run_looks, two_sided
from bonus_her.common.errors import UserError
from bonus_her.study.cells import Cell
from bonus_her.study.design import Design

SUPPORTED = "supported"
CONTRADICTED = "contradicted"
INCONCLUSIVE = "inconclusive"
NOT_TESTED = "not tested"
CLAIM_COLUMNS = (
    "claim", "statement", "test", "method", "estimate", "p_support", "p_contradict", "p_value", "p_adjusted",
    "look", "alpha", "n", "n_unit", "min_seeds", "verdict", "note",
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
        "the area under the test-success curve, over the negative-bonus cells and the reference, within "
        "each training seed; the seeds' correlations averaged. H0: each seed's correlation is symmetric "
        "about 0 (true when its cells' areas are exchangeable, or share a centre whatever their spreads); "
        "p-value from flipping the signs of the seeds' correlations. Supported: rho > 0.",
        "sign-flip test of the per-seed Spearman rho",
    ),
    Claim(
        2,
        "Random negative bonuses reach a higher performance in less time (fewer training episodes) than "
        "plain HER, on average over the negative-bonus cells.",
        "Per training seed, the mean over the negative-bonus cells minus the reference, in final test "
        "success and in the log of the training episodes to reach half the reference's final success (a "
        "running mean that stays above it; censored runs count at the budget); two one-sided sign-flip "
        "tests over training seeds, both required (intersection-union). Contradicted: worse or slower on "
        "average (Bonferroni over the two). Each cell alone is reported, unadjusted, as description.",
        "paired sign-flip tests over training seeds, intersection-union",
    ),
    Claim(
        3,
        "Negative bonuses make the results vary less from seed to seed.",
        "Spread of test success over training seeds on the arcsine scale asin(sqrt(p)), where binomial "
        "noise is 1/(4n + 2) at any success rate (so the ceiling does not shrink it, and with the same "
        "test episodes it adds the same spread to every cell). Training seeds in disjoint pairs (1st with "
        "2nd, 3rd with 4th, ...; an odd last seed left out): per pair and cell the gap |x1 - x2| between "
        "its two runs, which needs no centre estimated; for each negative-bonus cell, its gaps and the "
        "reference's ranked together (so that a failed run counts as one large gap however far it fell), "
        "per pair the reference's rank minus the cell's, a one-sided sign-flip test over pairs (exact when "
        "the two cells' runs spread alike on this scale, whatever their levels). Supported when the reference spreads more than every negative-bonus "
        "cell (intersection-union); contradicted when some negative-bonus cell spreads more (Bonferroni). "
        "Estimate: the difference of the seed standard deviations over every complete seed, evaluation "
        "variance taken out. Supported: < 0.",
        "sign-flip tests over pairs of seeds of rank differences of within-cell gaps, intersection-union",
    ),
    Claim(
        4,
        "Past some point, more pressure stops helping: the negative-bonus series peak or level off.",
        "Per training seed, averaged over the negative-bonus series with 2+ cells, the last step of "
        "pressure: the series' second most adverse cell k (next-lowest P) minus the reference, and k minus "
        "the most adverse cell (lowest P). Supported when k beats the reference and the most adverse cell "
        f"does not beat k by {PLATEAU_MARGIN:g} or more (non-superiority): two one-sided sign-flip tests "
        "over training seeds, both required. Contradicted, the complement: k does not beat the reference, "
        f"or the most adverse cell beats k by {PLATEAU_MARGIN:g} or more (Bonferroni over the two).",
        "paired sign-flip tests over training seeds, intersection-union",
    ),
    Claim(
        5,
        "Random positive bonuses make learning worse and slower.",
        "Per training seed, the reference minus the mean over the positive-bonus cells, in final test "
        "success and in the log of the training episodes to reach half the reference's final success; two "
        "one-sided sign-flip tests over training seeds, both required (intersection-union). Contradicted: "
        "the positive cells better or faster on average (Bonferroni over the two).",
        "paired sign-flip tests over training seeds, intersection-union",
    ),
)


def verdict_codes(results: list[ClaimTest], alpha: float = ALPHA) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p-values, Holm-adjusted p-values, codes) of the five tests (see decide)."""
    p_support = np.stack([result.p_support for result in results], axis=-1)
    p_contradict = np.stack([result.p_contradict for result in results], axis=-1)
    adjusted, codes = decide(p_support, p_contradict, alpha)
    return two_sided(p_support, p_contradict), adjusted, codes


def verdict_text(code: int, result: ClaimTest) -> str:
    if result.missing:
        return NOT_TESTED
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
    ratio = float(result.details["speed_ratio"])
    return (f"{ratio:.2f}x as fast to half the reference's success (geometric mean); strongest cell "
            f"{result.details['cells'][best].label} (alone, unadjusted: p = {per_cell[best]:.3g})")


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
        return f"not tested: needs {result.missing}"
    if number == 1:
        return _realised_note(seeds, data)
    return {2: _strongest_cell_note, 3: _spread_note, 4: _series_note, 5: _positive_cells_note}[number](result)


def _look_note(design: Design, look: int, decided: bool) -> str:
    if design.max_blocks == 1:
        return ""
    return (f"decided at look {look} of {design.max_blocks}" if decided
            else f"open after look {look} of {design.max_blocks}")


def check_claims(seeds: pd.DataFrame, seed: int = 0, n_permutations: int = N_PERMUTATIONS,
                 design: Design | None = None) -> pd.DataFrame:
    """One row per claim (1..5): its test, estimate, one-sided and two-sided p-values, the
    Holm-adjusted p-value, the data used and the verdict (see the module docstring), from
    the look that decided it or, while it is open, from the study's last look (a study
    without a design is one look: bonus_her.analysis.sequential). `seed` fixes the random
    sign patterns, so the table is a function of the data, the design and the seed."""
    if n_permutations < 1:
        raise UserError(f"n_permutations must be a positive number of permutations; got {n_permutations}")
    data = study_arrays(seeds)
    design = design or Design(block_seeds=data.success.shape[-1])
    looks = run_looks(data, design, n_permutations, seed)
    last = len(looks.results)
    rows = []
    for index, claim in enumerate(CLAIMS):
        decided = bool(looks.decided_at[index])
        look = int(looks.decided_at[index]) if decided else last
        result = looks.results[look - 1][index]
        look_data = looks.data[look - 1]
        note = "; ".join(part for part in (_note(claim.number, result, seeds, look_data),
                                           _look_note(design, look, decided)) if part)
        rows.append({
            "claim": claim.number, "statement": claim.statement, "test": claim.test, "method": claim.method,
            "estimate": float(result.estimate), "p_support": float(result.p_support),
            "p_contradict": float(result.p_contradict),
            "p_value": float(two_sided(result.p_support, result.p_contradict)),
            "p_adjusted": float(looks.adjusted[look - 1, index]), "look": look,
            "alpha": design.spending[look - 1], "n": int(result.runs), "n_unit": "training runs",
            "min_seeds": int(result.min_seeds), "verdict": verdict_text(looks.codes[index], result),
            "note": note,
        })
    return pd.DataFrame(rows, columns=list(CLAIM_COLUMNS))
