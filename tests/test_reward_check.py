"""The analytic check of the bonus rule: expected values by hand, and recorded stage rewards
that follow the rule (not flagged) or break it (flagged)."""

from __future__ import annotations

import csv
from importlib import resources

import numpy as np
import pandas as pd
import pytest

from bonus_her import reward_check
from bonus_her.cells import Cell
from bonus_her.errors import UserError

STEPS = {"NG": 40_000, "G": 8_000}


@pytest.mark.parametrize(
    ("label", "stage", "expected"),
    [
        ("0:-1:G", "G", -1.0), ("0:-1:G", "NG", -1.0),
        ("50:+1:NG", "NG", -0.5), ("50:+1:NG", "G", 0.0),
        ("0:+1:NG", "NG", 0.0), ("90:-15:NG", "NG", -2.5), ("90:-15:NG", "G", 0.0),
        ("30:-5:B", "NG", -4.5), ("30:-5:B", "G", -3.5), ("0:+10:G", "G", 10.0),
        ("100:0:REF", "NG", -1.0), ("100:0:REF", "G", 0.0),
    ],
)
def test_expected_reward_per_step_by_hand(label: str, stage: str, expected: float) -> None:
    assert reward_check.expected_per_step(Cell.parse(label), stage) == pytest.approx(expected)


def _grid_cells() -> list[Cell]:
    text = resources.files("bonus_her").joinpath("data/paper_grid.csv").read_text()
    return [Cell(int(p), int(row["bonus"]), row["stage"])
            for row in csv.DictReader(text.splitlines()) for p in row["probabilities"].split()]


def _stage_rewards(cells: list[Cell], seeds: int = 2, bonus_of: dict[str, int] | None = None,
                   seed: int = 3) -> pd.DataFrame:
    """Stage totals drawn as the rule says: each step of a matching stage gets the bonus with
    probability 1 - P/100. bonus_of overrides the bonus actually added, to fake a bug."""
    rng = np.random.default_rng(seed)
    rows = []
    for cell in cells:
        added = (bonus_of or {}).get(cell.label, cell.bonus)
        for train_seed in range(seeds):
            for stage, steps in STEPS.items():
                rate = reward_check.expected_bonus_rate(cell, stage)
                applied = int(rng.binomial(steps, rate))
                rows.append({
                    "cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage,
                    "train_seed": train_seed, "stage": stage, "steps": steps,
                    "reward_sum": float(reward_check.STAGE_REWARD[stage] * steps + added * applied),
                    "bonus_steps": applied,
                })
    return pd.DataFrame(rows)


def test_stage_rewards_that_follow_the_rule_are_not_flagged() -> None:
    check = reward_check.build_reward_check(_stage_rewards(_grid_cells()))
    assert list(check.columns) == list(reward_check.CHECK_COLUMNS)
    assert len(check) == 2 * 76
    assert not check["flagged"].any()
    assert (check["z"].abs() <= reward_check.Z_LIMIT).all()
    assert np.allclose(check["measured_per_step"], check["expected_per_step"], atol=0.2)


def test_rows_are_pooled_over_seeds_in_input_order() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-5:NG"), Cell.parse("100:0:REF")], seeds=3)
    check = reward_check.build_reward_check(stage_rewards)
    assert check[["cell", "stage"]].values.tolist() == [
        ["50:-5:NG", "NG"], ["50:-5:NG", "G"], ["100:0:REF", "NG"], ["100:0:REF", "G"],
    ]
    assert check["steps"].tolist() == [3 * STEPS["NG"], 3 * STEPS["G"]] * 2
    first = stage_rewards[(stage_rewards["cell"] == "50:-5:NG") & (stage_rewards["stage"] == "NG")]
    assert check.loc[0, "measured_per_step"] == pytest.approx(first["reward_sum"].sum() / first["steps"].sum())
    assert check.loc[0, "bonus_rate"] == pytest.approx(first["bonus_steps"].sum() / first["steps"].sum())
    assert check.loc[0, "expected_bonus_rate"] == 0.5 and check.loc[1, "expected_bonus_rate"] == 0.0


def test_deterministic_rows_have_z_zero_when_exact() -> None:
    check = reward_check.build_reward_check(_stage_rewards([Cell.parse("0:-1:G"), Cell.parse("100:0:REF")]))
    assert (check["z"] == 0).all() and not check["flagged"].any()
    assert check.set_index(["cell", "stage"]).loc[("0:-1:G", "G"), "measured_per_step"] == -1.0


def test_a_wrong_bonus_size_is_flagged() -> None:
    cells = [Cell.parse("50:-1:B"), Cell.parse("0:-5:NG"), Cell.parse("30:+1:G")]
    check = reward_check.build_reward_check(_stage_rewards(cells, bonus_of={"50:-1:B": -2, "0:-5:NG": -4}))
    flagged = set(map(tuple, check.loc[check["flagged"], ["cell", "stage"]].values.tolist()))
    assert flagged == {("50:-1:B", "NG"), ("50:-1:B", "G"), ("0:-5:NG", "NG")}
    row = check.set_index(["cell", "stage"]).loc[("0:-5:NG", "NG")]
    assert np.isinf(row["z"]) and row["deviation"] == pytest.approx(1.0)


def test_a_bonus_on_the_wrong_stage_is_flagged() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-5:NG")])
    wrong = stage_rewards["stage"] == "G"
    stage_rewards.loc[wrong, "bonus_steps"] = 100
    stage_rewards.loc[wrong, "reward_sum"] = -5.0 * 100
    check = reward_check.build_reward_check(stage_rewards).set_index("stage")
    assert bool(check.loc["G", "flagged"]) and not bool(check.loc["NG", "flagged"])
    assert check.loc["G", "z"] == -np.inf


def test_a_bonus_rate_off_the_rule_is_flagged_even_with_matching_rewards() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-1:NG")], seeds=1)
    stage_rewards.loc[stage_rewards["stage"] == "G", "bonus_steps"] = 10  # counted, but no reward change
    check = reward_check.build_reward_check(stage_rewards).set_index("stage")
    assert check.loc["G", "z"] == 0 and bool(check.loc["G", "flagged"])


def test_a_bonus_drawn_too_often_is_flagged() -> None:
    stage_rewards = _stage_rewards([Cell.parse("90:-1:NG")], seeds=1)
    ng = stage_rewards["stage"] == "NG"
    steps = int(stage_rewards.loc[ng, "steps"].iloc[0])
    stage_rewards.loc[ng, "bonus_steps"] = int(0.2 * steps)  # rate 0.2 where the rule gives 0.1
    stage_rewards.loc[ng, "reward_sum"] = -steps - 0.2 * steps
    row = reward_check.build_reward_check(stage_rewards).set_index("stage").loc["NG"]
    assert row["flagged"] and row["z"] < -reward_check.Z_LIMIT and row["rate_z"] > reward_check.Z_LIMIT


def test_a_stage_without_steps_is_not_flagged() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:+1:G")], seeds=1)
    goal = stage_rewards["stage"] == "G"
    stage_rewards.loc[goal, ["steps", "reward_sum", "bonus_steps"]] = 0
    row = reward_check.build_reward_check(stage_rewards).set_index("stage").loc["G"]
    assert np.isnan(row["measured_per_step"]) and np.isnan(row["z"]) and not row["flagged"]
    assert row["expected_per_step"] == 0.5


def test_the_check_is_the_same_twice() -> None:
    stage_rewards = _stage_rewards(_grid_cells()[:10])
    pd.testing.assert_frame_equal(reward_check.build_reward_check(stage_rewards),
                                  reward_check.build_reward_check(stage_rewards))


def test_bad_input_is_refused_with_its_reason() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-1:B")], seeds=1)
    with pytest.raises(UserError, match="unknown stage"):
        reward_check.build_reward_check(stage_rewards.assign(stage="X"))
    with pytest.raises(UserError, match="bonus_steps <= steps"):
        reward_check.build_reward_check(stage_rewards.assign(bonus_steps=10**9))
    with pytest.raises(UserError, match="reward_sum"):
        reward_check.build_reward_check(stage_rewards.drop(columns="reward_sum"))
