"""The five claims of the paper's abstract, each turned into a test on this run's data.

Every claim becomes one statistic with a claimed sign, an estimate and a 95% percentile
bootstrap interval. The verdict rule is the same for all five:

* **supported**: the whole interval lies on the claimed side of zero;
* **contradicted**: the whole interval lies on the other side of zero;
* **inconclusive**: the interval contains zero, or the claim's minimum data are missing
  (the reason is given in the ``note`` column).

Bootstraps use a numpy Generator seeded from ``(seed, claim number)``, so each claim's
interval is a function of the data and the seed alone. Resampling is stratified by cell:
a cell's test success is resampled over its training seeds and, inside each, over its
test seeds (a hierarchical bootstrap). With one training seed per cell, as in the paper's
protocol, an interval therefore covers test-seed noise only, not training luck; the note
says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.stats import rankdata

from bonus_her.cells import Cell
from bonus_her.errors import UserError
from bonus_her.frames import require_columns

N_BOOT = 2000
CONFIDENCE = 0.95
MIN_CELLS = 3
MIN_EVALUATIONS = 2
MIN_SEEDS = 2

SUPPORTED = "supported"
CONTRADICTED = "contradicted"
INCONCLUSIVE = "inconclusive"
VERDICTS = (SUPPORTED, CONTRADICTED, INCONCLUSIVE)

CLAIM_COLUMNS = ("claim", "statement", "test", "estimate", "ci_low", "ci_high", "n", "n_unit", "verdict", "note")
EVALUATION_COLUMNS = ("cell", "P", "B", "N", "train_seed", "test_seed", "test_success_rate")
CURVE_COLUMNS = ("cell", "train_seed", "epoch", "test_success_rate")

VERDICT_RULE = (
    "supported when the 95% bootstrap interval lies wholly on the claimed side of 0, "
    "contradicted when it lies wholly on the other side, inconclusive otherwise or when "
    "the claim's minimum data are missing"
)
_ONE_SEED_NOTE = "1 training seed per cell: the interval covers test-seed noise only"


@dataclass(frozen=True)
class Claim:
    number: int
    statement: str
    test: str
    direction: int  # +1: the claim says the statistic is positive; -1: negative
    n_unit: str


CLAIMS = (
    Claim(
        1,
        "Sample efficiency grows with the adversity (negative bonus pressure) met in training.",
        "Spearman rank correlation, over the negative-bonus cells and the reference, between the "
        "nominal pressure -B*(1-P/100) (0 for the reference) and the normalised area under the "
        "test-success learning curve; bootstrap over cells. Claimed: rho > 0.",
        +1, "cells",
    ),
    Claim(
        2,
        "Some bonus rule reaches a higher test success than plain HER.",
        "Test success of the best non-reference cell minus the reference's; bootstrap within "
        "cells over training and test seeds, re-selecting the best cell in each resample. "
        "Claimed: > 0.",
        +1, "evaluations",
    ),
    Claim(
        3,
        "Negative bonuses make the results vary less from seed to seed.",
        "Median over negative-bonus cells of the std over training seeds of per-seed mean test "
        "success, minus the reference's std; bootstrap over training seeds within cells. "
        "Claimed: < 0. Needs 2 or more training seeds.",
        -1, "cells",
    ),
    Claim(
        4,
        "Past some point, more pressure stops helping: success peaks inside the range tried.",
        "Mean over negative-bonus series of: the series' best cell other than its most adverse "
        "one (lowest P), minus the larger of the most adverse cell and the reference (test "
        "success); bootstrap within cells, re-selecting each peak. Claimed: > 0.",
        +1, "cells",
    ),
    Claim(
        5,
        "Random positive bonuses make learning worse.",
        "Mean over positive-bonus cells of test success, minus the reference's; bootstrap "
        "within cells over training and test seeds. Claimed: < 0.",
        -1, "evaluations",
    ),
)



def verdict(ci_low: float, ci_high: float, direction: int, enough_data: bool = True) -> str:
    """The shared rule: which side of zero the interval lies on, read in the claimed direction."""
    if not enough_data or not np.isfinite(ci_low) or not np.isfinite(ci_high):
        return INCONCLUSIVE
    low, high = sorted((direction * ci_low, direction * ci_high))
    if low > 0:
        return SUPPORTED
    if high < 0:
        return CONTRADICTED
    return INCONCLUSIVE


def _interval(boots: np.ndarray) -> tuple[float, float]:
    """Percentile interval; NaN when fewer than half of the resamples give a value."""
    valid = boots[np.isfinite(boots)]
    if len(valid) < max(1, len(boots) // 2):
        return float("nan"), float("nan")
    tail = 100 * (1 - CONFIDENCE) / 2
    low, high = np.percentile(valid, [tail, 100 - tail])
    return float(low), float(high)


def _generator(seed: int, claim: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), claim])


# ---- per-cell test success and its hierarchical bootstrap -------------------------------


@dataclass(frozen=True)
class _CellSamples:
    cell: Cell
    seeds: tuple[np.ndarray, ...]  # test success of each training seed's evaluations

    @property
    def evaluations(self) -> int:
        return sum(len(values) for values in self.seeds)

    @property
    def mean(self) -> float:
        """Mean of the per-seed means (the plain mean when seeds have equal test seeds)."""
        return float(np.mean([values.mean() for values in self.seeds]))

    def seed_means(self) -> np.ndarray:
        return np.array([values.mean() for values in self.seeds])


def _samples(evaluations: pd.DataFrame) -> dict[Cell, _CellSamples]:
    # Sorted, so that the resamples do not depend on the order of the rows in the file.
    rows = evaluations.dropna(subset=["test_success_rate"]).sort_values(["cell", "train_seed", "test_seed"],
                                                                        kind="stable")
    samples = {}
    for label, cell_rows in rows.groupby("cell", sort=False):
        seeds = tuple(group["test_success_rate"].to_numpy(dtype=float)
                      for _, group in cell_rows.groupby("train_seed", sort=True))
        cell = Cell.parse(str(label))
        samples[cell] = _CellSamples(cell, seeds)
    return dict(sorted(samples.items()))


def _boot_means(sample: _CellSamples, rng: np.random.Generator, n_boot: int) -> np.ndarray:
    """Resample training seeds, then each drawn seed's test evaluations, both with replacement."""
    count = len(sample.seeds)
    choice = np.zeros((n_boot, 1), dtype=int) if count == 1 else rng.integers(0, count, size=(n_boot, count))
    total = np.zeros(n_boot)
    columns = np.arange(n_boot)
    for slot in range(choice.shape[1]):
        per_seed = np.empty((count, n_boot))
        for index, values in enumerate(sample.seeds):
            draws = rng.integers(0, len(values), size=(n_boot, len(values)))
            per_seed[index] = values[draws].mean(axis=1)
        total += per_seed[choice[:, slot], columns]
    return total / choice.shape[1]


def _boot_seed_spread(sample: _CellSamples, rng: np.random.Generator, n_boot: int) -> np.ndarray:
    means = sample.seed_means()
    draws = rng.integers(0, len(means), size=(n_boot, len(means)))
    return means[draws].std(axis=1, ddof=1)


def _max_seeds(samples: dict[Cell, _CellSamples]) -> int:
    return max((len(sample.seeds) for sample in samples.values()), default=0)


def _seed_note(samples: dict[Cell, _CellSamples]) -> str:
    return _ONE_SEED_NOTE if _max_seeds(samples) == 1 else ""


def _reference(samples: dict[Cell, _CellSamples]) -> _CellSamples | None:
    return next((sample for cell, sample in samples.items() if cell.is_reference), None)


# ---- the five tests ----------------------------------------------------------------------


@dataclass
class _Result:
    estimate: float = float("nan")
    ci: tuple[float, float] = (float("nan"), float("nan"))
    n: int = 0
    enough: bool = False
    note: str = ""


def _pressure(cell: Cell) -> float:
    """Nominal adversity: minus the expected bonus per step of the cell's stage."""
    return 0.0 if cell.is_reference else -cell.bonus * (1 - cell.probability / 100)


def _auc_by_cell(table: pd.DataFrame, curves: pd.DataFrame | None) -> dict[Cell, float]:
    """Normalised area under the test-success curve: from the curves when given (mean over
    epochs of the mean over training seeds), else the table's auc_test_success."""
    if curves is not None and len(curves):
        require_columns(curves, CURVE_COLUMNS, "learning curves")
        by_epoch = curves.groupby(["cell", "epoch"], sort=True)["test_success_rate"].mean()
        auc = by_epoch.groupby(level="cell").mean()
    else:
        require_columns(table, ("cell", "auc_test_success"), "results table")
        auc = table.set_index("cell")["auc_test_success"]
    values = {Cell.parse(str(label)): float(value) for label, value in auc.items() if np.isfinite(value)}
    return dict(sorted(values.items()))


def _spearman(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Spearman's rho of each row pair (ties get average ranks); NaN for a constant row."""
    rx = rankdata(x, axis=-1)
    ry = rankdata(y, axis=-1)
    rx = rx - rx.mean(axis=-1, keepdims=True)
    ry = ry - ry.mean(axis=-1, keepdims=True)
    denominator = np.sqrt((rx**2).sum(axis=-1) * (ry**2).sum(axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denominator > 0, (rx * ry).sum(axis=-1) / denominator, np.nan)


def _claim_pressure(auc: dict[Cell, float], rng: np.random.Generator, n_boot: int) -> _Result:
    cells = [cell for cell in auc if cell.is_reference or cell.bonus < 0]
    x = np.array([_pressure(cell) for cell in cells])
    y = np.array([auc[cell] for cell in cells])
    result = _Result(n=len(cells))
    if len(cells) < MIN_CELLS:
        result.note = f"needs {MIN_CELLS} or more negative-bonus or reference cells with a learning curve"
        return result
    if np.ptp(x) == 0 or np.ptp(y) == 0:
        result.note = "pressure or area under the curve is the same in every cell"
        return result
    result.estimate = float(_spearman(x, y))
    draws = rng.integers(0, len(cells), size=(n_boot, len(cells)))
    result.ci = _interval(_spearman(x[draws], y[draws]))
    result.enough = True
    result.note = "interval covers the spread between cells, not training noise within a cell"
    return result


def _usable(samples: dict[Cell, _CellSamples]) -> dict[Cell, _CellSamples]:
    return {cell: sample for cell, sample in samples.items() if sample.evaluations >= MIN_EVALUATIONS}


def _claim_best_cell(samples: dict[Cell, _CellSamples], rng: np.random.Generator, n_boot: int) -> _Result:
    usable = _usable(samples)
    reference = _reference(usable)
    others = [sample for cell, sample in usable.items() if not cell.is_reference]
    result = _Result()
    if reference is None or not others:
        result.note = f"needs the reference and another cell, each with {MIN_EVALUATIONS}+ evaluations"
        return result
    means = np.array([sample.mean for sample in others])
    best = others[int(np.argmax(means))]
    result.estimate = float(means.max() - reference.mean)
    boots = np.stack([_boot_means(sample, rng, n_boot) for sample in others])
    result.ci = _interval(boots.max(axis=0) - _boot_means(reference, rng, n_boot))
    result.n = reference.evaluations + sum(sample.evaluations for sample in others)
    result.enough = True
    result.note = "; ".join(filter(None, [f"best cell {best.cell.label}", _seed_note(usable)]))
    return result


def _claim_seed_spread(samples: dict[Cell, _CellSamples], rng: np.random.Generator, n_boot: int) -> _Result:
    seeded = {cell: sample for cell, sample in samples.items() if len(sample.seeds) >= MIN_SEEDS}
    reference = _reference(seeded)
    negatives = [sample for cell, sample in seeded.items() if cell.bonus < 0]
    result = _Result(n=len(negatives) + (reference is not None))
    if reference is None or len(negatives) < MIN_CELLS:
        result.note = (f"needs {MIN_SEEDS}+ training seeds in the reference and in {MIN_CELLS}+ "
                       f"negative-bonus cells; most seeds in a cell: {_max_seeds(samples)}")
        return result
    spreads = np.array([sample.seed_means().std(ddof=1) for sample in negatives])
    result.estimate = float(np.median(spreads) - reference.seed_means().std(ddof=1))
    boots = np.stack([_boot_seed_spread(sample, rng, n_boot) for sample in negatives])
    result.ci = _interval(np.median(boots, axis=0) - _boot_seed_spread(reference, rng, n_boot))
    result.enough = True
    return result


def _claim_interior_peak(samples: dict[Cell, _CellSamples], rng: np.random.Generator, n_boot: int) -> _Result:
    usable = _usable(samples)
    reference = _reference(usable)
    series: dict[str, list[_CellSamples]] = {}
    for cell, sample in usable.items():
        if cell.bonus < 0:
            series.setdefault(cell.series, []).append(sample)
    series = {name: sorted(members, key=lambda s: s.cell.probability)
              for name, members in series.items() if len(members) >= 2}
    result = _Result()
    if reference is None or not series:
        result.note = "needs the reference and a negative-bonus series of 2+ cells"
        return result
    reference_boot = _boot_means(reference, rng, n_boot)
    margins, boot_margins = [], []
    for members in series.values():
        adverse, others = members[0], members[1:]  # lowest P: the bonus is applied most often
        peak = max(sample.mean for sample in others)
        margins.append(peak - max(adverse.mean, reference.mean))
        others_boot = np.stack([_boot_means(sample, rng, n_boot) for sample in others]).max(axis=0)
        boot_margins.append(others_boot - np.maximum(_boot_means(adverse, rng, n_boot), reference_boot))
    result.estimate = float(np.mean(margins))
    result.ci = _interval(np.mean(boot_margins, axis=0))
    result.n = 1 + sum(len(members) for members in series.values())
    result.enough = result.n >= MIN_CELLS
    peaked = sum(margin > 0 for margin in margins)
    result.note = "; ".join(filter(None, [f"inner peak in {peaked} of {len(series)} series", _seed_note(usable)]))
    return result


def _claim_positive_bonus(samples: dict[Cell, _CellSamples], rng: np.random.Generator, n_boot: int) -> _Result:
    usable = _usable(samples)
    reference = _reference(usable)
    positives = [sample for cell, sample in usable.items() if cell.bonus > 0]
    result = _Result()
    if reference is None or not positives:
        result.note = f"needs the reference and a positive-bonus cell, each with {MIN_EVALUATIONS}+ evaluations"
        return result
    means = np.array([sample.mean for sample in positives])
    result.estimate = float(means.mean() - reference.mean)
    boots = np.stack([_boot_means(sample, rng, n_boot) for sample in positives])
    result.ci = _interval(boots.mean(axis=0) - _boot_means(reference, rng, n_boot))
    result.n = reference.evaluations + sum(sample.evaluations for sample in positives)
    result.enough = True
    below = int((means < reference.mean).sum())
    result.note = "; ".join(filter(None, [f"{below} of {len(positives)} cells below the reference",
                                          _seed_note(usable)]))
    return result


def check_claims(table: pd.DataFrame, evaluations: pd.DataFrame, curves: pd.DataFrame | None = None,
                 seed: int = 0, n_boot: int = N_BOOT) -> pd.DataFrame:
    """One row per claim (1..5): the statistic, its estimate and 95% interval, how much data
    it used (n, n_unit) and the verdict; see the module docstring for the rule."""
    if n_boot < 1:
        raise UserError(f"n_boot must be a positive number of resamples; got {n_boot}")
    require_columns(evaluations, EVALUATION_COLUMNS, "evaluations")
    samples = _samples(evaluations)
    auc = _auc_by_cell(table, curves)
    tests = {
        1: lambda rng: _claim_pressure(auc, rng, n_boot),
        2: lambda rng: _claim_best_cell(samples, rng, n_boot),
        3: lambda rng: _claim_seed_spread(samples, rng, n_boot),
        4: lambda rng: _claim_interior_peak(samples, rng, n_boot),
        5: lambda rng: _claim_positive_bonus(samples, rng, n_boot),
    }
    rows = []
    for claim in CLAIMS:
        result = tests[claim.number](_generator(seed, claim.number))
        rows.append({
            "claim": claim.number, "statement": claim.statement, "test": claim.test,
            "estimate": result.estimate, "ci_low": result.ci[0], "ci_high": result.ci[1],
            "n": int(result.n), "n_unit": claim.n_unit,
            "verdict": verdict(*result.ci, claim.direction, result.enough), "note": result.note,
        })
    return pd.DataFrame(rows, columns=list(CLAIM_COLUMNS))
