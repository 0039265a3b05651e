"""One study, or thousands of synthetic ones, as arrays per (cell, training seed), and what
one claim test returns. bonus_her.analysis.claims says how the tests decide."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from bonus_her.common.errors import UserError
from bonus_her.common.frames import require_columns
from bonus_her.study.cells import Cell
from bonus_her.study.design import ALPHA, CLAIM_COUNT  # noqa: F401 - the claim tests' family, defined with the design

SEED_COLUMNS = ("cell", "train_seed", "test_episodes", "test_successes", "auc_test_success",
                "episodes_to_50", "realised_pressure")


@dataclass(frozen=True)
class StudyArrays:
    """Per-(cell, training seed) values of one or many studies: arrays (..., cells, seeds),
    NaN for a seed a cell lacks. time: episodes to reach half the reference's final success
    (bonus_her.analysis.stats.SPEED_FRACTION), censored at the budget."""

    cells: tuple[Cell, ...]
    successes: np.ndarray  # test episodes that succeeded, over all test seeds
    trials: np.ndarray  # test episodes
    auc: np.ndarray
    time: np.ndarray

    @property
    def success(self) -> np.ndarray:
        return self.successes / self.trials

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


def not_run(shape: tuple[int, ...], min_seeds: int, short: bool = False, missing: str = "") -> ClaimTest:
    nan = np.full(shape, np.nan)
    return ClaimTest(nan, nan, nan, min_seeds=min_seeds, needs_seeds=min_seeds if short else 0, missing=missing)


def study_arrays(seeds: pd.DataFrame) -> StudyArrays:
    """One study's arrays from the per-(cell, training seed) table."""
    require_columns(seeds, SEED_COLUMNS, "per-seed results")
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
    time = matrix("episodes_to_50")
    if np.any(time <= 0):
        raise UserError("per-seed results need episodes_to_50 > 0: a curve is first evaluated after training")
    return StudyArrays(cells=cells, successes=successes, trials=trials, auc=matrix("auc_test_success"), time=time)
