"""Small statistical building blocks, with the training seed as the unit of replication.

A training seed gives one deterministic policy; its test episodes measure that one policy.
So a cell's sample is its training seeds, each summarised by one success rate pooled over
all of its test episodes, and every interval and test here runs over those per-seed values.
The binomial noise of the test episodes enters twice only: as the Wilson interval, which
is labelled as evaluation noise only, and as a floor under the seed-to-seed variance (a
seed's pooled rate cannot vary less than its own binomial noise, and with few seeds near 0
or 1 success the sample variance is often exactly 0).

Every function is vectorised over leading axes (the seed axis is the last one, NaN marks a
missing seed), so that the calibration simulations (bonus_her.planning.simulate) run the very same
code over thousands of synthetic studies at once.
"""

from __future__ import annotations

import numpy as np
from scipy import stats as scipy_stats

from bonus_her.common.errors import UserError

CONFIDENCE = 0.95
# A t interval over 2 seeds has 1 degree of freedom: mean +- 6.35 |y1 - y2|, wider than
# [0, 1] once two seeds differ by 0.08, so it says nothing a reader can use (it is valid:
# bench/calibration.py finds it covering 0.95-0.97). From 3 seeds on it is informative;
# below, only the evaluation-noise interval is printed. Where the seed distribution is
# skewed (near the ceiling) its coverage falls to about 0.92 at 3-10 seeds; docs/STATISTICS.md
# gives the simulated coverage.
MIN_SEEDS_INTERVAL = 3
# Seeds are needed to learn the shape of the seed distribution (a variance, or the spread
# of one new seed), not just its mean: with fewer than 5 the reference's variance has under
# 4 degrees of freedom and a normal-theory answer rests on an unverifiable assumption.
MIN_SEEDS_SHAPE = 5
# An interval for the median seed from order statistics needs 6 seeds at 95%: with 5, even
# [min, max] covers the median with probability 1 - 2 / 2^5 = 0.9375 only.
MIN_SEEDS_MEDIAN = 6
# Learning speed: episodes until the running mean of the per-epoch test success, over this
# many evaluation points, stays at or above a threshold for the rest of training.
RUNNING_WINDOW = 5
# Thresholds as fractions of the reference's mean final success (table.csv's episodes_to_50
# and episodes_to_90). The claim tests use half: nearly every reference seed gets there, so
# the reference's own times are rarely censored. At 90%, every reference seed that ends below
# 90% of the reference's mean is censored, and with seed-to-seed spread many do, which leaves
# a speed test little to compare (simulated power of claim 5 at effect size 1, 5 seeds: 0.007
# against 0.39).
REACH_FRACTIONS = (0.5, 0.9)
SPEED_FRACTION = 0.5


def _z(confidence: float) -> float:
    return float(scipy_stats.norm.ppf(0.5 + confidence / 2))


def wilson_interval(successes: np.ndarray, trials: np.ndarray,
                    confidence: float = CONFIDENCE) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval of a binomial rate: the evaluation noise of pooled test episodes only."""
    k, n = np.asarray(successes, float), np.asarray(trials, float)
    z = _z(confidence)
    with np.errstate(invalid="ignore", divide="ignore"):
        centre = (k + z * z / 2) / (n + z * z)
        half = z / (n + z * z) * np.sqrt(k * (n - k) / n + z * z / 4)
    return centre - half, centre + half


def evaluation_variance(successes: np.ndarray, trials: np.ndarray) -> np.ndarray:
    """Binomial variance of one seed's pooled success rate, p(1 - p)/n, with p shrunk to
    (k + 1/2)/(n + 1) so that a seed at 0 or 1 success still gets a positive variance."""
    k, n = np.asarray(successes, float), np.asarray(trials, float)
    shrunk = (k + 0.5) / (n + 1)
    return shrunk * (1 - shrunk) / n


def stabilised(successes: np.ndarray, trials: np.ndarray) -> np.ndarray:
    """Anscombe's arcsine transform of a binomial rate, asin(sqrt((k + 3/8) / (n + 3/4))): its
    binomial variance is 1 / (4n + 2) whatever the rate, so a spread near 0 or 1 success is
    not shrunk by the bound."""
    k, n = np.asarray(successes, float), np.asarray(trials, float)
    return np.arcsin(np.sqrt((k + 0.375) / (n + 0.75)))


def stabilised_variance(trials: np.ndarray) -> np.ndarray:
    return 1 / (4 * np.asarray(trials, float) + 2)


def seed_count(values: np.ndarray) -> np.ndarray:
    return np.sum(np.isfinite(values), axis=-1)


def _nanmean(values: np.ndarray) -> np.ndarray:
    count = seed_count(values)
    total = np.nansum(values, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / count, np.nan)


def _nanvar(values: np.ndarray) -> np.ndarray:
    """Sample variance (ddof 1) over the last axis; NaN below 2 seeds."""
    count = seed_count(values)
    mean = _nanmean(values)
    squares = np.nansum((values - mean[..., None]) ** 2, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 1, squares / (count - 1), np.nan)


def seed_mean(values: np.ndarray) -> np.ndarray:
    return _nanmean(np.asarray(values, float))


def seed_sd(values: np.ndarray) -> np.ndarray:
    """Std (ddof 1) over training seeds; NaN for one seed."""
    return np.sqrt(_nanvar(np.asarray(values, float)))


def t_interval(values: np.ndarray, floor: np.ndarray | float = 0.0, confidence: float = CONFIDENCE,
               min_seeds: int = MIN_SEEDS_INTERVAL) -> tuple[np.ndarray, np.ndarray]:
    """Student t interval of the mean over training seeds (last axis), with the variance
    floored at `floor` (see the module docstring); NaN below min_seeds seeds."""
    values = np.asarray(values, float)
    count = seed_count(values)
    variance = np.maximum(_nanvar(values), floor)
    with np.errstate(invalid="ignore", divide="ignore"):
        half = scipy_stats.t.ppf(0.5 + confidence / 2, count - 1) * np.sqrt(variance / count)
    mean = _nanmean(values)
    enough = count >= min_seeds
    return np.where(enough, mean - half, np.nan), np.where(enough, mean + half, np.nan)


def prediction_interval(values: np.ndarray, confidence: float = CONFIDENCE,
                        min_seeds: int = MIN_SEEDS_SHAPE) -> tuple[np.ndarray, np.ndarray]:
    """Normal-theory interval for the value of one new training seed: mean +- t s sqrt(1 + 1/n)."""
    values = np.asarray(values, float)
    count = seed_count(values)
    with np.errstate(invalid="ignore", divide="ignore"):
        half = scipy_stats.t.ppf(0.5 + confidence / 2, count - 1) * np.sqrt(_nanvar(values) * (1 + 1 / count))
    mean = _nanmean(values)
    enough = count >= min_seeds
    return np.where(enough, mean - half, np.nan), np.where(enough, mean + half, np.nan)


def median_rank(seeds: int, confidence: float = CONFIDENCE) -> int:
    """The order statistic k (1-based) such that [y_(k), y_(n + 1 - k)] covers the median of
    any continuous seed distribution with probability 1 - 2 P(Binomial(n, 1/2) < k) >=
    confidence, widest-first: 0 when no k reaches it (fewer than MIN_SEEDS_MEDIAN seeds)."""
    # The least k with P(B <= k) >= (1 - confidence) / 2 has P(B <= k - 1) below it: the
    # largest k whose coverage reaches the confidence.
    return int(scipy_stats.binom.ppf((1 - confidence) / 2, seeds, 0.5))


def median_interval(values: np.ndarray, confidence: float = CONFIDENCE) -> tuple[np.ndarray, np.ndarray]:
    """Distribution-free interval for the median training seed (last axis) from two order
    statistics: its coverage holds whatever the seeds' law, skewed, heavy-tailed or with
    failed runs (at least `confidence`; more where values tie). NaN below MIN_SEEDS_MEDIAN seeds."""
    values = np.sort(np.asarray(values, float), axis=-1)  # NaN sort last
    count = seed_count(values)
    low, high = np.full(count.shape, np.nan), np.full(count.shape, np.nan)
    for n in np.unique(count):
        k = median_rank(int(n), confidence)
        if k == 0:
            continue
        chosen = count == n
        low[chosen] = values[chosen][..., k - 1]
        high[chosen] = values[chosen][..., n - k]
    return low, high


def sign_patterns(seeds: int, n_flips: int, seed: int) -> tuple[np.ndarray, bool]:
    """Signs (patterns, seeds) for a sign-flip test: all 2^seeds patterns when they are no
    more than n_flips + 1, else n_flips random ones drawn from `seed`; and whether exact."""
    if 2**seeds <= n_flips + 1:
        every = (np.arange(2**seeds)[:, None] >> np.arange(seeds)[None, :]) & 1
        return 1.0 - 2.0 * every, True
    return np.random.default_rng(seed).choice((1.0, -1.0), size=(n_flips, seeds)), False


def sign_flip_greater(differences: np.ndarray, margin: float = 0.0, n_flips: int = 9999,
                      seed: int = 0) -> np.ndarray:
    """One-sided sign-flip p-value for mean(d) > margin, where d (last axis: training seeds) is
    one contrast per training seed between cells trained with that seed.

    Under H0 each seed's d - margin is symmetric about 0 (and seeds are independent): true
    when the compared cells' runs are exchangeable within a seed, and when their laws share
    a centre of symmetry whatever their spreads or their correlation within a seed. Then
    every pattern of signs is as likely as the observed one, and the p-value, the share of
    patterns whose sum reaches the observed sum, is exact: over all 2^n patterns, or
    (1 + #) / (1 + n_flips) over random ones (valid too). A seed missing from any cell of
    the contrast (NaN) adds 0 to every sum; NaN with no seed at all. The smallest p-value
    is 2^-n: see sign_flip_min_seeds."""
    d = np.asarray(differences, float)
    centred = np.nan_to_num(d - margin, nan=0.0)
    signs, exact = sign_patterns(d.shape[-1], n_flips, seed)
    observed = centred.sum(axis=-1)
    # Sums equal to the observed one up to float rounding count as reaching it.
    tolerance = 1e-9 * np.maximum(1.0, np.abs(centred).sum(axis=-1))
    reached = np.zeros(observed.shape)
    for chunk in np.array_split(signs, max(1, len(signs) // 1024)):
        reached += np.sum(centred @ chunk.T >= (observed - tolerance)[..., None], axis=-1)
    p = reached / len(signs) if exact else (1 + reached) / (1 + len(signs))
    return np.where(seed_count(d) >= 1, p, np.nan)


def sign_flip_min_seeds(level: float) -> int:
    """Fewest seeds for which a one-sided sign-flip p-value can reach `level`: 2^-n <= level."""
    return int(np.ceil(np.log2(1 / level) - 1e-12))


def holm(p_values: np.ndarray) -> np.ndarray:
    """Holm's step-down adjustment over the last axis; NaN entries are tests not performed
    and do not count in the family."""
    p = np.asarray(p_values, float)
    performed = np.isfinite(p)
    family = performed.sum(axis=-1, keepdims=True)
    order = np.argsort(np.where(performed, p, np.inf), axis=-1, kind="stable")
    ordered = np.take_along_axis(p, order, axis=-1)
    steps = np.arange(p.shape[-1])
    scaled = np.minimum(1.0, (family - steps) * ordered)
    adjusted_ordered = np.fmax.accumulate(np.where(np.isfinite(scaled), scaled, -np.inf), axis=-1)
    adjusted = np.empty_like(p)
    np.put_along_axis(adjusted, order, adjusted_ordered, axis=-1)
    return np.where(performed, adjusted, np.nan)


def running_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last `window` points (fewer at the start) along the last axis."""
    if window < 1:
        raise UserError(f"running-mean window {window} is not allowed; it must be 1 or more")
    values = np.asarray(values, float)
    total = np.cumsum(values, axis=-1)
    shifted = np.zeros_like(total)
    shifted[..., window:] = total[..., :-window]
    count = np.minimum(np.arange(1, values.shape[-1] + 1), window)
    return (total - shifted) / count


def episodes_to_reach(success: np.ndarray, episodes: np.ndarray, threshold: np.ndarray | float,
                      window: int) -> tuple[np.ndarray, np.ndarray]:
    """Training episodes at which a learning curve reaches `threshold` for good.

    success: per-epoch test success (last axis: epochs), at the training episodes given. The
    curve reaches the threshold at the first evaluation point from which its running mean
    over `window` points stays at or above it until the end of training, so a noisy
    crossing that falls back does not count. Returns (episodes, reached); a curve that never
    reaches it is censored at the budget (the last evaluation point), reached False."""
    episodes = np.asarray(episodes, float)
    above = running_mean(success, window) >= np.asarray(threshold, float)[..., None]
    stays = np.flip(np.logical_and.accumulate(np.flip(above, axis=-1), axis=-1), axis=-1)
    reached = stays.any(axis=-1)
    first = np.argmax(stays, axis=-1)
    return np.where(reached, episodes[first], episodes[-1]), reached


def kaplan_meier(times: np.ndarray, reached: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kaplan-Meier estimate of the fraction not yet reached: (event times, survival after each)."""
    times, reached = np.asarray(times, float), np.asarray(reached, bool)
    event_times = np.unique(times[reached])
    survival, current = [], 1.0
    for time in event_times:
        at_risk = np.sum(times >= time)
        current *= 1 - np.sum((times == time) & reached) / at_risk
        survival.append(current)
    return event_times, np.array(survival)


def km_median(times: np.ndarray, reached: np.ndarray) -> float:
    """Kaplan-Meier median time to reach; NaN when half or more of the runs never reached it."""
    event_times, survival = kaplan_meier(times, reached)
    below = np.flatnonzero(survival <= 0.5)
    return float(event_times[below[0]]) if len(below) else float("nan")


def spearman(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Spearman's rho of x (one vector) with each row of y (ties get average ranks); NaN for
    a constant row."""
    rx = scipy_stats.rankdata(x)
    ry = scipy_stats.rankdata(y, axis=-1)
    rx = rx - rx.mean()
    ry = ry - ry.mean(axis=-1, keepdims=True)
    denominator = np.sqrt((rx**2).sum() * (ry**2).sum(axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denominator > 0, (ry * rx).sum(axis=-1) / denominator, np.nan)
