"""The mechanism study's hypothesis tests (analysis.mechanism, `bonus-her mechanism`) on
synthetic per-seed tables: the contrasts exactly, a planted interaction found, the family's
error rate under the null simulated, and bad tables refused."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from bonus_her.analysis import mechanism
from bonus_her.analysis.mechanism import BONUS_CELLS, CLIP, FREE, REF, RUNS, SCALE_CLIP, SCALE_FREE
from bonus_her.cli import main
from bonus_her.common.errors import UserError

EPISODES = 500


def cells_of(role: str) -> tuple[str, ...]:
    return (REF, *BONUS_CELLS) if role in (CLIP, FREE) else (REF,)


def frames_from(logits: dict[tuple[str, str], np.ndarray]) -> dict[str, pd.DataFrame]:
    """Per-run seeds tables whose successes give (nearly) the wanted logits per seed."""
    frames = {}
    for role in RUNS:
        rows = []
        for cell in cells_of(role):
            for seed, y in enumerate(logits[(role, cell)]):
                successes = int(round(EPISODES / (1 + np.exp(-y))))
                rows.append({"cell": cell, "train_seed": 200 + seed, "test_successes": successes,
                             "test_episodes": EPISODES})
        frames[role] = pd.DataFrame(rows)
    return frames


def null_logits(rng: np.random.Generator, seeds: int, sd: float = 1.0) -> dict[tuple[str, str], np.ndarray]:
    return {(role, cell): rng.normal(-1.0, sd, seeds) for role in RUNS for cell in cells_of(role)}


def test_each_contrast_is_its_four_or_two_runs_exactly():
    rows = {role: [] for role in RUNS}
    successes = {}
    for index, (role, cell) in enumerate((role, cell) for role in RUNS for cell in cells_of(role)):
        successes[(role, cell)] = 10 + 5 * index
        rows[role].append({"cell": cell, "train_seed": 5, "test_successes": 10 + 5 * index, "test_episodes": 100})
    table = mechanism.logit_table({role: pd.DataFrame(rows[role]) for role in RUNS})
    y = {key: np.log((k + 0.5) / (100 - k + 0.5)) for key, k in successes.items()}
    expected = [y[(FREE, cell)] - y[(FREE, REF)] - y[(CLIP, cell)] + y[(CLIP, REF)] for cell in BONUS_CELLS]
    expected.append(y[(SCALE_FREE, REF)] - y[(FREE, REF)] - y[(SCALE_CLIP, REF)] + y[(CLIP, REF)])
    expected.append(y[(SCALE_FREE, REF)] - y[(FREE, REF)])
    np.testing.assert_allclose(mechanism.contrasts(table, [5])[:, 0], expected, rtol=0, atol=1e-12)


def test_the_empirical_logit_is_finite_at_none_and_every_success():
    assert np.all(np.isfinite(mechanism.empirical_logit(np.array([0, 100]), np.array([100, 100]))))
    assert mechanism.empirical_logit(np.array([50]), np.array([100]))[0] == 0.0


def test_a_planted_interaction_is_shown_and_the_absent_ones_are_not():
    rng = np.random.default_rng(3)
    logits = null_logits(rng, seeds=12, sd=0.3)
    logits[(FREE, "0:-10:NG")] = logits[(FREE, "0:-10:NG")] + 2.2  # the lower clip held this cell back
    tests = mechanism.hypothesis_tests(mechanism.logit_table(frames_from(logits))).set_index("hypothesis")
    assert tests.loc["H1", "verdict"] == "shown > 0"
    assert tests.loc["H1", "ci_low"] > 1.5 and tests.loc["H1", "ci_high"] < 3.0
    assert (tests.drop(index="H1")["verdict"] == "not shown").all()
    assert (tests["seeds"] == 12).all()


def test_the_family_wise_error_rate_under_the_null_is_at_most_alpha():
    """With no effect anywhere, a study that rejects any of the seven is an error; Holm keeps
    their share at or below 0.05 (0.045 measured here; seven unadjusted tests give 0.24)."""
    rng = np.random.default_rng(20261225)
    studies = 400
    errors = 0
    for _ in range(studies):
        tests = mechanism.hypothesis_tests(mechanism.logit_table(frames_from(null_logits(rng, seeds=10))))
        errors += bool((tests["verdict"] != "not shown").any())
    # 0.05 plus three binomial standard errors of 400 studies.
    assert errors / studies <= 0.05 + 3 * np.sqrt(0.05 * 0.95 / studies)


def test_a_seed_missing_from_one_run_leaves_only_the_tests_that_need_it():
    rng = np.random.default_rng(1)
    frames = frames_from(null_logits(rng, seeds=8))
    frames[SCALE_CLIP] = frames[SCALE_CLIP][frames[SCALE_CLIP]["train_seed"] != 203]
    tests = mechanism.hypothesis_tests(mechanism.logit_table(frames)).set_index("hypothesis")
    assert tests.loc["H6", "seeds"] == 7
    assert (tests.drop(index="H6")["seeds"] == 8).all()


def test_bad_tables_are_refused_with_what_is_wrong():
    rng = np.random.default_rng(2)
    frames = frames_from(null_logits(rng, seeds=4))
    with pytest.raises(UserError, match="missing: scale-free"):
        mechanism.logit_table({role: frame for role, frame in frames.items() if role != SCALE_FREE})
    twice = dict(frames, clip=pd.concat([frames[CLIP], frames[CLIP].head(1)]))
    with pytest.raises(UserError, match="mechanism run's seeds table lists 100:0:REF seed 200 more than once"):
        mechanism.logit_table(twice)
    impossible = frames[FREE].copy()
    impossible.loc[3, "test_successes"] = EPISODES + 1
    with pytest.raises(UserError, match=f"mechanism-noclip run's seeds table gives {impossible.loc[3, 'cell']} seed "
                                        f"{impossible.loc[3, 'train_seed']} {EPISODES + 1} successes in {EPISODES}"):
        mechanism.logit_table(dict(frames, free=impossible))
    with pytest.raises(UserError, match="lacks column.s. test_successes"):
        mechanism.logit_table(dict(frames, free=frames[FREE].drop(columns="test_successes")))


def test_the_command_writes_the_table_from_the_four_runs(tmp_path, capsys):
    frames = frames_from(null_logits(np.random.default_rng(4), seeds=6))
    assert main(["mechanism", "--root", str(tmp_path)]) == 2
    assert "mechanism/seeds.csv does not exist" in capsys.readouterr().err
    for role, run in RUNS.items():
        (tmp_path / "results" / run).mkdir(parents=True)
        frames[role].to_csv(tmp_path / "results" / run / "seeds.csv", index=False)
    assert main(["mechanism", "--root", str(tmp_path)]) == 0
    written = pd.read_csv(tmp_path / "results" / "mechanism" / "hypotheses.csv")
    assert list(written["hypothesis"]) == [f"H{index}" for index in range(1, 8)]
    assert "H7" in capsys.readouterr().out
