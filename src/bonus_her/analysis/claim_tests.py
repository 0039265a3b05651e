"""The five claim tests. Each takes StudyArrays with any leading axes and gives, per study,
an estimate and two one-sided p-values: one whose rejection supports the claim and one whose
rejection contradicts it (bonus_her.analysis.claims turns them into verdicts).

Every test has the training seed as its unit: it reduces each training seed (claim 3: each
pair of training seeds) to one number (a contrast between cells, a trend across cells, a
difference of spread ranks) and tests those numbers by flipping their signs
(stats.sign_flip_greater), which is exact whenever a unit's number is symmetric about the
null value, whatever the cells' spreads, their correlation within a seed, or the tails of
their laws (docs/STATISTICS.md measures it against the paired t test it replaced)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats as scipy_stats

from bonus_her.analysis import stats
from bonus_her.analysis.claim_data import ALPHA, CLAIM_COUNT, ClaimTest, StudyArrays, not_run
from bonus_her.study.cells import Cell

# Random sign patterns drawn when a seed count has more than this many (+1) in all.
N_PERMUTATIONS = 9999
# The smallest gain in test success counted as "better results" (claim 4): past the peak,
# more pressure must not add this much. A declared margin, as a non-superiority test needs.
PLATEAU_MARGIN = 0.05

Weights = dict[int, float]  # a contrast: weight per cell index, summing to 0
# What claims 2 and 5 lack when no run has a time to reach (bonus_her.analysis.aggregate.speed_undefined).
NO_SPEED = "a learning speed, which is undefined when the reference's final test success is 0"


def _lead(data: StudyArrays) -> tuple[int, ...]:
    return data.success.shape[:-2]


def _speed_measured(data: StudyArrays, rows: list[int]) -> bool:
    return bool(np.isfinite(data.time[..., rows, :]).any())


def difference(high: list[int], low: list[int]) -> Weights:
    """The mean over the cells `high` minus the mean over the cells `low`."""
    weights: Weights = {}
    for rows, sign in ((high, 1.0), (low, -1.0)):
        for row in rows:
            weights[row] = weights.get(row, 0.0) + sign / len(rows)
    return weights


def _average(contrasts: list[Weights]) -> Weights:
    weights: Weights = {}
    for contrast in contrasts:
        for row, weight in contrast.items():
            weights[row] = weights.get(row, 0.0) + weight / len(contrasts)
    return weights


def _per_seed(values: np.ndarray, weights: Weights) -> np.ndarray:
    """The contrast on each training seed (last axis); NaN where a cell lacks that seed."""
    rows = sorted(weights)
    return np.tensordot(values[..., rows, :], np.array([weights[row] for row in rows]), axes=([-2], [0]))


def min_seeds(alpha: float = ALPHA) -> int:
    """Fewest training seeds for which a claim's one-sided p-value can reach alpha / (2
    CLAIM_COUNT), the first Holm step of a two-sided test (8 at alpha 0.05)."""
    return stats.sign_flip_min_seeds(alpha / (2 * CLAIM_COUNT))


@dataclass(frozen=True)
class Flips:
    """How sign-flip p-values are computed: random patterns when there are more than
    n_flips + 1, drawn from `seed`, so that a claims table is a function of its data."""

    n_flips: int = N_PERMUTATIONS
    seed: int = 0

    def greater(self, differences: np.ndarray, margin: float = 0.0) -> np.ndarray:
        return stats.sign_flip_greater(differences, margin, self.n_flips, self.seed)


def paired_success(data: StudyArrays, weights: Weights, flips: Flips, margin: float = 0.0) -> np.ndarray:
    """One-sided p-value for the contrast of test success being above `margin`, over training seeds."""
    return flips.greater(_per_seed(data.success, weights), margin)


def paired_faster(data: StudyArrays, weights: Weights, flips: Flips) -> np.ndarray:
    """One-sided p-value for the contrast's positive side reaching the threshold in fewer
    episodes, on the log scale: a rule acts on learning speed as a factor, and seeds spread
    in speed as factors too."""
    return flips.greater(-_per_seed(np.log(data.time), weights))


def _estimate(values: np.ndarray, weights: Weights) -> np.ndarray:
    return stats.seed_mean(_per_seed(values, weights))


def pressure(cell: Cell) -> float:
    """Nominal adversity: minus the expected bonus on a step of the cell's stage."""
    return 0.0 if cell.is_reference else -cell.bonus * (1 - cell.probability / 100)


def complete_seeds(data: StudyArrays, rows: list[int]) -> np.ndarray:
    """The training seeds (a mask over the last axis) that every one of these cells has."""
    return np.all(np.isfinite(data.success[(0,) * (data.success.ndim - 2)][rows]), axis=0)


# Areas in [0, 1] are ranked at this many decimals: two runs closer than 1e-5 tie. Coarse
# enough that float noise and the per-seed CSV's 6 decimals cannot reorder runs (an area is a
# mean of k/m test successes; checked on simulated studies: the same p-values from exact and
# from CSV-rounded areas).
MEAN_DECIMALS = 5


def seed_trends(x: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Spearman's rho of x (per cell) with the cells' values (..., cells, seeds) within each
    training seed: (..., seeds); a seed whose cells all tie counts 0."""
    ranked = np.round(np.swapaxes(values, -1, -2), MEAN_DECIMALS)
    return np.nan_to_num(stats.spearman(x, ranked), nan=0.0)


def claim_pressure(data: StudyArrays, flips: Flips, alpha: float = ALPHA) -> ClaimTest:
    rows = data.index(lambda cell: cell.is_reference or cell.bonus < 0)
    x = np.array([pressure(data.cells[row]) for row in rows])
    needed = min_seeds(alpha)
    if len(np.unique(x)) < 3:
        return not_run(_lead(data), needed,
                       missing="3 or more distinct pressures among the negative-bonus cells and the reference")
    complete = complete_seeds(data, rows)
    if complete.sum() < needed:
        return not_run(_lead(data), needed, short=True)
    # Each seed's trend is symmetric about 0 when its cells' areas are exchangeable, or share
    # a centre of symmetry whatever their spreads: flipping the trends' signs tests that.
    rho = seed_trends(x, data.auc[..., rows, :][..., complete])
    return ClaimTest(rho.mean(axis=-1), flips.greater(rho), flips.greater(-rho),
                     runs=len(rows) * int(complete.sum()), min_seeds=needed)


def _better_and_faster(data: StudyArrays, weights: Weights, flips: Flips) -> tuple[np.ndarray, np.ndarray]:
    """(p that the contrast's positive side is better *and* faster: intersection-union, the
    larger p-value; p that it is worse *or* slower: Bonferroni over the two)."""
    against = {row: -weight for row, weight in weights.items()}
    both = np.maximum(paired_success(data, weights, flips), paired_faster(data, weights, flips))
    either = np.minimum(1.0, 2 * np.minimum(paired_success(data, against, flips),
                                            paired_faster(data, against, flips)))
    return both, either


def claim_negative_bonus(data: StudyArrays, flips: Flips, alpha: float = ALPHA) -> ClaimTest:
    reference = data.reference()
    negatives = data.index(lambda cell: cell.bonus < 0)
    needed = min_seeds(alpha)
    if reference is None or not negatives:
        return not_run(_lead(data), needed, missing="the reference and a negative-bonus cell")
    complete = int(complete_seeds(data, [reference, *negatives]).sum())
    if complete < needed:
        return not_run(_lead(data), needed, short=True)
    if not _speed_measured(data, [reference, *negatives]):
        return not_run(_lead(data), needed, missing=NO_SPEED)
    contrast = difference(negatives, [reference])
    support, contradict = _better_and_faster(data, contrast, flips)
    # Descriptive: each negative cell on its own against the reference, unadjusted.
    per_cell = np.stack([_better_and_faster(data, difference([c], [reference]), flips)[0] for c in negatives],
                        axis=-1)
    return ClaimTest(
        estimate=_estimate(data.success, contrast), p_support=support, p_contradict=contradict,
        runs=complete * (1 + len(negatives)), min_seeds=needed,
        details={"cells": [data.cells[c] for c in negatives], "per_cell": per_cell,
                 "speed_ratio": np.exp(_estimate(-np.log(data.time), contrast))},
    )


def _pooled_variance(values: np.ndarray, rows: list[int]) -> tuple[np.ndarray, int]:
    """Within-cell sample variance pooled over `rows`, and its degrees of freedom."""
    chosen = values[..., rows, :]
    deviations = chosen - stats.seed_mean(chosen)[..., None]
    df = int(np.sum(np.isfinite(chosen[(0,) * (chosen.ndim - 2)]).sum(axis=-1) - 1))
    return np.nansum(deviations**2, axis=(-2, -1)) / df, df


def _seed_sd(scale: np.ndarray, noise: np.ndarray, rows: list[int]) -> np.ndarray:
    """The seed standard deviation within these cells, pooled, their evaluation variance taken out."""
    variance, _ = _pooled_variance(scale, rows)
    return np.sqrt(np.maximum(0.0, variance - np.nanmean(noise[..., rows, :], axis=(-2, -1))))


def seed_pairs(seeds: int) -> int:
    """How many disjoint pairs of training seeds claim 3 forms from `seeds` (1st with 2nd, 3rd
    with 4th, ...; an odd last seed is left out of its test)."""
    return seeds // 2


def spread_contrasts(scale: np.ndarray, negative: int, reference: int) -> np.ndarray:
    """Per pair of training seeds, how much further apart the reference's two runs lie than
    the negative cell's two: each cell's absolute difference between the pair's runs
    (scale: (..., cells, seeds), every seed present), ranked among the gaps of both cells
    over all pairs, the reference's rank minus the negative cell's (..., pairs).

    A difference of two runs of one cell has no location to estimate, so the test holds
    whatever the cells' levels on this scale. When the two cells spread alike (the same law
    of the gap between two runs; on the arcsine scale the binomial part of it is the same at
    every level), swapping which cell
    a pair's two gaps belong to leaves the pooled gaps, and so their ranks, as they were and
    only negates that pair's contrast: the sign flips over pairs are exact (a contrast
    against each run's distance from its cell's median was not, since the medians move with
    the runs, nor one against the mean of two cells' ranks, which is skewed when one run in
    three fails). Ranks, so that a failed run is one large gap however far it fell."""
    used = 2 * seed_pairs(scale.shape[-1])
    runs = scale[..., [reference, negative], :used]
    gaps = np.abs(runs[..., 0::2] - runs[..., 1::2])
    flat = gaps.reshape(*gaps.shape[:-2], -1)
    ranks = scipy_stats.rankdata(flat, axis=-1).reshape(gaps.shape)
    return ranks[..., 0, :] - ranks[..., 1, :]


def claim_seed_variance(data: StudyArrays, flips: Flips, alpha: float = ALPHA) -> ClaimTest:
    reference = data.reference()
    negatives = data.index(lambda cell: cell.bonus < 0)
    # Its sign flips are over pairs of seeds. Support needs this many; contradiction, whose
    # p-value is multiplied by the negative cells' count, may need a pair or two more.
    needed = 2 * min_seeds(alpha)
    if reference is None or not negatives:
        return not_run(_lead(data), needed, missing="the reference and a negative-bonus cell")
    rows = [reference, *negatives]
    common = complete_seeds(data, rows)
    if common.sum() < needed:
        return not_run(_lead(data), needed, short=True)
    # On the arcsine scale the binomial noise of a run is 1/(4n + 2) at any success rate, so
    # with the same test episodes everywhere it adds the same spread to every cell.
    first = (0,) * (data.trials.ndim - 2)
    if np.ptp(data.trials[first][rows][:, common]) > 0:
        return not_run(_lead(data), needed,
                       missing="the same number of test episodes in every run of the compared cells")
    scale = stats.stabilised(data.successes, data.trials)[..., common]
    noise = stats.stabilised_variance(data.trials)[..., common]
    steadier = [spread_contrasts(scale, negative, reference) for negative in negatives]
    # Supported when the reference spreads more than every negative cell (intersection-union);
    # contradicted when some negative cell spreads more than the reference (Bonferroni).
    p_support = np.max([flips.greater(contrast) for contrast in steadier], axis=0)
    p_contradict = np.minimum(1.0, len(negatives) * np.min([flips.greater(-contrast) for contrast in steadier], axis=0))
    sd_negative, sd_reference = _seed_sd(scale, noise, negatives), _seed_sd(scale, noise, [reference])
    return ClaimTest(
        estimate=sd_negative - sd_reference, p_support=p_support, p_contradict=p_contradict,
        runs=2 * seed_pairs(int(common.sum())) * len(rows), min_seeds=needed,
        details={"sd_negative": sd_negative, "sd_reference": sd_reference},
    )


def negative_series(cells: tuple[Cell, ...]) -> dict[str, list[int]]:
    """Negative-bonus series of 2+ cells, each as cell indices from least to most adverse (P descending)."""
    series: dict[str, list[int]] = {}
    for index, cell in enumerate(cells):
        if cell.bonus < 0:
            series.setdefault(cell.series, []).append(index)
    return {name: sorted(members, key=lambda i: -cells[i].probability)
            for name, members in series.items() if len(members) >= 2}


def claim_saturation(data: StudyArrays, flips: Flips, alpha: float = ALPHA) -> ClaimTest:
    reference = data.reference()
    series = negative_series(data.cells)
    needed = min_seeds(alpha)
    if reference is None or not series:
        return not_run(_lead(data), needed, missing="the reference and a negative-bonus series of 2+ cells")
    involved = [reference, *(i for members in series.values() for i in members)]
    complete = int(complete_seeds(data, involved).sum())
    if complete < needed:
        return not_run(_lead(data), needed, short=True)
    # Per series, the last step of pressure: from its second most adverse cell k to its most
    # adverse one. Averaged over the series with equal weight.
    step = {name: [members[-2]] for name, members in series.items()}
    adverse = {name: [members[-1]] for name, members in series.items()}
    rise = _average([difference(step[name], [reference]) for name in series])
    level = _average([difference(step[name], adverse[name]) for name in series])
    # Supported: k beats the reference and the most adverse cells do not beat k by
    # PLATEAU_MARGIN or more. Contradicted is its complement: k does not beat the reference,
    # or the most adverse cells beat k by the margin or more (Bonferroni over the two).
    support = np.maximum(paired_success(data, rise, flips), paired_success(data, level, flips, margin=-PLATEAU_MARGIN))
    still_rising = {row: -weight for row, weight in level.items()}
    below_reference = {row: -weight for row, weight in rise.items()}
    contradict = np.minimum(1.0, 2 * np.minimum(paired_success(data, still_rising, flips, margin=PLATEAU_MARGIN),
                                                paired_success(data, below_reference, flips)))
    per_series = np.stack([
        np.maximum(paired_success(data, difference(step[name], [reference]), flips),
                   paired_success(data, difference(step[name], adverse[name]), flips, margin=-PLATEAU_MARGIN))
        for name in series], axis=-1)
    return ClaimTest(
        estimate=_estimate(data.success, level), p_support=support, p_contradict=contradict,
        runs=complete * len(involved), min_seeds=needed,
        details={"series": list(series), "per_series": per_series},
    )


def claim_positive_bonus(data: StudyArrays, flips: Flips, alpha: float = ALPHA) -> ClaimTest:
    reference = data.reference()
    positives = data.index(lambda cell: cell.bonus > 0)
    needed = min_seeds(alpha)
    if reference is None or not positives:
        return not_run(_lead(data), needed, missing="the reference and a positive-bonus cell")
    complete = int(complete_seeds(data, [reference, *positives]).sum())
    if complete < needed:
        return not_run(_lead(data), needed, short=True)
    if not _speed_measured(data, [reference, *positives]):
        return not_run(_lead(data), needed, missing=NO_SPEED)
    # The reference better and faster than the positive cells' mean is the claim.
    support, contradict = _better_and_faster(data, difference([reference], positives), flips)
    losses = np.stack([_estimate(data.success, difference([c], [reference])) for c in positives], axis=-1)
    return ClaimTest(
        estimate=_estimate(data.success, difference(positives, [reference])), p_support=support,
        p_contradict=contradict,
        runs=complete * (1 + len(positives)), min_seeds=needed,
        details={"cells": [data.cells[c] for c in positives], "losses": losses},
    )


def run_tests(data: StudyArrays, n_permutations: int = N_PERMUTATIONS, seed: int = 0,
              alpha: float = ALPHA) -> list[ClaimTest]:
    """The five claims' tests, with `n_permutations` random sign patterns where a seed count
    has more, and each test's seed minimum set for a family tested at `alpha`."""
    flips = Flips(n_permutations, seed)
    return [test(data, flips, alpha) for test in
            (claim_pressure, claim_negative_bonus, claim_seed_variance, claim_saturation, claim_positive_bonus)]
