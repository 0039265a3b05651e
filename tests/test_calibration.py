"""The claim tests keep their error rates: synthetic studies with no true claim give a
false supported or contradicted verdict at most at the nominal rate, under every scenario of
the generator family (smooth, skewed, heavy-tailed, failed runs, failed seeds, late learners,
a shared seed effect, negative cells moving together, a reference of its own spread,
overdispersed test seeds, heavily censored times), at the study preset's shape; the quick
preset and the paper's grid have too few seeds for any claim; and 16 seeds (the design's
second look) find claims 2, 4 and 5 at the paper's own effect size.
The synthetic studies and the tests are the package's own (bonus_her.planning.simulate,
bonus_her.analysis.claims); bench/calibration.py runs more replications.

Monte Carlo tolerance: a rate is checked against the 99.9% point of Binomial(R, ALPHA), so a
test whose true false-verdict rate is exactly ALPHA fails an assertion with probability
0.001, while one at twice ALPHA passes with probability below 0.001 at these replication
counts. Replications are fewer than the bench's so that the whole file runs in a few minutes
on one core; the bench's tables in docs/STATISTICS.md are the precise figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import stats as scipy_stats

from bonus_her.analysis import claim_data
from bonus_her.planning import simulate
from bonus_her.study.cells import Cell
from bonus_her.study.preset import read_study

REPO = Path(__file__).resolve().parents[1]
REPLICATIONS = 2000
# Random sign patterns: 1 / (1 + 999) reaches ALPHA / (2 x 5), the first Holm step.
PERMUTATIONS = 999
SEED = 20261213


def _bound(replications: int) -> float:
    return scipy_stats.binom.ppf(0.999, replications, claim_data.ALPHA) / replications


SIXTEEN = simulate.with_seeds(simulate.SHAPES["study"], 16)


@pytest.fixture(scope="module")
def null_rates() -> dict[str, simulate.Rates]:
    return {scenario.name: simulate.calibrate(SIXTEEN, scenario, REPLICATIONS, SEED, PERMUTATIONS)
            for scenario in simulate.NULL_SCENARIOS}


@pytest.mark.parametrize("scenario", [scenario.name for scenario in simulate.NULL_SCENARIOS])
def test_no_claim_is_falsely_supported_or_contradicted_above_the_nominal_rate(null_rates, scenario) -> None:
    rates = null_rates[scenario]
    false = rates.false / rates.replications
    assert (false <= _bound(rates.replications)).all(), dict(zip(range(1, 6), false))
    # Holm over the five claims: any false verdict at all, also at most at the nominal rate.
    assert rates.any_false / rates.replications <= _bound(rates.replications)
    assert (rates.not_run == 0).all()


def test_a_verdict_the_scenario_makes_right_is_not_counted_false(null_rates) -> None:
    """The wide reference makes the negative cells steadier: claim 3 supported is right there."""
    rates = null_rates["null, the reference with twice the seed spread"]
    assert rates.supported[2] > rates.false[2] == rates.contradicted[2]


@pytest.mark.parametrize("shape", ["quick", "paper"])
def test_the_quick_preset_and_the_papers_single_seed_cannot_test_a_claim(shape) -> None:
    """A sign-flip p-value over n seeds is at least 2^-n: 8 seeds reach the first Holm step."""
    rates = simulate.calibrate(simulate.SHAPES[shape], simulate.NULL_SCENARIOS[0], 50, SEED, PERMUTATIONS)
    assert (rates.not_run == rates.replications).all() and rates.any_false == 0


POWER_REPLICATIONS = 400
PATTERNS = 9999  # random sign patterns of the 2^16


@pytest.mark.parametrize("claim", [2, 4, 5])
def test_sixteen_seeds_find_claims_2_4_and_5_at_the_papers_effect_size_and_spread_04(claim) -> None:
    """Power 0.8 or more at a seed spread of 0.4 (bench/calibration.py: 0.83-0.97): with R =
    400 the observed rate has a standard error of 0.02 there, so 0.74 leaves three of them."""
    scenario = simulate.effect_scenario(claim, simulate.PAPER_SIZE)
    rates = simulate.calibrate(SIXTEEN, scenario, POWER_REPLICATIONS, SEED + claim, PATTERNS)
    assert rates.supported[claim - 1] / rates.replications >= 0.74
    assert rates.contradicted[claim - 1] == 0


@pytest.mark.parametrize(("claim", "seeds", "floor"), [(1, 16, 0.5), (3, 32, 0.3)])
def test_claims_1_and_3_are_found_at_a_large_effect(claim, seeds, floor) -> None:
    """Claim 1 at 16 seeds and claim 3, whose units are pairs of seeds, at 32, the design's
    second look: 0.69 and 0.42 of these 400 studies (standard errors 0.02-0.03), so the floors
    leave about five of them."""
    scenario = simulate.effect_scenario(claim, simulate.EFFECT_SIZES[-1])
    shape = simulate.with_seeds(simulate.SHAPES["study"], seeds)
    rates = simulate.calibrate(shape, scenario, POWER_REPLICATIONS, SEED + claim, PATTERNS)
    assert rates.supported[claim - 1] / rates.replications >= floor
    assert rates.contradicted[claim - 1] == 0


def test_the_papers_table_as_truth_is_found_and_gives_no_false_claim_3() -> None:
    """Every cell's final success as far from the reference's as in the paper's table: claims
    2, 4 and 5 hold there and are found; the seed spread is the same in every cell, so claim 3
    is false. At a seed spread of 0.4 these 400 studies support claims 4 and 5 in 0.98-0.99 and
    claim 2 in 0.66 (it needs the speed too, and the paper's cells gain speed only from their
    level); the floors leave about three standard errors."""
    rates = simulate.calibrate(SIXTEEN, simulate.paper_scenario(), POWER_REPLICATIONS, SEED, PATTERNS)
    assert (rates.supported[[3, 4]] / rates.replications >= 0.93).all(), rates.supported
    assert rates.supported[1] / rates.replications >= 0.58, rates.supported
    assert rates.false[2] / rates.replications <= _bound(rates.replications)


def test_the_papers_effect_size_is_its_median_negative_cell() -> None:
    shifts = simulate.paper_shifts()
    assert shifts[Cell(100, 0, "REF")] == 0.0
    assert simulate.PAPER_SIZE == pytest.approx(0.71)
    assert simulate.paper_shift(Cell(90, -1, "B")) == pytest.approx(
        np.mean([shift for cell, shift in shifts.items() if cell.series == "-1:B"]))


def test_the_t_interval_covers_at_mid_range_and_two_seeds_over_cover() -> None:
    rng = np.random.default_rng(SEED)
    base = simulate.SHAPES["study"]
    coverage = {seeds: simulate.interval_coverage(simulate.with_seeds(base, seeds), simulate.NULL_SCENARIOS[0],
                                                  4000, rng, truth_runs=200_000)
                for seeds in (2, 3, 5)}
    assert coverage[2].t_interval >= 0.96  # mean +- 6.35 |y1 - y2|: valid but too wide to print
    assert coverage[3].t_interval >= 0.93 and coverage[5].t_interval >= 0.93
    assert coverage[5].prediction >= 0.93  # the prediction interval for one new seed


@pytest.mark.parametrize("scenario", simulate.NULL_SCENARIOS, ids=lambda scenario: scenario.name)
def test_the_median_interval_keeps_its_coverage_whatever_the_seeds_law(scenario) -> None:
    """Order statistics cover the median seed at 0.95 or more under every scenario, failed
    runs and heavy tails included (the t interval does not: docs/STATISTICS.md)."""
    rng = np.random.default_rng(SEED)
    for seeds in (6, 13):
        coverage = simulate.interval_coverage(simulate.with_seeds(simulate.SHAPES["study"], seeds), scenario, 2000,
                                              rng, truth_runs=200_000)
        assert coverage.median >= 0.95 - 3 * np.sqrt(0.95 * 0.05 / 2000), (seeds, coverage)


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
    assert shape.cells == study.cells and shape.seeds == len(study.train_seeds) == study.design.block_seeds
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
