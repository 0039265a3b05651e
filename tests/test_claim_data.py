"""The arrays the claim tests read: what study_arrays refuses and accepts from seeds.csv and
curves.csv, the seed count of one study or a batch of synthetic ones, and a test not run."""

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


def _curves(episodes: tuple[int, ...] = (200, 400, 600)) -> pd.DataFrame:
    """curves.csv with the same evaluation points for every run of _seeds."""
    runs = _seeds()[["cell", "train_seed"]].to_dict("records")
    return pd.DataFrame([{**run, "episodes": point} for run in runs for point in episodes])


def test_a_missing_column_is_named_with_the_table_that_lacks_it() -> None:
    # The message says which of the two input files to fix.
    with pytest.raises(UserError, match=r"^per-seed results lacks column\(s\) test_successes;"):
        claim_data.study_arrays(_seeds().drop(columns="test_successes"), _curves())
    with pytest.raises(UserError, match=r"^learning curves lacks column\(s\) episodes;"):
        claim_data.study_arrays(_seeds(), _curves().drop(columns="episodes"))


def test_two_different_rows_for_one_cell_and_seed_are_refused() -> None:
    """Not only an exact copy of a row: two runs claiming the same (cell, seed) with different
    results are as ambiguous."""
    seeds = _seeds()
    twin = seeds.iloc[:1].assign(test_successes=90)
    with pytest.raises(UserError, match="more than one row for a"):
        claim_data.study_arrays(pd.concat([seeds, twin]), _curves())


@pytest.mark.parametrize(("episodes", "successes"), [(0, 0), (-10, 0), (100, -1), (100, 101)])
def test_impossible_test_counts_are_refused(episodes: int, successes: int) -> None:
    seeds = _seeds(test_episodes=[100, 100, 100, episodes], test_successes=[40, 50, 60, successes])
    with pytest.raises(UserError, match="0 <= test_successes <= test_episodes and test_episodes > 0"):
        claim_data.study_arrays(seeds, _curves())


def test_a_run_tested_on_one_episode_is_accepted() -> None:
    seeds = _seeds(test_episodes=[1, 1, 1, 1], test_successes=[0, 1, 1, 0])
    data = claim_data.study_arrays(seeds, _curves())
    # Cells in sorted order: 50:-5:NG before 100:0:REF.
    np.testing.assert_array_equal(data.success, [[1.0, 0.0], [0.0, 1.0]])


@pytest.mark.parametrize("time", [0.0, -200.0])
def test_a_time_to_half_success_of_no_episodes_is_refused(time: float) -> None:
    seeds = _seeds(episodes_to_50=[2000.0, time, 1200.0, 1600.0])
    with pytest.raises(UserError, match="episodes_to_50 > 0"):
        claim_data.study_arrays(seeds, _curves())


def test_a_time_to_half_success_of_one_episode_is_accepted() -> None:
    data = claim_data.study_arrays(_seeds(episodes_to_50=[1.0, 2400.0, 1.0, 1600.0]), _curves())
    np.testing.assert_array_equal(data.time, [[1.0, 1600.0], [1.0, 2400.0]])  # 50:-5:NG first


def test_the_resolution_is_the_widest_gap_and_zero_for_one_point_per_curve() -> None:
    assert claim_data.study_arrays(_seeds(), _curves((200, 400, 1000, 1200))).resolution == 600.0
    # A single evaluation point has no gap: no rounding error to floor the log-time variance with.
    assert claim_data.study_arrays(_seeds(), _curves((200,))).resolution == 0.0


def _batch(studies: int) -> claim_data.StudyArrays:
    """`studies` synthetic studies of three cells and four seeds, cell 1 lacking its last seed."""
    successes = np.full((studies, 3, 4), 50.0)
    successes[:, 1, 3] = np.nan
    trials = np.full((studies, 3, 4), 100.0)
    return claim_data.StudyArrays(cells=(), successes=successes, trials=trials, auc=successes / 100,
                                  time=np.full((studies, 3, 4), 1000.0), resolution=100.0)


@pytest.mark.parametrize("studies", [1, 3])
def test_the_seed_count_of_a_batch_is_its_shape_even_for_a_batch_of_one(studies: int) -> None:
    # simulate.calibrate's last block may hold a single study.
    data = _batch(studies)
    assert data.seeds_of([0, 1]) == 3
    assert data.seeds_of([0, 2]) == 4
    assert data.seeds_of([2]) == 4


def test_no_cells_have_no_seeds() -> None:
    assert _batch(1).seeds_of([]) == 0
    assert claim_data.study_arrays(_seeds(), _curves()).seeds_of([]) == 0


def test_a_test_short_of_seeds_lacks_no_cells_and_one_lacking_cells_needs_no_seeds() -> None:
    """The note and simulate's not-run count read needs_seeds and missing as two reasons."""
    short = claim_data.not_run((4,), 5, short=True)
    assert short.estimate.shape == short.p_support.shape == short.p_contradict.shape == (4,)
    assert np.isnan(short.p_support).all() and np.isnan(short.p_contradict).all()
    assert (short.needs_seeds, short.min_seeds, short.missing) == (5, 5, "")
    lacking = claim_data.not_run((), 2, missing="the reference")
    assert (lacking.needs_seeds, lacking.min_seeds, lacking.missing) == (0, 2, "the reference")
