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
# Welch's test needs a variance in both arms.
MIN_SEEDS_WELCH = 2
_QUADRATURE_POINTS = 512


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


def pressure(cell: Cell) -> float:
    """Nominal adversity: minus the expected bonus on a step of the cell's stage."""
    return 0.0 if cell.is_reference else -cell.bonus * (1 - cell.probability / 100)


def permutation_min_seeds(cells: int) -> int:
    """Fewest seeds per cell for which the runs can be dealt to the cells in enough distinct
    ways that a one-sided p-value can reach ALPHA / (2 CLAIM_COUNT), the first Holm step."""
    needed = math.ceil(2 * CLAIM_COUNT / ALPHA)
    return next(s for s in range(1, needed + 1)
                if math.factorial(cells * s) >= needed * math.factorial(s) ** cells)


# Cell means of areas in [0, 1] are ranked at this many decimals: two cells closer than 1e-5
# tie. Coarse enough that float noise and the per-seed CSV's 6 decimals cannot reorder cells
# (checked on simulated studies: the same p-values from exact and from CSV-rounded areas).
MEAN_DECIMALS = 5


def permutation_spearman(x: np.ndarray, units: np.ndarray, owner: np.ndarray, n_permutations: int,
                         seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spearman's rho of x (per cell) with the per-cell mean of units (..., U) whose cells are
    `owner` (U,), and its two one-sided permutation p-values: (rho, p_greater, p_less).

    The same permutations of the units (from `seed`) serve every leading index; each p-value
    is (1 + #{rho* >= rho}) / (1 + n_permutations), exact when the units are exchangeable."""
    counts = np.bincount(owner, minlength=len(x)).astype(float)
    membership = (owner[:, None] == np.arange(len(x))[None, :]) / counts

    def cell_means(assigned: np.ndarray) -> np.ndarray:
        # Rounded before ranking: areas are means of k/n test successes, so two cells often
        # hold equal sets of values, whose means differ only by summation order (1e-16). Those
        # must tie, or the p-value would depend on float noise and on the CSV's rounding.
        return np.round(assigned @ membership, MEAN_DECIMALS)

    rho = stats.spearman(x, cell_means(units))
    permutations = np.argsort(np.random.default_rng(seed).random((n_permutations, len(owner))), axis=-1)
    greater = np.zeros(rho.shape)
    less = np.zeros(rho.shape)
    for chunk in np.array_split(permutations, max(1, n_permutations // 200)):
        shuffled = stats.spearman(x, cell_means(units[..., chunk]))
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
        return not_run(_lead(data), needed,
                        missing="3 or more distinct pressures among the negative-bonus cells and the reference")
    seeds = data.seeds_of(rows)
    if seeds < needed:
        return not_run(_lead(data), needed, short=True)
    auc = data.auc[..., rows, :seeds]
    owner = np.repeat(np.arange(len(rows)), seeds)
    units = auc.reshape(*auc.shape[:-2], len(rows) * seeds)
    rho, greater, less = permutation_spearman(x, units, owner, n_permutations, seed)
    return ClaimTest(rho, greater, less, runs=len(rows) * seeds, min_seeds=needed)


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
        return not_run(_lead(data), MIN_SEEDS_WELCH, missing="the reference and another cell")
    if data.seeds_of([reference, *others]) < MIN_SEEDS_WELCH:
        return not_run(_lead(data), MIN_SEEDS_WELCH, short=True)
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


def _variance_test(scale: np.ndarray, noise: np.ndarray, negatives: list[int], reference: int) -> np.ndarray:
    """P(D* <= D) of the negative cells' seed-variance component against the reference's."""
    s2_negative, df_negative = _pooled_variance(scale, negatives)
    s2_reference, df_reference = _pooled_variance(scale, [reference])
    e_negative = np.nanmean(noise[..., negatives, :], axis=(-2, -1))
    e_reference = np.nanmean(noise[..., [reference], :], axis=(-2, -1))
    return variance_difference_p(s2_negative, df_negative, e_negative, s2_reference, df_reference, e_reference)


def claim_seed_variance(data: StudyArrays) -> ClaimTest:
    reference = data.reference()
    negatives = data.index(lambda cell: cell.bonus < 0)
    if reference is None or not negatives:
        return not_run(_lead(data), stats.MIN_SEEDS_SHAPE, missing="the reference and a negative-bonus cell")
    if data.seeds_of([reference, *negatives]) < stats.MIN_SEEDS_SHAPE:
        return not_run(_lead(data), stats.MIN_SEEDS_SHAPE, short=True)
    scale = stats.stabilised(data.successes, data.trials)
    noise = stats.stabilised_variance(data.trials)
    # Robust to one wild run: a verdict must hold with each run of the compared cells left out
    # in turn (an intersection-union over the deletions, so the larger p-value counts). A failed
    # reference seed alone would otherwise make the reference's variance, and so the claim.
    present = np.isfinite(scale[(0,) * (scale.ndim - 2)])
    deletions = [None] + [(cell, seed) for cell in [reference, *negatives] for seed in np.flatnonzero(present[cell])]
    p_less = []
    for deleted in deletions:
        kept = scale.copy()
        if deleted is not None:
            kept[..., deleted[0], deleted[1]] = np.nan
        p_less.append(_variance_test(kept, noise, negatives, reference))
    p_less = np.stack(p_less, axis=-1)
    s2_negative, df_negative = _pooled_variance(scale, negatives)
    s2_reference, df_reference = _pooled_variance(scale, [reference])
    sd_negative = np.sqrt(np.maximum(0.0, s2_negative - np.nanmean(noise[..., negatives, :], axis=(-2, -1))))
    sd_reference = np.sqrt(np.maximum(0.0, s2_reference - np.nanmean(noise[..., [reference], :], axis=(-2, -1))))
    return ClaimTest(
        estimate=sd_negative - sd_reference, p_support=p_less.max(axis=-1), p_contradict=(1 - p_less).max(axis=-1),
        runs=df_negative + len(negatives) + df_reference + 1, min_seeds=stats.MIN_SEEDS_SHAPE,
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
        return not_run(_lead(data), MIN_SEEDS_WELCH, missing="the reference and a negative-bonus series of 2+ cells")
    involved = [reference, *(i for members in series.values() for i in members)]
    if data.seeds_of(involved) < MIN_SEEDS_WELCH:
        return not_run(_lead(data), MIN_SEEDS_WELCH, short=True)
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


def claim_positive_bonus(data: StudyArrays) -> ClaimTest:
    reference = data.reference()
    positives = data.index(lambda cell: cell.bonus > 0)
    if reference is None or not positives:
        return not_run(_lead(data), MIN_SEEDS_WELCH, missing="the reference and a positive-bonus cell")
    if data.seeds_of([reference, *positives]) < MIN_SEEDS_WELCH:
        return not_run(_lead(data), MIN_SEEDS_WELCH, short=True)
    better, faster, worse, slower = _against_reference(data, reference, positives)
    losses = np.stack([_mean(data.success, c) - _mean(data.success, reference) for c in positives], axis=-1)
    return ClaimTest(
        estimate=losses.mean(axis=-1),
        p_support=np.maximum(worse, slower).max(axis=-1),
        p_contradict=np.minimum(1.0, 2 * len(positives) * np.minimum(better, faster).min(axis=-1)),
        runs=data.seeds_of([reference, *positives]) * (1 + len(positives)), min_seeds=MIN_SEEDS_WELCH,
        details={"cells": [data.cells[c] for c in positives], "losses": losses},
    )


def run_tests(data: StudyArrays, n_permutations: int = N_PERMUTATIONS, seed: int = 0) -> list[ClaimTest]:
    return [
        claim_pressure(data, n_permutations, seed),
        claim_best_cell(data),
        claim_seed_variance(data),
        claim_saturation(data),
        claim_positive_bonus(data),
    ]
