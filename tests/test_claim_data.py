"""The arrays the claim tests read: what study_arrays refuses and accepts from seeds.csv, the
seed count of one study or a batch of synthetic ones, and a test not run."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from bonus_her.analysis import claim_data
from bonus_her.common.errors import UserError


def _seeds(**columns: list[object]) -> pd.DataFrame:
    """seeds.csv of the reference and one negative cell, two training seeds each (rows: cell
    by cell); `columns` replaces whole columns of four values."""
    frame = pd.DataFrame({
        "cell": ["100:0:REF", "100:0:REF", "50:-5:NG", "50:-5:NG"], "train_seed": [0, 1, 0, 1],
        "test_episodes": [100] * 4, "test_successes": [40, 50, 60, 70],
        "auc_test_success": [0.3, 0.4, 0.5, 0.6], "episodes_to_50": [2000.0, 2400.0, 1200.0, 1600.0],
        "realised_pressure": [0.0, 0.0, 2.5, 2.5],
    })
    return frame.assign(**columns)


def test_a_missing_column_is_named_with_the_table_that_lacks_it() -> None:
    with pytest.raises(UserError, match=r"^per-seed results lacks column\(s\) test_successes;"):
        claim_data.study_arrays(_seeds().drop(columns="test_successes"))


def test_an_empty_table_is_refused() -> None:
    with pytest.raises(UserError, match="per-seed results have no rows"):
        claim_data.study_arrays(_seeds().iloc[:0])


def test_the_arrays_are_cells_by_training_seeds_with_nan_for_a_missing_run() -> None:
    """Cells in sorted order (50:-5:NG before 100:0:REF), seeds in order; the reference's seed
    1 is missing, and the negative cell has a seed 2 the reference lacks."""
    seeds = pd.concat([_seeds().drop(index=1), _seeds().iloc[[3]].assign(train_seed=2, test_successes=80)])
    data = claim_data.study_arrays(seeds)
    assert [cell.label for cell in data.cells] == ["50:-5:NG", "100:0:REF"]
    np.testing.assert_array_equal(data.successes, [[60, 70, 80], [40, np.nan, np.nan]])
    np.testing.assert_array_equal(data.success, [[0.6, 0.7, 0.8], [0.4, np.nan, np.nan]])
    np.testing.assert_array_equal(data.auc, [[0.5, 0.6, 0.6], [0.3, np.nan, np.nan]])
    np.testing.assert_array_equal(data.time, [[1200.0, 1600.0, 1600.0], [2000.0, np.nan, np.nan]])
    assert data.seeds_of([0]) == 3 and data.seeds_of([0, 1]) == 1


def test_two_different_rows_for_one_cell_and_seed_are_refused() -> None:
    """Not only an exact copy of a row: two runs claiming the same (cell, seed) with different
    results are as ambiguous."""
    seeds = _seeds()
    twin = seeds.iloc[:1].assign(test_successes=90)
    with pytest.raises(UserError, match="more than one row for a"):
        claim_data.study_arrays(pd.concat([seeds, twin]))


@pytest.mark.parametrize(("episodes", "successes"), [(0, 0), (-10, 0), (100, -1), (100, 101)])
def test_impossible_test_counts_are_refused(episodes: int, successes: int) -> None:
    seeds = _seeds(test_episodes=[100, 100, 100, episodes], test_successes=[40, 50, 60, successes])
    with pytest.raises(UserError, match="0 <= test_successes <= test_episodes and test_episodes > 0"):
        claim_data.study_arrays(seeds)


def test_a_run_tested_on_one_episode_is_accepted() -> None:
    seeds = _seeds(test_episodes=[1, 1, 1, 1], test_successes=[0, 1, 1, 0])
    data = claim_data.study_arrays(seeds)
    # Cells in sorted order: 50:-5:NG before 100:0:REF.
    np.testing.assert_array_equal(data.success, [[1.0, 0.0], [0.0, 1.0]])


@pytest.mark.parametrize("time", [0.0, -200.0])
def test_a_time_to_half_success_of_no_episodes_is_refused(time: float) -> None:
    seeds = _seeds(episodes_to_50=[2000.0, time, 1200.0, 1600.0])
    with pytest.raises(UserError, match="episodes_to_50 > 0"):
        claim_data.study_arrays(seeds)


def test_a_time_to_half_success_of_one_episode_is_accepted() -> None:
    data = claim_data.study_arrays(_seeds(episodes_to_50=[1.0, 2400.0, 1.0, 1600.0]))
    np.testing.assert_array_equal(data.time, [[1.0, 1600.0], [1.0, 2400.0]])  # 50:-5:NG first


def _batch(studies: int) -> claim_data.StudyArrays:
    """`studies` synthetic studies of three cells and four seeds, cell 1 lacking its last seed."""
    successes = np.full((studies, 3, 4), 50.0)
    successes[:, 1, 3] = np.nan
    trials = np.full((studies, 3, 4), 100.0)
    return claim_data.StudyArrays(cells=(), successes=successes, trials=trials, auc=successes / 100,
                                  time=np.full((studies, 3, 4), 1000.0))


@pytest.mark.parametrize("studies", [1, 3])
def test_the_seed_count_of_a_batch_is_its_shape_even_for_a_batch_of_one(studies: int) -> None:
    # simulate.calibrate's last block may hold a single study.
    data = _batch(studies)
    assert data.seeds_of([0, 1]) == 3
    assert data.seeds_of([0, 2]) == 4
    assert data.seeds_of([2]) == 4


def test_no_cells_have_no_seeds() -> None:
    assert _batch(1).seeds_of([]) == 0
    assert claim_data.study_arrays(_seeds()).seeds_of([]) == 0


def test_a_test_short_of_seeds_lacks_no_cells_and_one_lacking_cells_needs_no_seeds() -> None:
    """The note and simulate's not-run count read needs_seeds and missing as two reasons."""
    short = claim_data.not_run((4,), 5, short=True)
    assert short.estimate.shape == short.p_support.shape == short.p_contradict.shape == (4,)
    assert np.isnan(short.p_support).all() and np.isnan(short.p_contradict).all()
    assert (short.needs_seeds, short.min_seeds, short.missing) == (5, 5, "")
    lacking = claim_data.not_run((), 2, missing="the reference")
    assert (lacking.needs_seeds, lacking.min_seeds, lacking.missing) == (0, 2, "the reference")
