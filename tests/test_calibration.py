"""The claim tests keep their error rates: synthetic studies with no true claim give a
false supported or contradicted verdict at most at the nominal rate, at the shapes of the
quick preset, of a multi-seed study and of the paper's grid; studies with a real effect
show that the tests can find it. The synthetic studies and the tests are the package's own
(bonus_her.analysis.simulate, bonus_her.analysis.claims); bench/calibration.py runs more replications.

Monte Carlo tolerance: a rate is checked against the 99.9% point of Binomial(R, ALPHA), so a
test whose true false-verdict rate is exactly ALPHA fails an assertion with probability
0.001, while one at twice ALPHA passes with probability below 0.001 at these replication
counts. Replications are fewer than the bench's so that the whole file runs in under a
minute on one core; the bench's tables in docs/STATISTICS.md are the precise figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import stats as scipy_stats

from bonus_her.analysis import claim_data, simulate
from bonus_her.study.preset import read_study

REPO = Path(__file__).resolve().parents[1]
REPLICATIONS = {"quick": 4000, "study": 2000, "paper": 2000}
# The fewest that let a one-sided p-value reach ALPHA / (2 x 5), the first Holm step.
PERMUTATIONS = 199
SEED = 20261213


def _bound(replications: int) -> float:
    return scipy_stats.binom.ppf(0.999, replications, claim_data.ALPHA) / replications


@pytest.fixture(scope="module")
def null_rates() -> dict[tuple[str, str], simulate.Rates]:
    return {
        (shape, scenario.name): simulate.calibrate(simulate.SHAPES[shape], scenario, REPLICATIONS[shape], SEED,
                                                   PERMUTATIONS)
        for shape in simulate.SHAPES for scenario in simulate.NULL_SCENARIOS
    }


@pytest.mark.parametrize("shape", sorted(simulate.SHAPES))
@pytest.mark.parametrize("scenario", [scenario.name for scenario in simulate.NULL_SCENARIOS])
def test_no_claim_is_falsely_supported_or_contradicted_above_the_nominal_rate(null_rates, shape, scenario) -> None:
    rates = null_rates[shape, scenario]
    false = (rates.supported + rates.contradicted) / rates.replications
    assert (false <= _bound(rates.replications)).all(), dict(zip(range(1, 6), false))
    # Holm over the five claims: any false verdict at all, also at most at the nominal rate.
    assert rates.any_false / rates.replications <= _bound(rates.replications)


def test_each_shape_runs_only_the_tests_its_seeds_allow(null_rates) -> None:
    quick = null_rates["quick", simulate.NULL_SCENARIOS[0].name]
    paper = null_rates["paper", simulate.NULL_SCENARIOS[0].name]
    study = null_rates["study", simulate.NULL_SCENARIOS[0].name]
    assert (quick.not_run == [0, 0, quick.replications, 0, 0]).all()  # 2 seeds: no variance test
    assert (paper.not_run == [0] + [paper.replications] * 4).all()  # 1 seed: the permutation test only
    assert (study.not_run == 0).all()


@pytest.mark.parametrize("claim", range(1, claim_data.CLAIM_COUNT + 1))
def test_a_real_effect_is_found_in_a_five_seed_study(claim) -> None:
    scenario = simulate.effect_scenario(claim, simulate.EFFECT_SIZES[-1])
    rates = simulate.calibrate(simulate.SHAPES["study"], scenario, 400, SEED + claim, PERMUTATIONS)
    assert rates.supported[claim - 1] / rates.replications >= 0.15
    assert rates.contradicted[claim - 1] == 0


def test_claim_1_is_found_on_the_paper_grid_with_its_one_seed() -> None:
    scenario = simulate.effect_scenario(1, simulate.EFFECT_SIZES[0])
    rates = simulate.calibrate(simulate.SHAPES["paper"], scenario, 200, SEED, PERMUTATIONS)
    assert rates.supported[0] / rates.replications >= 0.25


def test_the_t_interval_covers_at_mid_range_and_two_seeds_over_cover() -> None:
    rng = np.random.default_rng(SEED)
    base = simulate.SHAPES["study"]
    coverage = {seeds: simulate.interval_coverage(simulate.with_seeds(base, seeds), simulate.NULL_SCENARIOS[0],
                                                  4000, rng, truth_runs=200_000)
                for seeds in (2, 3, 5)}
    assert coverage[2][0] >= 0.96  # mean +- 6.35 |y1 - y2|: valid but too wide to print
    assert coverage[3][0] >= 0.93 and coverage[5][0] >= 0.93
    assert coverage[5][1] >= 0.93  # the prediction interval for one new seed


def test_the_quick_shape_is_the_quick_preset() -> None:
    study = read_study(REPO, [REPO / "config" / "quick.yaml"])
    quick = simulate.SHAPES["quick"]
    assert set(quick.cells) == set(study.cells)
    assert quick.seeds == len(study.train_seeds)
    assert quick.test_episodes == len(study.test_seeds) * study.test_episodes
    assert quick.epochs == study.training.total_epochs
    assert quick.epoch_episodes * quick.epochs == study.training.episodes
    assert quick.epoch_test_episodes == study.training.n_test_rollouts * study.training.episodes_per_cycle


def test_the_study_shape_is_the_study_preset() -> None:
    study = read_study(REPO, [REPO / "config" / "study.yaml"])
    shape = simulate.SHAPES["study"]
    assert shape.cells == study.cells and shape.seeds == len(study.train_seeds)
    assert shape.test_episodes == len(study.test_seeds) * study.test_episodes
    assert shape.epochs == study.training.total_epochs
    assert shape.epoch_episodes == study.training.episodes_per_epoch
    assert shape.epoch_test_episodes == study.training.n_test_rollouts * study.training.episodes_per_cycle


def test_the_paper_shape_is_the_paper_grid() -> None:
    study = read_study(REPO)
    paper = simulate.SHAPES["paper"]
    assert paper.cells == study.cells and paper.seeds == len(study.train_seeds) == 1
    assert paper.test_episodes == len(study.test_seeds) * study.test_episodes
    # 10 epochs to a point: the same training budget and per-epoch test episodes in all.
    assert paper.epochs * 10 == study.training.total_epochs
    assert paper.epochs * paper.epoch_episodes == study.training.episodes
    assert paper.epoch_test_episodes == 10 * study.training.n_test_rollouts * study.training.episodes_per_cycle
