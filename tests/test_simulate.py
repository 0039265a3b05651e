"""The synthetic-study generator (bonus_her.planning.simulate), pinned law by law.

tests/test_calibration.py checks what the generator is for (error rates and power of the
claim tests over thousands of studies), which takes minutes and would not notice a wrong
shift or a wrong spread that leaves the rates inside their Monte Carlo bounds. These tests
pin each stated law exactly on a few draws: the per-cell parameters of every effect, each
plateau law as the inverse transform of the documented draws, the failures, the learning
curves, a whole study, and the counting in `calibrate` and `interval_coverage`.

The exact tests re-draw the documented variables from a generator with the same seed, in
the order the module draws them (z: its training seed's part, its seed's negative-cell part,
its own; the t law's chi-square, the failure uniforms, the speed w drawn like z; then the
per-epoch binomials and the final evaluation's, with its test seeds' normals first), and
compute each value in the test.
"""

from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as scipy_stats

from bonus_her.analysis import claim_data, claim_tests, claims, stats
from bonus_her.planning import simulate
from bonus_her.common.errors import UserError
from bonus_her.study.cells import Cell

REPO = Path(__file__).resolve().parents[1]
REFERENCE = Cell(100, 0, "REF")
# Two negative series whose most adverse cells differ (10 and 30), so a most-adverse cell
# taken over all negative cells instead of per series shows.
MIXED_CELLS = tuple(Cell.parse(label) for label in ("10:-10:NG", "50:-10:NG", "30:-1:B", "70:-1:B", "100:0:REF",
                                                        "0:+1:B", "50:+1:B"))


def _logit(p: float) -> float:
    return math.log(p / (1 - p))


def _expit(x: np.ndarray) -> np.ndarray:
    return 1 / (1 + np.exp(-x))


def _csv_shifts() -> dict[Cell, float]:
    """The paper's table read here: logit(test success) minus the reference's."""
    with open(REPO / "src" / "bonus_her" / "data" / "paper_results.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    success = {Cell(int(row["probability"]), int(row["bonus"]), row["stage"]): float(row["test_success_rate"])
               for row in rows}
    return {cell: _logit(value) - _logit(success[REFERENCE]) for cell, value in success.items()}


def _z(rng: np.random.Generator, size: tuple[int, int, int], shared: float, negative: np.ndarray | None = None,
       negative_shared: float = 0.0) -> np.ndarray:
    """The documented standard normal draws: one part per training seed, one per training
    seed for its negative-bonus cells only (`negative`: a mask over the cells), one per run."""
    common = rng.standard_normal((size[0], 1, size[2]))
    common_negative = rng.standard_normal((size[0], 1, size[2]))
    among = np.zeros(size[1]) if negative is None else np.where(negative, negative_shared, 0.0)
    among = among[None, :, None]
    return (math.sqrt(shared) * common + np.sqrt(among) * common_negative
            + np.sqrt(1 - shared - among) * rng.standard_normal(size))


def _columns(values: list[float]) -> np.ndarray:
    """Per-cell values as an array broadcasting over (replications, cells, seeds)."""
    return np.array(values)[None, :, None]


# --- Scenario.cell_parameters: what each effect does to each cell ---------------------------------


def test_without_an_effect_every_cell_is_drawn_like_the_reference() -> None:
    scenario = simulate.Scenario("null", success=0.7, seed_sd=0.5)
    for cell in MIXED_CELLS + simulate.QUICK_CELLS:
        assert scenario.cell_parameters(cell, MIXED_CELLS) == pytest.approx((_logit(0.7), 0.5, 1.0))


def test_a_reference_with_its_own_spread_differs_from_the_other_cells_in_sigma_only() -> None:
    scenario = simulate.Scenario("wide reference", success=0.5, seed_sd=0.5, reference_sd=1.0)
    for cell in MIXED_CELLS:
        expected = (0.0, 1.0 if cell.is_reference else 0.5, 1.0)
        assert scenario.cell_parameters(cell, MIXED_CELLS) == pytest.approx(expected), cell.label
    # With an effect the other cells move as always; the reference keeps its own sigma.
    claim_3 = replace(scenario, effect="claim3", size=1.0)
    assert claim_3.cell_parameters(REFERENCE, MIXED_CELLS) == pytest.approx((0.0, 1.0, 1.0))
    assert claim_3.cell_parameters(Cell(50, -10, "NG"), MIXED_CELLS) == pytest.approx((0.0, 0.5 / 3, 1.0))


def _named(name: str) -> simulate.Scenario:
    return next(scenario for scenario in simulate.NULL_SCENARIOS if scenario.name == name)


def test_the_null_scenarios_include_the_hard_nulls_each_as_its_name_says() -> None:
    """The laws the tests replaced could not hold their level under: negative cells moving
    together within a seed, a reference with its own spread, runs that fail often,
    overdispersed test seeds, a time to level that is mostly censored."""
    assert _named("null, negative cells 95% correlated within a seed") == simulate.Scenario(
        "null, negative cells 95% correlated within a seed", negative_shared=0.95)
    wide = _named("null, the reference with twice the seed spread")
    assert (wide.success, wide.seed_sd, wide.reference_sd, wide.effect) == (0.5, 0.5, 1.0, "")
    # A wider reference is steadier-looking elsewhere (claim 3 right) and slower than the
    # positive cell (claim 5 contradicted, right): verdicts listed as right, not false.
    assert wide.right_verdicts == ((3, 1), (5, -1))
    assert _named("null, 1 run in 4 fails").fail_rate == 0.25
    assert _named("null, overdispersed test seeds").test_seed_sd == 0.5
    censored = _named("null, heavily censored time to level")
    assert (censored.seed_sd, censored.curve, censored.speed_sd, censored.time_constant) == (1.5, "logistic", 0.6,
                                                                                             0.5)
    assert len({scenario.name for scenario in simulate.NULL_SCENARIOS}) == len(simulate.NULL_SCENARIOS)
    assert all(scenario.effect == "" for scenario in simulate.NULL_SCENARIOS)


def test_claim_1_speeds_the_negative_cells_by_their_pressure_the_most_adverse_by_e_to_the_size() -> None:
    cells = simulate.QUICK_CELLS  # pressures -B (1 - P/100): 10, 5, 5, 2.5, 1, 0.5; 0 and below elsewhere
    scenario = simulate.effect_scenario(1, 0.8)
    top = math.log(11)
    expected_tau = {"0:-10:NG": math.exp(-0.8), "50:-10:NG": math.exp(-0.8 * math.log(6) / top),
                    "0:-5:NG": math.exp(-0.8 * math.log(6) / top), "50:-5:NG": math.exp(-0.8 * math.log(3.5) / top),
                    "0:-1:B": math.exp(-0.8 * math.log(2) / top), "50:-1:B": math.exp(-0.8 * math.log(1.5) / top),
                    "100:0:REF": 1.0, "0:+1:B": 1.0, "50:+1:B": 1.0}
    for cell in cells:
        assert scenario.cell_parameters(cell, cells) == pytest.approx((_logit(0.6), 0.4, expected_tau[cell.label]))


@pytest.mark.parametrize("cells", [simulate.QUICK_CELLS, MIXED_CELLS], ids=["quick", "mixed"])
def test_claims_2_3_4_5_shift_the_cells_they_name_and_leave_the_others(cells: tuple[Cell, ...]) -> None:
    """Claim 2: every negative cell +s, e^(s/2) faster; claim 3: their spread / (1 + 2s);
    claim 4: each negative series but its most adverse cell +s; claim 5: positive cells -s,
    e^(s/2) slower. The reference is never moved."""
    s, eta, sd = 0.9, _logit(0.6), 0.4
    most_adverse = {series: min(c.probability for c in cells if c.series == series)
                    for series in {c.series for c in cells if c.bonus < 0}}
    for cell in cells:
        negative, positive = cell.bonus < 0, cell.bonus > 0
        expected = {
            2: (eta + s, sd, math.exp(-s / 2)) if negative else (eta, sd, 1.0),
            3: (eta, sd / (1 + 2 * s), 1.0) if negative else (eta, sd, 1.0),
            4: (eta + s, sd, 1.0) if negative and cell.probability != most_adverse[cell.series] else (eta, sd, 1.0),
            5: (eta - s, sd, math.exp(s / 2)) if positive else (eta, sd, 1.0),
        }
        for claim, parameters in expected.items():
            found = simulate.effect_scenario(claim, s).cell_parameters(cell, cells)
            assert found == pytest.approx(parameters), (claim, cell.label)


def test_the_paper_scenario_gives_each_cell_its_shift_from_the_papers_table() -> None:
    shifts = _csv_shifts()
    scenario = simulate.paper_scenario()
    cells = simulate.SHAPES["paper"].cells
    unreported = Cell(90, -1, "B")
    assert unreported in cells and unreported not in shifts
    for cell in cells:
        shift = shifts.get(cell, np.mean([value for other, value in shifts.items() if other.series == cell.series]))
        expected = (_logit(0.6), 0.4, 1.0) if cell.is_reference else (_logit(0.6) + shift, 0.4, 1.0)
        assert scenario.cell_parameters(cell, cells) == pytest.approx(expected), cell.label


def _final_successes_of_runs(scenario: simulate.Scenario, shape: simulate.Shape, runs: int) -> np.ndarray:
    """The true final success of `runs` runs per cell: the curve's last point, (cells, runs)."""
    plateau, tau = simulate._runs(shape, scenario, (1, len(shape.cells), runs), np.random.default_rng(5))
    return simulate._curve(plateau, tau, np.arange(1, shape.epochs + 1), scenario.curve)[0, ..., -1]


@pytest.mark.parametrize("curve", simulate.CURVES)
def test_the_paper_scenario_moves_each_cells_median_final_success_by_the_papers_shift(curve: str) -> None:
    """What the shifts are for: the cell's median final success, not its plateau, sits the
    paper's logit shift from the reference's (a slower rise must not stretch it)."""
    shape = simulate.SHAPES["study"]
    scenario = simulate.paper_scenario(simulate.Scenario("slow", curve=curve, time_constant=0.8))
    final = _final_successes_of_runs(scenario, shape, 40_000)
    medians = np.median(np.log(final / (1 - final)), axis=-1)
    reference = shape.cells.index(REFERENCE)
    assert medians[reference] == pytest.approx(_logit(0.6), abs=0.02)
    for index, cell in enumerate(shape.cells):
        if not cell.is_reference:
            assert medians[index] - medians[reference] == pytest.approx(_csv_shifts()[cell], abs=0.03), cell.label


def test_a_pattern_scenario_shifts_the_listed_cells_by_its_scale_and_leaves_the_others() -> None:
    shape = simulate.SHAPES["study"]
    shifts = {"0:-10:NG": -2.4, "50:+1:B": -2.8}
    half = simulate.pattern_scenario(simulate.Scenario("base"), "halfway", shifts, scale=0.5)
    assert half.effect == "pattern" and half.right_verdicts == ()
    for cell in shape.cells:
        eta, sigma, tau = half.cell_parameters(cell, shape.cells)
        assert (eta, sigma, tau) == pytest.approx((_logit(0.6) + 0.5 * shifts.get(cell.label, 0.0), 0.4, 1.0))
    for bad in ({"0:-10:NG": float("nan")}, ):
        with pytest.raises(UserError, match="finite"):
            simulate.pattern_scenario(simulate.Scenario("base"), "bad", bad)
    with pytest.raises(UserError, match="scale"):
        simulate.pattern_scenario(simulate.Scenario("base"), "bad", shifts, scale=-1.0)


# --- the scenarios' names and checks --------------------------------------------------------------


def test_effect_and_paper_scenarios_keep_their_base_and_say_so_in_their_names() -> None:
    shared = _named("null, a shared seed effect")
    assert simulate.effect_scenario(2, 0.71) == simulate.Scenario("claim 2 true, size 0.71", effect="claim2", size=0.71)
    assert simulate.effect_scenario(4, 2.0, shared) == replace(
        shared, name="claim 4 true, size 2 (a shared seed effect)", effect="claim4", size=2.0)
    right = ((1, 1), (2, 1), (4, 1), (5, 1))  # the paper's table makes claims 1, 2, 4 and 5 true
    assert simulate.paper_scenario() == simulate.Scenario("the paper's table", effect="paper", right_verdicts=right)
    assert simulate.paper_scenario(shared) == replace(shared, name="the paper's table", effect="paper",
                                                      right_verdicts=right)


@pytest.mark.parametrize("fields", [{"plateau_law": "cauchy"}, {"curve": "linear"}, {"shared": -0.1},
                                    {"shared": 1.5}, {"negative_shared": -0.1}, {"negative_shared": 1.2},
                                    {"shared": 0.6, "negative_shared": 0.5}])
def test_a_scenario_outside_the_family_is_refused(fields: dict) -> None:
    with pytest.raises(UserError, match="plateau_law must be one of"):
        simulate.Scenario("bad", **fields)


def test_a_scenario_with_every_seed_effect_shared_is_allowed() -> None:
    assert simulate.Scenario("all shared", shared=1.0).shared == 1.0
    assert simulate.Scenario("none shared", shared=0.0).shared == 0.0
    assert simulate.Scenario("split", shared=0.4, negative_shared=0.6).negative_shared == 0.6


def test_with_seeds_changes_the_seed_count_and_says_so() -> None:
    study = simulate.SHAPES["study"]
    assert simulate.with_seeds(study, 6) == replace(study, name="study (6 seeds)", seeds=6)


# --- the paper's shifts -----------------------------------------------------------------------------


def test_paper_shifts_are_the_logit_differences_of_the_papers_table() -> None:
    expected = _csv_shifts()
    found = simulate.paper_shifts()
    assert found.keys() == expected.keys()
    for cell, shift in expected.items():
        assert found[cell] == pytest.approx(shift, abs=1e-12), cell.label
    assert simulate.PAPER_SIZE == round(float(np.median([v for c, v in expected.items() if c.bonus < 0])), 2)


def test_paper_shift_of_an_unreported_cell_is_its_series_mean_and_of_an_unknown_series_an_error() -> None:
    shifts = _csv_shifts()
    assert simulate.paper_shift(Cell(50, -5, "NG")) == pytest.approx(shifts[Cell(50, -5, "NG")])
    series = [value for cell, value in shifts.items() if cell.series == "-1:B"]
    assert len(series) == 8
    assert simulate.paper_shift(Cell(90, -1, "B")) == pytest.approx(sum(series) / 8)
    with pytest.raises(UserError, match="no cell of series -2:NG"):
        simulate.paper_shift(Cell(0, -2, "NG"))


# --- the runs' laws -----------------------------------------------------------------------------------


def test_seed_draws_share_the_stated_part_of_their_variance() -> None:
    size = (3, 4, 5)
    negative = np.array([True, False, True, False])
    found = simulate._draws(size, 0.7, np.random.default_rng(11), negative)
    np.testing.assert_allclose(found, _z(np.random.default_rng(11), size, 0.7), rtol=0, atol=1e-12)
    found = simulate._draws(size, 0.3, np.random.default_rng(11), negative, 0.5)
    np.testing.assert_allclose(found, _z(np.random.default_rng(11), size, 0.3, negative, 0.5), rtol=0, atol=1e-12)
    # As a law: unit variance, correlation 0.7 between two cells of one training seed.
    many = simulate._draws((200_000, 2, 1), 0.7, np.random.default_rng(12), np.array([False, False]))
    assert many.var() == pytest.approx(1.0, abs=0.01)
    assert np.corrcoef(many[:, 0, 0], many[:, 1, 0])[0, 1] == pytest.approx(0.7, abs=0.01)


def test_negative_cells_share_a_further_part_of_their_variance_with_each_other_only() -> None:
    """shared 0.2 and negative_shared 0.7: two negative cells of a seed correlate 0.9, a
    negative cell and the reference 0.2; every draw keeps unit variance."""
    many = simulate._draws((200_000, 3, 1), 0.2, np.random.default_rng(13), np.array([True, True, False]), 0.7)
    assert many.var(axis=(0, 2)) == pytest.approx([1.0, 1.0, 1.0], abs=0.01)
    correlation = np.corrcoef(many[:, :, 0].T)
    assert correlation[0, 1] == pytest.approx(0.9, abs=0.01)
    assert correlation[0, 2] == pytest.approx(0.2, abs=0.01) and correlation[1, 2] == pytest.approx(0.2, abs=0.01)


def _expected_runs(scenario: simulate.Scenario, shape: simulate.Shape, size: tuple[int, int, int], seed: int,
                   eta: list[float], sigma: list[float], tau_factor: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Plateaus and time constants by the module docstring's laws, from the same draws."""
    rng = np.random.default_rng(seed)
    eta_, sigma_ = _columns(eta), _columns(sigma)
    negative = np.array([cell.bonus < 0 for cell in shape.cells])
    z = _z(rng, size, scenario.shared, negative, scenario.negative_shared)
    if scenario.plateau_law == "heavy-tailed":
        plateau = _expit(eta_ + sigma_ * z / np.sqrt(rng.chisquare(2, size) / 2))  # Student t, 2 df
    elif scenario.plateau_law == "beta":
        concentration = 5.0 * (scenario.seed_sd / sigma_) ** 2
        a = 1 / 3 + _expit(eta_) * (concentration - 2 / 3)
        plateau = scipy_stats.beta.ppf(scipy_stats.norm.cdf(z), a, concentration - a)
    else:
        plateau = _expit(eta_ + sigma_ * z)
    failed = (rng.random(size) < scenario.fail_rate) | (rng.random((size[0], 1, size[2])) < scenario.seed_fail_rate)
    plateau = np.where(failed, 0.02, plateau)
    w = _z(rng, size, scenario.shared, negative, scenario.negative_shared)
    tau = scenario.time_constant * shape.epochs * _columns(tau_factor) * np.exp(scenario.speed_sd * w)
    return plateau, tau


def _claim_2_columns(cells: tuple[Cell, ...], success: float, sd: float, s: float) -> tuple[list, list, list]:
    eta = [_logit(success) + (s if cell.bonus < 0 else 0.0) for cell in cells]
    return eta, [sd] * len(cells), [math.exp(-s / 2) if cell.bonus < 0 else 1.0 for cell in cells]


@pytest.mark.parametrize("law", simulate.PLATEAU_LAWS)
def test_each_plateau_law_is_the_inverse_transform_of_its_draws(law: str) -> None:
    shape = simulate.SHAPES["quick"]
    scenario = replace(simulate.effect_scenario(2, 1.0), success=0.7, seed_sd=0.5, speed_sd=0.3, time_constant=0.2,
                       shared=0.4, negative_shared=0.3, plateau_law=law, fail_rate=0.2, seed_fail_rate=0.3)
    size = (4, len(shape.cells), 3)
    plateau, tau = simulate._runs(shape, scenario, size, np.random.default_rng(7))
    expected_plateau, expected_tau = _expected_runs(scenario, shape, size, 7,
                                                    *_claim_2_columns(shape.cells, 0.7, 0.5, 1.0))
    np.testing.assert_allclose(plateau, expected_plateau, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tau, expected_tau, rtol=1e-12)
    assert (plateau == 0.02).any() and (plateau != 0.02).any()


def test_the_beta_law_narrows_with_the_cells_spread_and_keeps_its_median() -> None:
    """Claim 3 divides the negative cells' sigma by 1 + 2s: the Beta concentration grows by
    its square (5 -> 45 at s = 1), the median staying near expit(eta)."""
    shape = simulate.SHAPES["quick"]
    scenario = replace(simulate.effect_scenario(3, 1.0), plateau_law="beta")
    size = (3, len(shape.cells), 4)
    plateau, tau = simulate._runs(shape, scenario, size, np.random.default_rng(8))
    sigma = [0.4 / 3 if cell.bonus < 0 else 0.4 for cell in shape.cells]
    expected_plateau, expected_tau = _expected_runs(scenario, shape, size, 8, [_logit(0.6)] * len(shape.cells), sigma,
                                                    [1.0] * len(shape.cells))
    np.testing.assert_allclose(plateau, expected_plateau, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tau, expected_tau, rtol=1e-12)
    for concentration in (5.0, 45.0):
        a = 1 / 3 + 0.6 * (concentration - 2 / 3)
        assert scipy_stats.beta.median(a, concentration - a) == pytest.approx(0.6, abs=0.005)


def test_runs_fail_alone_and_training_seeds_fail_in_every_cell_at_their_rates() -> None:
    shape = simulate.SHAPES["quick"]
    alone, plateau_seed = (simulate._runs(shape, simulate.Scenario("f", **rates), (4000, len(shape.cells), 2),
                                          np.random.default_rng(9))[0] == 0.02
                           for rates in ({"fail_rate": 0.1}, {"seed_fail_rate": 0.1}))
    assert alone.mean() == pytest.approx(0.1, abs=0.006)
    assert not (alone.all(axis=1) == alone.any(axis=1)).all()  # a run fails on its own
    assert (plateau_seed.all(axis=1) == plateau_seed.any(axis=1)).all()  # a failed seed fails in every cell
    assert plateau_seed[:, 0, :].mean() == pytest.approx(0.1, abs=0.01)
    never = simulate._runs(shape, simulate.Scenario("f"), (400, len(shape.cells), 2), np.random.default_rng(9))[0]
    assert (never != 0.02).all()


# --- learning curves and whole studies ---------------------------------------------------------------


def test_learning_curves_rise_to_end_at_the_plateau_as_stated() -> None:
    plateau, tau, points = np.array([0.8, 0.5]), np.array([2.0, 4.0]), np.array([1, 2, 4, 8])
    exponential = simulate._curve(plateau, tau, points)
    np.testing.assert_allclose(exponential, [[0.8 * (1 - math.exp(-e / 2)) / (1 - math.exp(-8 / 2)) for e in (1, 2, 4, 8)],
                                             [0.5 * (1 - math.exp(-e / 4)) / (1 - math.exp(-8 / 4)) for e in (1, 2, 4, 8)]])
    logistic = simulate._curve(plateau, tau, points, "logistic")
    expit = lambda x: 1 / (1 + math.exp(-x))  # noqa: E731
    np.testing.assert_allclose(logistic, [[0.8 * expit(4 * (e - 2) / 2) / expit(4 * (8 - 2) / 2) for e in (1, 2, 4, 8)],
                                          [0.5 * expit(4 * (e - 4) / 4) / expit(4 * (8 - 4) / 4) for e in (1, 2, 4, 8)]])
    # The last point is the plateau itself, whatever the speed: the final success a scenario states.
    np.testing.assert_array_equal(exponential[:, -1], plateau)
    np.testing.assert_allclose(logistic[:, -1], plateau, rtol=1e-15)


SMALL = simulate.Shape("small", simulate.QUICK_CELLS, seeds=3, test_episodes=50, epochs=8, epoch_episodes=40,
                       epoch_test_episodes=20)


@pytest.mark.parametrize("curve", simulate.CURVES)
def test_a_drawn_study_is_its_runs_evaluated_as_the_pipeline_does(curve: str) -> None:
    scenario = replace(simulate.effect_scenario(2, 1.0), curve=curve, speed_sd=0.5)
    data = simulate.draw_studies(SMALL, scenario, 3, np.random.default_rng(4))
    rng = np.random.default_rng(4)
    plateau, tau = simulate._runs(SMALL, scenario, (3, len(SMALL.cells), 3), rng)
    e = np.arange(1, 9)
    rise = (_expit(4 * (e - tau[..., None]) / tau[..., None]) if curve == "logistic"
            else 1 - np.exp(-e / tau[..., None]))
    truth = plateau[..., None] * rise / rise[..., -1:]
    per_epoch = rng.binomial(20, truth) / 20
    successes = rng.binomial(50, truth[..., -1])
    reference = SMALL.cells.index(REFERENCE)
    threshold = 0.5 * (successes[:, reference, :] / 50).mean(axis=-1)
    time, _ = stats.episodes_to_reach(per_epoch, 40 * e, threshold[:, None, None], 5)

    assert data.cells == SMALL.cells
    assert data.successes.shape == data.trials.shape == data.auc.shape == data.time.shape == (3, 9, 3)
    np.testing.assert_array_equal(data.successes, successes)
    assert data.successes.dtype == float and (data.trials == 50.0).all()
    np.testing.assert_allclose(data.auc, per_epoch.mean(axis=-1))
    np.testing.assert_array_equal(data.time, time)
    assert ((data.auc >= 0) & (data.auc <= 1)).all() and np.isin(data.time, 40 * e).all()
    assert (data.time < 320).any()  # some run reaches half the reference's success before the budget


def test_a_sequential_studys_speed_level_is_its_first_blocks_reference_alone() -> None:
    """As the pipeline fixes it (bonus_her.study.design.Design.first_block): the level of half
    the reference's success comes from the first block's seeds, so a later block cannot move it."""
    scenario = simulate.NULL_SCENARIOS[0]
    data = simulate.draw_studies(SMALL, scenario, 4, np.random.default_rng(8), level_seeds=2)
    rng = np.random.default_rng(8)
    plateau, tau = simulate._runs(SMALL, scenario, (4, len(SMALL.cells), 3), rng)
    truth = simulate._curve(plateau, tau, np.arange(1, 9), scenario.curve)
    per_epoch = rng.binomial(20, truth) / 20
    successes = rng.binomial(50, truth[..., -1])
    reference = SMALL.cells.index(REFERENCE)
    first_block = 0.5 * (successes[:, reference, :2] / 50).mean(axis=-1)
    every_seed = 0.5 * (successes[:, reference, :] / 50).mean(axis=-1)
    assert not np.array_equal(first_block, every_seed)
    expected, _ = stats.episodes_to_reach(per_epoch, 40 * np.arange(1, 9), first_block[:, None, None], 5)
    np.testing.assert_array_equal(data.time, expected)


def test_one_study_may_be_drawn_but_not_none() -> None:
    one = simulate.draw_studies(SMALL, simulate.NULL_SCENARIOS[0], 1, np.random.default_rng(0))
    assert one.successes.shape == (1, 9, 3)
    with pytest.raises(UserError, match="replications must be 1 or more"):
        simulate.draw_studies(SMALL, simulate.NULL_SCENARIOS[0], 0, np.random.default_rng(0))


def test_the_final_evaluation_is_one_binomial_or_one_per_overdispersed_test_seed() -> None:
    """Without test-seed spread: Binomial(n, p) over all test episodes. With it: each of the
    five test seeds has its own rate, expit(logit p + 0.5 v) with v standard normal, and
    n / 5 episodes; the run's successes are their sum."""
    final = np.array([[0.3, 0.6], [0.9, 0.5]])
    plain = simulate.Scenario("plain")
    found = simulate._final_successes(SMALL, plain, final, np.random.default_rng(21))
    np.testing.assert_array_equal(found, np.random.default_rng(21).binomial(50, final))
    spread = simulate.Scenario("spread", test_seed_sd=0.5)
    found = simulate._final_successes(SMALL, spread, final, np.random.default_rng(21))
    rng = np.random.default_rng(21)
    v = rng.standard_normal((2, 2, 5))
    rates = _expit(np.log(final / (1 - final))[..., None] + 0.5 * v)
    np.testing.assert_array_equal(found, rng.binomial(10, rates).sum(axis=-1))
    assert found.dtype == float


def test_overdispersed_test_seeds_spread_a_runs_success_beyond_the_binomial() -> None:
    """At p = 0.5 a test seed's rate q = expit(0.5 v) has mean 0.5, and the success rate over
    5 test seeds of m = 100 episodes has variance (0.25 m + m (m - 1) Var q) / (5 m^2) =
    0.25 / 500 + 99 Var(q) / 500: 6.5 times the binomial's 0.25 / 500."""
    study = simulate.SHAPES["study"]
    assert (study.test_episodes, study.test_seeds) == (500, 5)
    rate = simulate._final_successes(study, simulate.Scenario("spread", test_seed_sd=0.5), np.full(100_000, 0.5),
                                     np.random.default_rng(22)) / 500
    seed_rate_variance = float(np.var(_expit(0.5 * np.random.default_rng(23).standard_normal(1_000_000))))
    assert rate.mean() == pytest.approx(0.5, abs=0.001)
    assert rate.var() == pytest.approx(0.25 / 500 + 99 * seed_rate_variance / 500, rel=0.02)
    assert rate.var() > 6 * 0.25 / 500


# --- calibrate and Rates ---------------------------------------------------------------------------


def test_false_verdicts_are_every_verdict_but_the_true_claims_support_and_those_listed_as_right() -> None:
    codes = np.array([[1, -1, 0, 1, -1], [0, 1, -1, -1, 1]])
    null = simulate.Scenario("null")
    np.testing.assert_array_equal(simulate.false_verdicts(codes, null), codes != 0)
    # Claim 2 true: its support is right, its contradiction false.
    claim_2 = simulate.effect_scenario(2, 1.0)
    np.testing.assert_array_equal(simulate.false_verdicts(codes, claim_2),
                                  [[True, True, False, True, True], [False, False, True, True, True]])
    # Listed as right: claim 3 supported and claim 5 contradicted.
    listed = simulate.Scenario("listed", right_verdicts=((3, 1), (5, -1)))
    np.testing.assert_array_equal(simulate.false_verdicts(np.array([[0, 0, 1, 0, -1], [0, 0, -1, 0, 1]]), listed),
                                  [[False, False, False, False, False], [False, False, True, False, True]])
    # The paper's table: claims 1, 2, 4 and 5 supported are right, every other verdict false.
    np.testing.assert_array_equal(simulate.false_verdicts(codes, simulate.paper_scenario()),
                                  [[False, True, False, False, True], [False, False, True, True, False]])


def test_calibrate_counts_each_blocks_verdicts(monkeypatch: pytest.MonkeyPatch) -> None:
    """The counting alone, on verdicts set here: two blocks (3 studies, then 2) whose codes
    are given and whose claim 3 is short of seeds and claim 4 lacks its cells, in a scenario
    that makes claim 5 true. The counts below are summed by hand from the codes."""
    blocks = iter([
        np.array([[1, 0, 0, 0, 1], [-1, 0, 0, 0, -1], [0, 0, 0, 0, 1]]),
        np.array([[0, 1, 0, 0, 1], [0, 0, 0, 0, 0]]),
    ])
    tested = claim_data.ClaimTest(np.zeros(1), np.zeros(1), np.zeros(1))
    results = [tested, tested, claim_data.not_run((1,), 8, short=True),
               claim_data.not_run((1,), 8, missing="a series"), tested]
    monkeypatch.setattr(claim_tests, "run_tests", lambda data, n_permutations, seed: results)
    monkeypatch.setattr(claims, "verdict_codes", lambda found: (None, None, next(blocks)))
    rates = simulate.calibrate(simulate.SHAPES["quick"], simulate.effect_scenario(5, 1.0), 5, 0, 19, block=3)
    np.testing.assert_array_equal(rates.supported, [1, 1, 0, 0, 3])
    np.testing.assert_array_equal(rates.contradicted, [1, 0, 0, 0, 1])
    # False: claims 1 and 2 either way, claim 5 contradicted; claim 5 supported is right.
    np.testing.assert_array_equal(rates.false, [2, 1, 0, 0, 1])
    np.testing.assert_array_equal(rates.not_run, [0, 0, 5, 5, 0])
    assert rates.any_false == 3  # studies 1, 2 (block 1) and 1 (block 2)
    assert (rates.shape, rates.scenario, rates.replications) == ("quick", "claim 5 true, size 1", 5)


def test_each_block_of_studies_gets_its_own_reproducible_sign_flip_seed(monkeypatch: pytest.MonkeyPatch) -> None:
    """Seeded by the calibration seed plus the studies before the block, a calibration's
    random sign patterns are reproducible and no two blocks share them."""
    calls: list[tuple[int, int, int]] = []
    run_tests = claim_tests.run_tests

    def spy(data: claim_data.StudyArrays, n_permutations: int = claim_tests.N_PERMUTATIONS,
            seed: int = 0) -> list[claim_data.ClaimTest]:
        calls.append((data.successes.shape[0], n_permutations, seed))
        return run_tests(data, n_permutations, seed)

    monkeypatch.setattr(claim_tests, "run_tests", spy)
    simulate.calibrate(simulate.SHAPES["quick"], simulate.NULL_SCENARIOS[0], 8, 5, 19, block=3)
    assert calls == [(3, 19, 5), (3, 19, 8), (2, 19, 11)]


def test_calibrate_draws_its_studies_from_its_seed_and_tests_them() -> None:
    """One block of four 16-seed studies with claim 5 true at a large size: the verdicts are
    those of the claim tests on draw_studies from the same generator, with the sign patterns
    all enumerated (65,535 + 1 = 2^16)."""
    shape = simulate.with_seeds(simulate.SHAPES["study"], 16)
    scenario = simulate.effect_scenario(5, 2.0)
    rates = simulate.calibrate(shape, scenario, 4, 3, 65535)
    data = simulate.draw_studies(shape, scenario, 4, np.random.default_rng(3))
    codes = claims.verdict_codes(claim_tests.run_tests(data, 65535, 3))[2]
    np.testing.assert_array_equal(rates.supported, (codes == 1).sum(axis=0))
    np.testing.assert_array_equal(rates.contradicted, (codes == -1).sum(axis=0))
    assert rates.supported[4] > 0  # the true claim is found in some study
    np.testing.assert_array_equal(rates.not_run, [0, 0, 0, 0, 0])  # the study's cells serve every claim


def test_calibrate_with_the_default_block_runs_each_study_once() -> None:
    shape = simulate.SHAPES["quick"]
    rates = simulate.calibrate(shape, simulate.NULL_SCENARIOS[0], 3, 1, 19)
    np.testing.assert_array_equal(rates.not_run, [3, 3, 3, 3, 3])  # two seeds: every test needs 8 or more
    assert rates.supported.dtype.kind == rates.contradicted.dtype.kind == rates.not_run.dtype.kind == "i"
    assert rates.false.dtype.kind == "i"


def test_rates_as_dict_names_every_count_as_the_bench_reads_it() -> None:
    rates = simulate.Rates("quick", "null", 10, np.array([1, 0, 0, 2, 0]), np.array([0, 1, 0, 0, 0]),
                           np.array([1, 1, 0, 2, 0]), np.array([0, 0, 10, 0, 0]), 3)
    assert rates.as_dict() == {"shape": "quick", "scenario": "null", "replications": 10,
                               "supported": [1, 0, 0, 2, 0], "contradicted": [0, 1, 0, 0, 0],
                               "false": [1, 1, 0, 2, 0], "not_run": [0, 0, 10, 0, 0], "any_false": 3}


# --- interval_coverage --------------------------------------------------------------------------------


def _coverage_by_hand(shape: simulate.Shape, scenario: simulate.Scenario, replications: int, truth_runs: int,
                      seed: int) -> tuple[float, float, float]:
    """The reference cell's intervals on the same draws, written out: the t interval of the
    mean (variance floored at the mean binomial variance, from 2 seeds), the prediction
    interval for one more seed (from 2 seeds), the order statistics for the median."""
    rng = np.random.default_rng(seed)
    single = replace(shape, cells=(REFERENCE,))
    n_test = shape.test_episodes

    def observed(runs: int, seeds: int) -> np.ndarray:
        plateau, tau = simulate._runs(single, scenario, (runs, 1, seeds), rng)
        final = plateau  # the curve ends at the plateau, however late the run learns
        return rng.binomial(n_test, final)[:, 0, :] / n_test

    population = observed(truth_runs, 1)
    mean, median = population.mean(), np.median(population)
    y = observed(replications, shape.seeds + 1)
    seen, new, n = y[:, :-1], y[:, -1], shape.seeds
    centre, variance = seen.mean(axis=-1), seen.var(axis=-1, ddof=1)
    shrunk = (seen * n_test + 0.5) / (n_test + 1)
    floor = (shrunk * (1 - shrunk) / n_test).mean(axis=-1)
    t = scipy_stats.t.ppf(0.975, n - 1)
    half = t * np.sqrt(np.maximum(variance, floor) / n)
    t_cover = np.mean((centre - half <= mean) & (mean <= centre + half))
    spread = t * np.sqrt(variance * (1 + 1 / n))
    prediction = np.mean((centre - spread <= new) & (new <= centre + spread))
    if n < 6:
        return float(t_cover), float(prediction), float("nan")
    k = int(scipy_stats.binom.ppf(0.025, n, 0.5))
    ordered = np.sort(seen, axis=-1)
    covered = (ordered[:, k - 1] <= median) & (median <= ordered[:, n - k])
    return float(t_cover), float(prediction), float(np.mean(covered))


@pytest.mark.parametrize("seeds", [2, 3, 6])
def test_interval_coverage_counts_the_reference_intervals_on_its_own_draws(seeds: int) -> None:
    """Ten test episodes: success rates tie often, with the median and with one another, so an
    interval's closed ends matter; with a small seed spread the binomial floor often sets the
    t interval. Late learners: their final success is still their plateau (the curve ends there)."""
    shape = replace(simulate.with_seeds(simulate.SHAPES["study"], seeds), test_episodes=10)
    # Claim 2 leaves the reference as it is: no other cell may enter its intervals.
    scenario = replace(simulate.effect_scenario(2, 1.0), seed_sd=0.05, curve="logistic", time_constant=0.9)
    found = simulate.interval_coverage(shape, scenario, 300, np.random.default_rng(3), truth_runs=2001)
    t_cover, prediction, median = _coverage_by_hand(shape, scenario, 300, 2001, 3)
    assert (found.t_interval, found.prediction) == (t_cover, prediction)
    assert 0.5 < t_cover <= 1 and 0.5 < prediction < 1  # two seeds' t interval over-covers
    if seeds < stats.MIN_SEEDS_MEDIAN:
        assert math.isnan(found.median) and math.isnan(median)
    else:
        assert found.median == median and 0.5 < median < 1
