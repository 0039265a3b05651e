"""The five claims of the paper's abstract, each a declared hypothesis test on this run's data.

The unit of replication is the training seed: each (cell, training seed) run contributes
one test success rate pooled over all its test episodes, one normalised area under its
learning curve and one time to reach the reference's success (bonus_her.stats). Test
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
verdict is at most ALPHA; bonus_her.simulate checks this on synthetic studies. The tests
are functions of numpy arrays with any leading axes (one study or thousands), so the
simulation runs this very code.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats as scipy_stats

from bonus_her import stats
from bonus_her.cells import Cell
from bonus_her.errors import UserError
from bonus_her.frames import require_columns

ALPHA = 0.05
CLAIM_COUNT = 5
N_PERMUTATIONS = 9999
# The smallest gain in test success counted as "better results" (claim 4): past the peak,
# more pressure must not add this much. A declared margin, as a non-superiority test needs.
PLATEAU_MARGIN = 0.05
# Welch's test needs a variance in both arms.
MIN_SEEDS_WELCH = 2
_QUADRATURE_POINTS = 512

SUPPORTED = "supported"
CONTRADICTED = "contradicted"
INCONCLUSIVE = "inconclusive"

CLAIM_COLUMNS = (
    "claim", "statement", "test", "method", "estimate", "p_support", "p_contradict", "p_value", "p_adjusted",
    "n", "n_unit", "min_seeds", "verdict", "note",
)
SEED_COLUMNS = ("cell", "train_seed", "test_episodes", "test_successes", "auc_test_success",
                "episodes_to_50", "realised_pressure")
NEEDED_CURVE_COLUMNS = ("cell", "train_seed", "episodes")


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
        "is 1/(4n) at any success rate, so the ceiling does not shrink it), pooled within the negative-"
        "bonus cells, against the reference's, each with its binomial evaluation variance subtracted; "
        "p-value from the chi-square laws of both sample variances at equal seed variance. Estimate: "
        "the difference of the seed standard deviations. Supported: < 0. Needs 5 seeds.",
        "variance-component test (chi-square)",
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


# ---- one study (or many) as arrays -----------------------------------------------------


@dataclass(frozen=True)
class StudyArrays:
    """Per-(cell, training seed) values of one or many studies: arrays (..., cells, seeds),
    NaN for a seed a cell lacks. time: episodes to reach half the reference's final success
    (stats.SPEED_FRACTION), censored at the budget; resolution: the most episodes between two
    evaluation points of a learning curve."""

    cells: tuple[Cell, ...]
    successes: np.ndarray  # test episodes that succeeded, over all test seeds
    trials: np.ndarray  # test episodes
    auc: np.ndarray
    time: np.ndarray
    resolution: float

    @property
    def success(self) -> np.ndarray:
        return self.successes / self.trials

    @property
    def eval_variance(self) -> np.ndarray:
        return stats.evaluation_variance(self.successes, self.trials)

    def index(self, predicate: Callable[[Cell], bool]) -> list[int]:
        return [i for i, cell in enumerate(self.cells) if predicate(cell)]

    def reference(self) -> int | None:
        found = self.index(lambda cell: cell.is_reference)
        return found[0] if found else None

    def seeds_of(self, rows: list[int]) -> int:
        """Fewest seeds among these cells (a property of the study's shape, not of its values)."""
        counts = np.isfinite(self.success[(0,) * (self.success.ndim - 2)][rows]).sum(axis=-1)
        return int(counts.min()) if len(rows) else 0


@dataclass
class ClaimTest:
    estimate: np.ndarray
    p_support: np.ndarray
    p_contradict: np.ndarray
    runs: int = 0
    min_seeds: int = 0  # training seeds per cell the test needs
    needs_seeds: int = 0  # min_seeds where this study has fewer, else 0
    missing: str = ""  # what cells the test lacks, if any
    details: dict[str, object] = field(default_factory=dict)


def _not_run(shape: tuple[int, ...], min_seeds: int, short: bool = False, missing: str = "") -> ClaimTest:
    nan = np.full(shape, np.nan)
    return ClaimTest(nan, nan, nan, min_seeds=min_seeds, needs_seeds=min_seeds if short else 0, missing=missing)


def _lead(data: StudyArrays) -> tuple[int, ...]:
    return data.success.shape[:-2]


def _speed_floor(data: StudyArrays) -> float:
    """An epoch-resolution time is known to +-1 evaluation interval: the variance of a
    uniform rounding error, h^2/12, is the least seed-to-seed variance it can show."""
    return data.resolution**2 / 12


def _welch_success(data: StudyArrays, a: int, b: int, margin: float = 0.0) -> np.ndarray:
    floor_a = stats.seed_mean(data.eval_variance[..., a, :])
    floor_b = stats.seed_mean(data.eval_variance[..., b, :])
    return stats.welch_greater(data.success[..., a, :], data.success[..., b, :], floor_a, floor_b, margin)


def _welch_faster(data: StudyArrays, a: int, b: int) -> np.ndarray:
    """p-value for cell a reaching the threshold in fewer episodes than cell b."""
    floor = _speed_floor(data)
    return stats.welch_greater(data.time[..., b, :], data.time[..., a, :], floor, floor)


def _mean(values: np.ndarray, row: int) -> np.ndarray:
    return stats.seed_mean(values[..., row, :])


# ---- claim 1: permutation test of Spearman's rho ---------------------------------------


def pressure(cell: Cell) -> float:
    """Nominal adversity: minus the expected bonus on a step of the cell's stage."""
    return 0.0 if cell.is_reference else -cell.bonus * (1 - cell.probability / 100)


def permutation_min_seeds(cells: int) -> int:
    """Fewest seeds per cell for which the runs can be dealt to the cells in enough distinct
    ways that a one-sided p-value can reach ALPHA / (2 CLAIM_COUNT), the first Holm step."""
    needed = math.ceil(2 * CLAIM_COUNT / ALPHA)
    return next(s for s in range(1, needed + 1)
                if math.factorial(cells * s) >= needed * math.factorial(s) ** cells)


def permutation_spearman(x: np.ndarray, units: np.ndarray, owner: np.ndarray, n_permutations: int,
                         seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spearman's rho of x (per cell) with the per-cell mean of units (..., U) whose cells are
    `owner` (U,), and its two one-sided permutation p-values: (rho, p_greater, p_less).

    The same permutations of the units (from `seed`) serve every leading index; each p-value
    is (1 + #{rho* >= rho}) / (1 + n_permutations), exact when the units are exchangeable."""
    counts = np.bincount(owner, minlength=len(x)).astype(float)
    membership = (owner[:, None] == np.arange(len(x))[None, :]) / counts
    rho = stats.spearman(x, units @ membership)
    permutations = np.argsort(np.random.default_rng(seed).random((n_permutations, len(owner))), axis=-1)
    greater = np.zeros(rho.shape)
    less = np.zeros(rho.shape)
    for chunk in np.array_split(permutations, max(1, n_permutations // 200)):
        shuffled = stats.spearman(x, units[..., chunk] @ membership)
        greater += np.sum(shuffled >= rho[..., None] - 1e-12, axis=-1)
        less += np.sum(shuffled <= rho[..., None] + 1e-12, axis=-1)
    scale = 1 + n_permutations
    defined = np.isfinite(rho)
    return rho, np.where(defined, (1 + greater) / scale, np.nan), np.where(defined, (1 + less) / scale, np.nan)


def claim_pressure(data: StudyArrays, n_permutations: int = N_PERMUTATIONS, seed: int = 0) -> ClaimTest:
    rows = data.index(lambda cell: cell.is_reference or cell.bonus < 0)
    x = np.array([pressure(data.cells[row]) for row in rows])
    needed = permutation_min_seeds(max(len(rows), 2))
    if len(np.unique(x)) < 3:
        return _not_run(_lead(data), needed,
                        missing="3 or more distinct pressures among the negative-bonus cells and the reference")
    seeds = data.seeds_of(rows)
    if seeds < needed:
        return _not_run(_lead(data), needed, short=True)
    auc = data.auc[..., rows, :seeds]
    owner = np.repeat(np.arange(len(rows)), seeds)
    units = auc.reshape(*auc.shape[:-2], len(rows) * seeds)
    rho, greater, less = permutation_spearman(x, units, owner, n_permutations, seed)
    return ClaimTest(rho, greater, less, runs=len(rows) * seeds, min_seeds=needed)


# ---- claim 2: some cell beats the reference --------------------------------------------


def _against_reference(data: StudyArrays, reference: int, cells: list[int]) -> tuple[np.ndarray, ...]:
    """Per cell (last axis), the one-sided Welch p-values that it is better, faster, worse and
    slower than the reference."""
    def per_cell(test, cell_first: bool) -> np.ndarray:
        return np.stack([test(data, c, reference) if cell_first else test(data, reference, c) for c in cells], axis=-1)

    return (per_cell(_welch_success, True), per_cell(_welch_faster, True),
            per_cell(_welch_success, False), per_cell(_welch_faster, False))


def claim_best_cell(data: StudyArrays) -> ClaimTest:
    reference = data.reference()
    others = data.index(lambda cell: not cell.is_reference)
    if reference is None or not others:
        return _not_run(_lead(data), MIN_SEEDS_WELCH, missing="the reference and another cell")
    if data.seeds_of([reference, *others]) < MIN_SEEDS_WELCH:
        return _not_run(_lead(data), MIN_SEEDS_WELCH, short=True)
    better, faster, worse, slower = _against_reference(data, reference, others)
    per_cell = np.maximum(better, faster)
    gains = np.stack([_mean(data.success, c) - _mean(data.success, reference) for c in others], axis=-1)
    return ClaimTest(
        estimate=gains.max(axis=-1),
        p_support=np.minimum(1.0, len(others) * per_cell.min(axis=-1)),
        p_contradict=np.minimum(1.0, 2 * np.minimum(worse, slower)).max(axis=-1),
        runs=data.seeds_of([reference, *others]) * (1 + len(others)), min_seeds=MIN_SEEDS_WELCH,
        details={"cells": [data.cells[c] for c in others], "per_cell": per_cell, "gains": gains},
    )


# ---- claim 3: less seed-to-seed variance in negative-bonus cells --------------------------


def _pooled_variance(values: np.ndarray, rows: list[int]) -> tuple[np.ndarray, int]:
    """Within-cell sample variance pooled over `rows`, and its degrees of freedom."""
    chosen = values[..., rows, :]
    deviations = chosen - stats.seed_mean(chosen)[..., None]
    df = int(np.sum(np.isfinite(chosen[(0,) * (chosen.ndim - 2)]).sum(axis=-1) - 1))
    return np.nansum(deviations**2, axis=(-2, -1)) / df, df


def variance_difference_p(s2_a: np.ndarray, df_a: int, e_a: np.ndarray, s2_b: np.ndarray, df_b: int,
                          e_b: np.ndarray) -> np.ndarray:
    """P(D* <= D) for D = (s2_a - e_a) - (s2_b - e_b), the difference of two seed-variance
    components, when both equal the pooled estimate (floored at 0): s2 ~ (sigma^2 + e) chi2/df.
    The expectation over the second chi-square is a midpoint rule over its quantiles, so the
    p-value is a deterministic function of the data."""
    sigma2 = np.maximum(0.0, (df_a * (s2_a - e_a) + df_b * (s2_b - e_b)) / (df_a + df_b))
    tau_a, tau_b = sigma2 + e_a, sigma2 + e_b
    quantiles = scipy_stats.chi2.ppf((np.arange(_QUADRATURE_POINTS) + 0.5) / _QUADRATURE_POINTS, df_b) / df_b
    bound = (s2_a - s2_b)[..., None] + tau_b[..., None] * quantiles
    return scipy_stats.chi2.cdf(np.maximum(bound, 0) * df_a / tau_a[..., None], df_a).mean(axis=-1)


def claim_seed_variance(data: StudyArrays) -> ClaimTest:
    reference = data.reference()
    negatives = data.index(lambda cell: cell.bonus < 0)
    if reference is None or not negatives:
        return _not_run(_lead(data), stats.MIN_SEEDS_SHAPE, missing="the reference and a negative-bonus cell")
    if data.seeds_of([reference, *negatives]) < stats.MIN_SEEDS_SHAPE:
        return _not_run(_lead(data), stats.MIN_SEEDS_SHAPE, short=True)
    scale = stats.stabilised(data.successes, data.trials)
    noise = stats.stabilised_variance(data.trials)
    s2_negative, df_negative = _pooled_variance(scale, negatives)
    s2_reference, df_reference = _pooled_variance(scale, [reference])
    e_negative = np.nanmean(noise[..., negatives, :], axis=(-2, -1))
    e_reference = np.nanmean(noise[..., [reference], :], axis=(-2, -1))
    p_less = variance_difference_p(s2_negative, df_negative, e_negative, s2_reference, df_reference, e_reference)
    sd_negative = np.sqrt(np.maximum(0.0, s2_negative - e_negative))
    sd_reference = np.sqrt(np.maximum(0.0, s2_reference - e_reference))
    return ClaimTest(
        estimate=sd_negative - sd_reference, p_support=p_less, p_contradict=1 - p_less,
        runs=df_negative + len(negatives) + df_reference + 1, min_seeds=stats.MIN_SEEDS_SHAPE,
        details={"sd_negative": sd_negative, "sd_reference": sd_reference},
    )


# ---- claim 4: a peak or plateau in every negative-bonus series ----------------------------


def negative_series(cells: tuple[Cell, ...]) -> dict[str, list[int]]:
    """Negative-bonus series of 2+ cells, each as cell indices from least to most adverse (P descending)."""
    series: dict[str, list[int]] = {}
    for index, cell in enumerate(cells):
        if cell.bonus < 0:
            series.setdefault(cell.series, []).append(index)
    return {name: sorted(members, key=lambda i: -cells[i].probability)
            for name, members in series.items() if len(members) >= 2}


def claim_saturation(data: StudyArrays) -> ClaimTest:
    reference = data.reference()
    series = negative_series(data.cells)
    if reference is None or not series:
        return _not_run(_lead(data), MIN_SEEDS_WELCH, missing="the reference and a negative-bonus series of 2+ cells")
    involved = [reference, *(i for members in series.values() for i in members)]
    if data.seeds_of(involved) < MIN_SEEDS_WELCH:
        return _not_run(_lead(data), MIN_SEEDS_WELCH, short=True)
    support, contradict, drops = [], [], []
    for members in series.values():
        *others, adverse = members
        rises = np.stack([_welch_success(data, k, reference) for k in others], axis=-1)
        # H0: the most adverse cell beats k by PLATEAU_MARGIN or more.
        levels = np.stack([_welch_success(data, k, adverse, margin=-PLATEAU_MARGIN) for k in others], axis=-1)
        support.append(np.minimum(1.0, len(others) * np.maximum(rises, levels).min(axis=-1)))
        still_rising = [_welch_success(data, adverse, j) for j in [*others, reference]]
        contradict.append(np.max(np.stack(still_rising, axis=-1), axis=-1))
        best = np.max(np.stack([_mean(data.success, k) for k in others], axis=-1), axis=-1)
        drops.append(best - _mean(data.success, adverse))
    support, contradict = np.stack(support, axis=-1), np.stack(contradict, axis=-1)
    return ClaimTest(
        estimate=np.mean(np.stack(drops, axis=-1), axis=-1),
        p_support=support.max(axis=-1),
        p_contradict=np.minimum(1.0, len(series) * contradict.min(axis=-1)),
        runs=data.seeds_of(involved) * len(involved), min_seeds=MIN_SEEDS_WELCH,
        details={"series": list(series), "per_series": support},
    )


# ---- claim 5: every positive-bonus cell worse and slower -------------------------------


def claim_positive_bonus(data: StudyArrays) -> ClaimTest:
    reference = data.reference()
    positives = data.index(lambda cell: cell.bonus > 0)
    if reference is None or not positives:
        return _not_run(_lead(data), MIN_SEEDS_WELCH, missing="the reference and a positive-bonus cell")
    if data.seeds_of([reference, *positives]) < MIN_SEEDS_WELCH:
        return _not_run(_lead(data), MIN_SEEDS_WELCH, short=True)
    better, faster, worse, slower = _against_reference(data, reference, positives)
    losses = np.stack([_mean(data.success, c) - _mean(data.success, reference) for c in positives], axis=-1)
    return ClaimTest(
        estimate=losses.mean(axis=-1),
        p_support=np.maximum(worse, slower).max(axis=-1),
        p_contradict=np.minimum(1.0, 2 * len(positives) * np.minimum(better, faster).min(axis=-1)),
        runs=data.seeds_of([reference, *positives]) * (1 + len(positives)), min_seeds=MIN_SEEDS_WELCH,
        details={"cells": [data.cells[c] for c in positives], "losses": losses},
    )


# ---- all five, Holm, verdicts ----------------------------------------------------------


def run_tests(data: StudyArrays, n_permutations: int = N_PERMUTATIONS, seed: int = 0) -> list[ClaimTest]:
    return [
        claim_pressure(data, n_permutations, seed),
        claim_best_cell(data),
        claim_seed_variance(data),
        claim_saturation(data),
        claim_positive_bonus(data),
    ]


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


# ---- from the pipeline's tables ----------------------------------------------------------


def study_arrays(seeds: pd.DataFrame, curves: pd.DataFrame) -> StudyArrays:
    """One study's arrays from the per-(cell, training seed) table and the learning curves."""
    require_columns(seeds, SEED_COLUMNS, "per-seed results")
    require_columns(curves, NEEDED_CURVE_COLUMNS, "learning curves")
    if seeds.empty:
        raise UserError("per-seed results have no rows; there is nothing to test")
    frame = seeds.assign(cell=[Cell.parse(str(label)) for label in seeds["cell"]])
    if frame.duplicated(["cell", "train_seed"]).any():
        raise UserError("per-seed results have more than one row for a (cell, training seed)")
    cells = tuple(sorted(frame["cell"].unique()))
    train_seeds = sorted(frame["train_seed"].unique())
    grid = frame.set_index(["cell", "train_seed"]).reindex(pd.MultiIndex.from_product([cells, train_seeds]))

    def matrix(column: str) -> np.ndarray:
        return grid[column].to_numpy(dtype=float).reshape(len(cells), len(train_seeds))

    trials, successes = matrix("test_episodes"), matrix("test_successes")
    if np.any(trials <= 0) or np.any(successes < 0) or np.any(successes > trials):
        raise UserError("per-seed results need 0 <= test_successes <= test_episodes and test_episodes > 0")
    spacing = curves.sort_values("episodes").groupby(["cell", "train_seed"])["episodes"].diff().dropna()
    return StudyArrays(
        cells=cells, successes=successes, trials=trials, auc=matrix("auc_test_success"), time=matrix("episodes_to_50"),
        resolution=float(spacing.max()) if len(spacing) else 0.0,
    )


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
