"""The sequential design: blocks of training seeds, a look after each at its own level, claims
decided once keep their verdict and leave the later looks' Holm family, and the stopping rule;
its configuration is checked before any training starts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from bonus_her.analysis import claim_tests, claims, sequential, stats
from bonus_her.planning import design_calibration, simulate
from bonus_her.analysis.claim_data import StudyArrays
from bonus_her.common.errors import UserError
from bonus_her.study.cells import Cell
from bonus_her.study.design import ALPHA, Design, design_from_config
from bonus_her.study.preset import read_study
from bonus_her.study.status import look_line

CELLS = tuple(Cell.parse(label) for label in ("100:0:REF", "50:-10:NG", "0:-10:NG", "50:+1:B"))
REPO = Path(__file__).resolve().parents[1]


def _arrays(success: np.ndarray, time: np.ndarray, trials: int = 500) -> StudyArrays:
    successes = np.round(success * trials)
    return StudyArrays(cells=CELLS, successes=successes, trials=np.full(success.shape, float(trials)),
                       auc=successes / trials, time=time)


def _study(seeds: int, rng: np.random.Generator, positive_shift: float = -0.3) -> StudyArrays:
    """Every cell alike but the positive one, `positive_shift` below the reference and slower."""
    success = np.clip(0.5 + rng.normal(0, 0.05, (4, seeds)), 0.01, 0.99)
    success[3] = np.clip(success[0] + positive_shift + rng.normal(0, 0.02, seeds), 0.01, 0.99)
    time = 2000.0 * np.exp(rng.normal(0, 0.1, (4, seeds)))
    time[3] = time[0] * (1.5 if positive_shift < 0 else 1.0)
    return _arrays(success, time)


# ---- the design as configured ---------------------------------------------------------------

@pytest.mark.parametrize(("design", "message"), [
    (dict(block_seeds=0), "design.block_seeds = 0 is not allowed; it must be 1 or more"),
    (dict(block_seeds=4, spending=(0.03, 0.03)), r"design.spending = \[0.03, 0.03\] sums to 0.06; the looks' levels may sum to 0.05 at most"),
    (dict(block_seeds=4, spending=(0.01, float("nan"))), r"design.spending = \[0.01, nan\] is not allowed; it must list one level in \(0, 1\) per look"),
    (dict(block_seeds=4, spending=()), r"design.spending = \[\] is not allowed"),
    (dict(block_seeds=4, stop_claims=(2, 6)), r"design.stop_when_decided = \[2, 6\] is not allowed; it must list claims among 1..5"),
])
def test_a_design_that_cannot_hold_its_error_rate_is_refused_in_one_line(design, message) -> None:
    with pytest.raises(UserError, match=message):
        Design(**design)


def test_a_look_is_a_whole_number_of_blocks_up_to_the_cap() -> None:
    design = Design(block_seeds=6, spending=(0.01, 0.015, 0.025))
    assert [design.look_of(seeds) for seeds in (6, 12, 18)] == [1, 2, 3]
    for seeds in (5, 7, 24):
        with pytest.raises(UserError, match=f"{seeds} training seeds is not a look of this design: blocks of 6 "
                                            "seeds, at most 3 blocks, allow 6, 12, 18"):
            design.look_of(seeds)
    assert design_from_config(None, 13) == Design(block_seeds=13)
    assert Design(block_seeds=13).spending == (ALPHA,)


def _study_config(tmp_path: Path, **changes) -> Path:
    config = yaml.safe_load((REPO / "config" / "study.yaml").read_text())
    config.update(changes)
    path = tmp_path / "design.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_the_study_config_gives_its_design_and_look(tmp_path) -> None:
    design = {"block_seeds": 4, "spending": [0.02, 0.03], "stop_when_decided": [2, 4, 5]}
    study = read_study(REPO, [_study_config(tmp_path, design=design, train_seeds=list(range(100, 108)))])
    assert study.design == Design(block_seeds=4, spending=(0.02, 0.03), stop_claims=(2, 4, 5))
    assert study.look == 2
    with pytest.raises(UserError, match=r"config.train_seeds: 6 training seeds is not a look of this design"):
        read_study(REPO, [_study_config(tmp_path, design=design, train_seeds=list(range(100, 106)))])
    with pytest.raises(UserError, match=r"config.train_seeds = \[101, 100, 102, 103\] is not allowed with a design: "
                                        "its blocks are taken in increasing seed order"):
        read_study(REPO, [_study_config(tmp_path, design=design, train_seeds=[101, 100, 102, 103])])
    with pytest.raises(UserError, match=r"config.design.spending = \[0.02, 0.04\] sums to 0.06"):
        read_study(REPO, [_study_config(tmp_path, design={**design, "spending": [0.02, 0.04]},
                                        train_seeds=list(range(100, 104)))])


# ---- looks -----------------------------------------------------------------------------------

def test_one_look_is_the_plain_holm_family_of_the_five_tests() -> None:
    data = _study(10, np.random.default_rng(1))
    looks = sequential.run_looks(data, Design(block_seeds=10), n_permutations=999)
    _, adjusted, codes = claims.verdict_codes(claim_tests.run_tests(data, 999, 0))
    np.testing.assert_array_equal(looks.codes, codes)
    np.testing.assert_allclose(looks.adjusted[0], adjusted)
    assert looks.codes[4] == 1 and (looks.decided_at == np.where(codes != 0, 1, 0)).all()


def test_a_claim_decided_at_a_look_keeps_its_verdict_and_leaves_the_later_families() -> None:
    rng = np.random.default_rng(2)
    first, second = _study(10, rng), _study(10, rng, positive_shift=0.0)  # the effect gone in block 2
    data = StudyArrays(CELLS, *(np.concatenate([getattr(first, name), getattr(second, name)], axis=-1)
                                for name in ("successes", "trials", "auc", "time")))
    design = Design(block_seeds=10, spending=(0.02, 0.03), stop_claims=(1, 2, 3, 4, 5))
    looks = sequential.run_looks(data, design)  # 2^10 patterns: exact
    assert looks.codes[4] == 1 and looks.decided_at[4] == 1
    # Look 2's family holds the four claims still open: Holm over their p-values alone.
    tests = looks.results[1]
    open_p = np.array([sequential.two_sided(test.p_support, test.p_contradict) for test in tests[:4]])
    np.testing.assert_allclose(looks.adjusted[1, :4], stats.holm(open_p))
    assert np.isnan(looks.adjusted[1, 4])
    assert looks.stopped_at == 2  # the cap: claims 1-4 stay open


def test_the_study_stops_at_the_first_look_that_decides_every_stopping_claim() -> None:
    data = _study(20, np.random.default_rng(3))
    design = Design(block_seeds=10, spending=(0.02, 0.03), stop_claims=(5,))
    looks = sequential.run_looks(data, design)
    assert looks.stopped_at == 1 and looks.decided_at[4] == 1
    # Nothing is decided after the stop, although look 2 still runs its tests.
    assert (looks.decided_at <= 1).all()


def test_check_claims_reports_each_verdicts_look_and_level() -> None:
    data = _study(20, np.random.default_rng(4))
    rows = []
    for c, cell in enumerate(CELLS):
        for s in range(20):
            rows.append({"cell": cell.label, "train_seed": 100 + s, "test_episodes": 500,
                         "test_successes": data.successes[c, s], "auc_test_success": data.auc[c, s],
                         "episodes_to_50": data.time[c, s], "realised_pressure": claim_tests.pressure(cell)})
    import pandas as pd

    table = claims.check_claims(pd.DataFrame(rows),
                                design=Design(block_seeds=10, spending=(0.02, 0.03), stop_claims=(5,)))
    row = table.set_index("claim").loc[5]
    assert (row["verdict"], row["look"], row["alpha"]) == ("supported", 1, 0.02)
    assert row["note"].endswith("decided at look 1 of 2")
    assert list(table.columns[8:11]) == ["p_adjusted", "look", "alpha"]


# ---- the design's operating characteristics --------------------------------------------------

def test_a_designs_false_verdicts_over_all_looks_stay_within_its_level() -> None:
    design = Design(block_seeds=8, spending=(0.02, 0.03), stop_claims=(2, 4, 5))
    rates = design_calibration.calibrate_design(simulate.SHAPES["study"], design, simulate.NULL_SCENARIOS[0], 600,
                                                seed=5, n_permutations=999)
    bound = float(__import__("scipy.stats").stats.binom.ppf(0.999, 600, ALPHA)) / 600
    assert rates.any_false <= bound and (rates.false <= bound).all()
    # No claim decided: every study runs to the cap.
    assert rates.stopped_by_look.tolist() == [pytest.approx(rates.stopped_by_look[0]), 1.0]
    assert rates.expected_blocks == pytest.approx(2 - rates.stopped_by_look[0])


def test_expected_blocks_count_the_looks_a_study_reaches() -> None:
    design = Design(block_seeds=10, spending=(0.02, 0.03), stop_claims=(5,))
    rates = design_calibration.calibrate_design(simulate.SHAPES["study"], design,
                                                simulate.effect_scenario(5, 2.0), 200, seed=6, n_permutations=9999)
    assert rates.stopped_by_look[0] > 0.5  # a large effect stops most studies at the first look
    assert rates.expected_blocks == pytest.approx(1 + (1 - rates.stopped_by_look[0]))
    assert (np.diff(rates.supported_by_look, axis=0) >= 0).all()  # verdicts only accumulate
    assert (np.diff(rates.contradicted_by_look, axis=0) >= 0).all()
    assert (rates.supported_by_look + rates.contradicted_by_look <= 1).all()
    # Claim 5 alone stops the study, so it is decided by a look exactly where the study stopped.
    np.testing.assert_allclose(rates.all_decided_by_look[0], rates.stopped_by_look[0])
    assert (rates.all_decided_by_look >= rates.all_supported_by_look).all()


# ---- status --------------------------------------------------------------------------------

def _claims_rows(verdicts: dict[int, str], look: int = 1, alpha: float = 0.02, p: str = "0.001") -> str:
    """A claims.csv whose decided claims have the p-values and level that make their verdicts
    (`p`: the smaller one-sided p-value, on the verdict's side)."""
    lines = ["claim,p_support,p_contradict,p_value,p_adjusted,look,alpha,verdict"]
    for claim in range(1, 6):
        verdict = verdicts.get(claim, "inconclusive")
        small, large = (p, "0.9") if verdict != "contradicted" else ("0.9", p)
        two_sided = min(1.0, 2 * float(p)) if verdict != "inconclusive" else 0.5
        adjusted = two_sided * (1 if verdict != "inconclusive" else 2)
        lines.append(f"{claim},{small},{large},{two_sided!r},{adjusted!r},{look},{alpha},{verdict}")
    return "\n".join(lines) + "\n"


def test_status_says_the_look_and_what_comes_next(tmp_path) -> None:
    design = {"block_seeds": 4, "spending": [0.02, 0.03], "stop_when_decided": [2, 4, 5]}
    study = read_study(REPO, [_study_config(tmp_path, design=design, train_seeds=list(range(100, 104)))])
    finished = [{"state": "finished"}] * (len(study.cells) * len(study.train_seeds))
    assert look_line(tmp_path, study, finished) == (
        "design: look 1 of 2 (4 of 8 training seeds, level 0.02 at this look); "
        "its claims are tested when every training of this look is evaluated")
    claims_csv = tmp_path / "results" / study.run / "claims.csv"
    claims_csv.parent.mkdir(parents=True)
    claims_csv.write_text(_claims_rows({2: "supported", 5: "contradicted"}))
    assert look_line(tmp_path, study, finished).endswith(
        "claim 2 supported, claim 5 contradicted: the next look trains seeds 104-107 (add them to train_seeds)")
    claims_csv.write_text(_claims_rows({2: "supported", 4: "supported", 5: "supported"}))
    assert look_line(tmp_path, study, finished).endswith(
        "claim 2 supported, claim 4 supported, claim 5 supported: the study stops here")
    claims_csv.write_text("not a claims table")
    assert look_line(tmp_path, study, finished).endswith(
        "its claims are tested when every training of this look is evaluated")


def test_status_believes_no_verdict_that_its_p_values_or_trainings_do_not_make(tmp_path) -> None:
    """A hand-edited claims.csv: claims 2, 4, 5 supported beside p 0.9, or with no training
    finished, does not stop the study."""
    design = {"block_seeds": 4, "spending": [0.02, 0.03], "stop_when_decided": [2, 4, 5]}
    study = read_study(REPO, [_study_config(tmp_path, design=design, train_seeds=list(range(100, 104)))])
    count = len(study.cells) * len(study.train_seeds)
    finished = [{"state": "finished"}] * count
    claims_csv = tmp_path / "results" / study.run / "claims.csv"
    claims_csv.parent.mkdir(parents=True)
    rebuild = f"; rebuild it: rerun your snakemake command with --forcerun results/{study.run}/claims.csv"
    for p, problem in (("0.45", "claim 2 is supported beside p_adjusted 0.9, above its level 0.02"),):
        claims_csv.write_text(_claims_rows({2: "supported", 4: "supported", 5: "supported"}, p=p))
        assert look_line(tmp_path, study, finished).endswith(
            f"results/{study.run}/claims.csv is not believed: {problem}{rebuild}")
    claims_csv.write_text(_claims_rows({2: "supported"}, alpha=0.05))
    assert "claim 2 is supported at level 0.05 at look 1, not the design's level there" in look_line(
        tmp_path, study, finished)
    claims_csv.write_text(_claims_rows({2: "supported"}).replace("2,0.001,0.9", "2,0.9,0.001"))
    assert "claim 2 is supported where its smaller one-sided p-value is on the other side" in look_line(
        tmp_path, study, finished)
    claims_csv.write_text(_claims_rows({2: "supported"}).replace("2,0.001,0.9,0.002,0.002", "2,0.001,0.9,0.002,0.001"))
    assert "claim 2 has p_value 0.002 and p_adjusted 0.001, which its one-sided p-values" in look_line(
        tmp_path, study, finished)
    claims_csv.write_text(_claims_rows({2: "supported", 4: "supported", 5: "supported"}))
    assert look_line(tmp_path, study).endswith(  # the trainings as they are: none
        f"results/{study.run}/claims.csv is not believed: it decides claims 2, 4, 5 while {count} of {count} "
        "trainings of this look are not finished and checked; its claims are tested when every training of this "
        "look is evaluated")


def test_every_verdict_decide_gives_is_believed_as_claims_csv_rounds_it() -> None:
    """claims.csv holds 6 decimals: the check allows that rounding, never a wrong verdict."""
    from bonus_her.analysis.sequential import decide
    from bonus_her.study.status import verdict_problem

    rng = np.random.default_rng(7)
    levels = (0.01, 1 / 60, 0.0233333)
    checked = 0
    for _ in range(2000):
        p_support, p_contradict = rng.uniform(0, 0.02, 5) ** rng.uniform(0.5, 3), rng.uniform(0, 1, 5)
        flip = rng.random(5) < 0.5
        p_support, p_contradict = np.where(flip, p_contradict, p_support), np.where(flip, p_support, p_contradict)
        look = int(rng.integers(1, 4))
        adjusted, codes = decide(p_support, p_contradict, levels[look - 1])
        for index in np.flatnonzero(codes):
            row = {"claim": index + 1, "verdict": "supported" if codes[index] == 1 else "contradicted",
                   "p_support": f"{p_support[index]:.6f}", "p_contradict": f"{p_contradict[index]:.6f}",
                   "p_value": f"{min(1.0, 2 * min(p_support[index], p_contradict[index])):.6f}",
                   "p_adjusted": f"{adjusted[index]:.6f}", "look": str(look), "alpha": f"{levels[look - 1]:.6f}"}
            assert verdict_problem(row, levels) is None, row
            checked += 1
    assert checked > 1000


@pytest.mark.slow  # 104 candidate scenarios of 200 studies each
def test_the_fitted_reference_ends_at_the_pilots_measured_success() -> None:
    """The pilot's reference, fitted: its synthetic runs' median final success (the curve's
    last point, before the test episodes' noise) is the pilot's measured one, expit of its
    mean logit success (0.60), whatever the time constant the fit picks."""
    spread = json.loads((REPO / "validation" / "study" / "study-pilot-spread.json").read_text())
    measured = next(row for row in spread["spreads"] if row["cell"] == "100:0:REF" and row["quantity"] == "logit success")
    shape = simulate.SHAPES["study"]
    fitted = design_calibration.fitted_scenario(spread, shape)
    plateau, tau = simulate._runs(shape, fitted, (1, len(shape.cells), 20_000), np.random.default_rng(3))
    final = simulate._curve(plateau, tau, np.arange(1, shape.epochs + 1), fitted.curve)[0, ..., -1]
    reference = shape.cells.index(Cell(100, 0, "REF"))
    assert np.median(final[reference]) == pytest.approx(1 / (1 + np.exp(-measured["mean"])), abs=0.01)


@pytest.mark.slow  # 104 candidate scenarios of 200 studies each
def test_a_fitted_scenario_takes_the_measured_spread_and_recovers_the_curves_time_and_speed() -> None:
    shape = simulate.SHAPES["study"]
    truth = simulate.Scenario("truth", success=0.3, seed_sd=0.9, curve="logistic", time_constant=0.4, speed_sd=0.3)
    data = simulate.draw_studies(shape, truth, 400, np.random.default_rng(7))
    pooled, fraction = design_calibration._log_time_summary(data, shape)
    measured = {"seeds": 4,
                "spreads": [{"cell": "100:0:REF", "quantity": "logit success", "mean": float(np.log(0.3 / 0.7)), "sd": 0.9,
                             "seeds": 4},
                            {"cell": "100:0:REF", "quantity": "log episodes to 50%", "sd": pooled}],
                "correlation_lower_bound": {"logit success": -0.2}, "test_seeds": {"logit_sd": 0.15},
                "reference_log_time_fraction": fraction}
    fitted = design_calibration.fitted_scenario(measured, shape)
    assert (fitted.success, fitted.seed_sd, fitted.shared, fitted.test_seed_sd) == (pytest.approx(0.3), 0.9, 0.0, 0.15)
    assert fitted.curve == "logistic" and fitted.name == "the pilot's spread (4 reference seeds)"
    # The reference alone carries the speed spread (one cell of a study's 8 seeds), so the grid
    # step of the speed sd is within the fit's noise; the time constant is pinned by the mean.
    assert fitted.time_constant == 0.4
    assert fitted.speed_sd in (0.2, 0.3, 0.4), fitted.speed_sd
