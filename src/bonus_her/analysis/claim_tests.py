"""The five claim tests. Each takes StudyArrays with any leading axes and gives, per study,
an estimate and two one-sided p-values: one whose rejection supports the claim and one whose
rejection contradicts it (bonus_her.analysis.claims turns them into verdicts)."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats as scipy_stats

from bonus_her.analysis import stats
from bonus_her.analysis.claim_data import ALPHA, CLAIM_COUNT, ClaimTest, StudyArrays, not_run
from bonus_her.study.cells import Cell

N_PERMUTATIONS = 9999
# The smallest gain in test success counted as "better results" (claim 4): past the peak,
# more pressure must not add this much. A declared margin, as a non-superiority test needs.
PLATEAU_MARGIN = 0.05
# A paired t test over training seeds needs a variance of the per-seed contrasts.
MIN_SEEDS_PAIRED = 2

Weights = dict[int, float]  # a contrast: weight per cell index, summing to 0
# What claims 2 and 5 lack when no run has a time to reach (bonus_her.analysis.aggregate.speed_undefined).
NO_SPEED = "a learning speed, which is undefined when the reference's final test success is 0"


def _lead(data: StudyArrays) -> tuple[int, ...]:
    return data.success.shape[:-2]


def _log_time_floor(data: StudyArrays) -> np.ndarray:
    """An epoch-resolution time t is known to +-1 evaluation interval h: on the log scale
    the variance of that rounding error, (h / t)^2 / 12, is the least seed-to-seed variance
    a log time can show."""
    return (data.resolution / data.time) ** 2 / 12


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


def _contrast_floor(run_variance: np.ndarray, weights: Weights) -> np.ndarray:
    """The least variance of a contrast over seeds: its runs' own variances, weighted by the
    squared weights, averaged over the seeds."""
    return stats.seed_mean(_per_seed(run_variance, {row: weight**2 for row, weight in weights.items()}))


def paired_success(data: StudyArrays, weights: Weights, margin: float = 0.0) -> np.ndarray:
    """One-sided paired p-value for the contrast of test success being above `margin`, over
    training seeds; its variance floored at the contrast's binomial evaluation variance."""
    floor = _contrast_floor(data.eval_variance, weights)
    return stats.paired_greater(_per_seed(data.success, weights), floor, margin)


def paired_faster(data: StudyArrays, weights: Weights) -> np.ndarray:
    """One-sided paired p-value for the contrast's positive side reaching the threshold in
    fewer episodes, on the log scale: a rule acts on learning speed as a factor, and seeds
    spread in speed as factors too. The variance is floored at the epoch resolution's."""
    floor = _contrast_floor(_log_time_floor(data), weights)
    return stats.paired_greater(-_per_seed(np.log(data.time), weights), floor)


def _estimate(values: np.ndarray, weights: Weights) -> np.ndarray:
    return stats.seed_mean(_per_seed(values, weights))


def pressure(cell: Cell) -> float:
    """Nominal adversity: minus the expected bonus on a step of the cell's stage."""
    return 0.0 if cell.is_reference else -cell.bonus * (1 - cell.probability / 100)


def permutation_min_seeds(cells: int) -> int:
    """Fewest seeds per cell for which the runs of each training seed can be dealt to the
    cells in enough distinct ways, (cells!)^seeds, that a one-sided p-value can reach
    ALPHA / (2 CLAIM_COUNT), the first Holm step."""
    needed = math.ceil(2 * CLAIM_COUNT / ALPHA)
    return next(s for s in range(1, needed + 1) if math.factorial(cells) ** s >= needed)


# Areas in [0, 1] are ranked at this many decimals: two runs closer than 1e-5 tie. Coarse
# enough that float noise and the per-seed CSV's 6 decimals cannot reorder runs (an area is a
# mean of k/m test successes; checked on simulated studies: the same p-values from exact and
# from CSV-rounded areas).
MEAN_DECIMALS = 5


def trend(x: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Spearman's rho of x (per cell) with the cells' values (..., cells, seeds) within each
    training seed, averaged over the seeds (Page's trend statistic for blocks); a seed whose
    cells all tie counts 0."""
    ranked = np.round(np.swapaxes(values, -1, -2), MEAN_DECIMALS)
    return np.mean(np.nan_to_num(stats.spearman(x, ranked), nan=0.0), axis=-1)


def permutation_spearman(x: np.ndarray, values: np.ndarray, n_permutations: int,
                         seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The trend of values (..., cells, seeds) with x and its two one-sided permutation
    p-values: (rho, p_greater, p_less).

    Each permutation deals the runs of each training seed to the cells anew, independently
    per seed: cells trained with one seed share its initialisation and test goals, so each
    seed is a block and only the order of the cells within it counts. The same permutations
    (from `seed`) serve every leading index; each p-value is (1 + #{rho* >= rho}) /
    (1 + n_permutations), exact when the runs of a seed are exchangeable among the cells."""
    cells, seeds = values.shape[-2:]
    rho = trend(x, values)
    draws = np.random.default_rng(seed).random((n_permutations, seeds, cells))
    dealt = np.argsort(draws, axis=-1).swapaxes(-1, -2)  # (permutation, cell, seed): the run's row
    greater = np.zeros(rho.shape)
    less = np.zeros(rho.shape)
    for chunk in np.array_split(dealt, max(1, n_permutations // 200)):
        shuffled = trend(x, values[..., chunk, np.arange(seeds)])
        greater += np.sum(shuffled >= rho[..., None] - 1e-12, axis=-1)
        less += np.sum(shuffled <= rho[..., None] + 1e-12, axis=-1)
    scale = 1 + n_permutations
    return rho, (1 + greater) / scale, (1 + less) / scale


def claim_pressure(data: StudyArrays, n_permutations: int = N_PERMUTATIONS, seed: int = 0) -> ClaimTest:
    rows = data.index(lambda cell: cell.is_reference or cell.bonus < 0)
    x = np.array([pressure(data.cells[row]) for row in rows])
    needed = permutation_min_seeds(max(len(rows), 2))
    if len(np.unique(x)) < 3:
        return not_run(_lead(data), needed,
                        missing="3 or more distinct pressures among the negative-bonus cells and the reference")
    seeds = data.seeds_of(rows)
    if seeds < needed:
        return not_run(_lead(data), needed, short=True)
    rho, greater, less = permutation_spearman(x, data.auc[..., rows, :seeds], n_permutations, seed)
    return ClaimTest(rho, greater, less, runs=len(rows) * seeds, min_seeds=needed)


def _better_and_faster(data: StudyArrays, weights: Weights) -> tuple[np.ndarray, np.ndarray]:
    """(p that the contrast's positive side is better *and* faster: intersection-union, the
    larger p-value; p that it is worse *or* slower: Bonferroni over the two)."""
    against = {row: -weight for row, weight in weights.items()}
    both = np.maximum(paired_success(data, weights), paired_faster(data, weights))
    either = np.minimum(1.0, 2 * np.minimum(paired_success(data, against), paired_faster(data, against)))
    return both, either


def claim_negative_bonus(data: StudyArrays) -> ClaimTest:
    reference = data.reference()
    negatives = data.index(lambda cell: cell.bonus < 0)
    if reference is None or not negatives:
        return not_run(_lead(data), MIN_SEEDS_PAIRED, missing="the reference and a negative-bonus cell")
    if data.seeds_of([reference, *negatives]) < MIN_SEEDS_PAIRED:
        return not_run(_lead(data), MIN_SEEDS_PAIRED, short=True)
    if not _speed_measured(data, [reference, *negatives]):
        return not_run(_lead(data), MIN_SEEDS_PAIRED, missing=NO_SPEED)
    contrast = difference(negatives, [reference])
    support, contradict = _better_and_faster(data, contrast)
    # Descriptive: each negative cell on its own against the reference, unadjusted.
    per_cell = np.stack([_better_and_faster(data, difference([c], [reference]))[0] for c in negatives], axis=-1)
    return ClaimTest(
        estimate=_estimate(data.success, contrast), p_support=support, p_contradict=contradict,
        runs=data.seeds_of([reference, *negatives]) * (1 + len(negatives)), min_seeds=MIN_SEEDS_PAIRED,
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


def scale_test(scale: np.ndarray, negatives: list[int], reference: int) -> tuple[np.ndarray, np.ndarray]:
    """One-sided p-values (negative cells steadier, reference steadier) from the rank-sum test
    of each run's absolute deviation from its cell's median (scale: (..., cells, seeds), every
    seed present): a Brown-Forsythe comparison of spread on ranks, so that a failed run is one
    large rank however far it fell. Normal approximation with the tie correction."""
    deviation = np.sort(np.abs(scale - np.median(scale, axis=-1, keepdims=True)), axis=-1)
    if scale.shape[-1] % 2:
        # With an odd seed count the median run's own deviation is 0 by construction, not
        # a measurement of spread: it is dropped (Hines and Hines 2000).
        deviation = deviation[..., 1:]
    pooled = deviation[..., negatives, :].reshape(*deviation.shape[:-2], -1)
    against = deviation[..., reference, :]
    less = scipy_stats.mannwhitneyu(pooled, against, alternative="less", axis=-1, method="asymptotic").pvalue
    greater = scipy_stats.mannwhitneyu(pooled, against, alternative="greater", axis=-1, method="asymptotic").pvalue
    return np.asarray(less, float), np.asarray(greater, float)


def claim_seed_variance(data: StudyArrays) -> ClaimTest:
    reference = data.reference()
    negatives = data.index(lambda cell: cell.bonus < 0)
    if reference is None or not negatives:
        return not_run(_lead(data), stats.MIN_SEEDS_SHAPE, missing="the reference and a negative-bonus cell")
    rows = [reference, *negatives]
    if data.seeds_of(rows) < stats.MIN_SEEDS_SHAPE:
        return not_run(_lead(data), stats.MIN_SEEDS_SHAPE, short=True)
    # On the arcsine scale the binomial noise of a run is 1/(4n + 2) at any success rate, so
    # with the same test episodes everywhere it adds the same spread to every cell.
    first = (0,) * (data.trials.ndim - 2)
    common = np.all(np.isfinite(data.trials[first][rows]), axis=0)
    trials = data.trials[first][rows][:, common]
    if np.ptp(trials) > 0:
        return not_run(_lead(data), stats.MIN_SEEDS_SHAPE,
                       missing="the same number of test episodes in every run of the compared cells")
    scale = stats.stabilised(data.successes, data.trials)[..., common]
    noise = stats.stabilised_variance(data.trials)[..., common]
    p_less, p_greater = scale_test(scale, negatives, reference)
    sd_negative, sd_reference = _seed_sd(scale, noise, negatives), _seed_sd(scale, noise, [reference])
    return ClaimTest(
        estimate=sd_negative - sd_reference, p_support=p_less, p_contradict=p_greater,
        runs=int(common.sum()) * len(rows), min_seeds=stats.MIN_SEEDS_SHAPE,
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


def claim_saturation(data: StudyArrays) -> ClaimTest:
    reference = data.reference()
    series = negative_series(data.cells)
    if reference is None or not series:
        return not_run(_lead(data), MIN_SEEDS_PAIRED, missing="the reference and a negative-bonus series of 2+ cells")
    involved = [reference, *(i for members in series.values() for i in members)]
    if data.seeds_of(involved) < MIN_SEEDS_PAIRED:
        return not_run(_lead(data), MIN_SEEDS_PAIRED, short=True)
    # Per series, the last step of pressure: from its second most adverse cell k to its most
    # adverse one. Averaged over the series with equal weight.
    step = {name: [members[-2]] for name, members in series.items()}
    adverse = {name: [members[-1]] for name, members in series.items()}
    rise = _average([difference(step[name], [reference]) for name in series])
    level = _average([difference(step[name], adverse[name]) for name in series])
    # H0 of the level test: the most adverse cells beat k by PLATEAU_MARGIN or more.
    support = np.maximum(paired_success(data, rise), paired_success(data, level, margin=-PLATEAU_MARGIN))
    still_rising = _average([difference(adverse[name], step[name]) for name in series])
    above_reference = _average([difference(adverse[name], [reference]) for name in series])
    contradict = np.maximum(paired_success(data, still_rising), paired_success(data, above_reference))
    per_series = np.stack([
        np.maximum(paired_success(data, difference(step[name], [reference])),
                   paired_success(data, difference(step[name], adverse[name]), margin=-PLATEAU_MARGIN))
        for name in series], axis=-1)
    return ClaimTest(
        estimate=_estimate(data.success, level), p_support=support, p_contradict=contradict,
        runs=data.seeds_of(involved) * len(involved), min_seeds=MIN_SEEDS_PAIRED,
        details={"series": list(series), "per_series": per_series},
    )


def claim_positive_bonus(data: StudyArrays) -> ClaimTest:
    reference = data.reference()
    positives = data.index(lambda cell: cell.bonus > 0)
    if reference is None or not positives:
        return not_run(_lead(data), MIN_SEEDS_PAIRED, missing="the reference and a positive-bonus cell")
    if data.seeds_of([reference, *positives]) < MIN_SEEDS_PAIRED:
        return not_run(_lead(data), MIN_SEEDS_PAIRED, short=True)
    if not _speed_measured(data, [reference, *positives]):
        return not_run(_lead(data), MIN_SEEDS_PAIRED, missing=NO_SPEED)
    # The reference better and faster than the positive cells' mean is the claim.
    support, contradict = _better_and_faster(data, difference([reference], positives))
    losses = np.stack([_estimate(data.success, difference([c], [reference])) for c in positives], axis=-1)
    return ClaimTest(
        estimate=_estimate(data.success, difference(positives, [reference])), p_support=support,
        p_contradict=contradict,
        runs=data.seeds_of([reference, *positives]) * (1 + len(positives)), min_seeds=MIN_SEEDS_PAIRED,
        details={"cells": [data.cells[c] for c in positives], "losses": losses},
    )


def run_tests(data: StudyArrays, n_permutations: int = N_PERMUTATIONS, seed: int = 0) -> list[ClaimTest]:
    return [
        claim_pressure(data, n_permutations, seed),
        claim_negative_bonus(data),
        claim_seed_variance(data),
        claim_saturation(data),
        claim_positive_bonus(data),
    ]
