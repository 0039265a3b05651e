"""The check of the bonus rule: expected values by hand, recorded totals that follow the rule
(not flagged) or break it (flagged), and a real trainer whose replay is deliberately broken."""

from __future__ import annotations

import csv
from dataclasses import asdict, replace
from importlib import resources

import numpy as np
import pandas as pd
import pytest

from bonus_her.agent import replay
from bonus_her.agent.reward import stage_matches
from bonus_her.analysis import aggregate, reward_check
from bonus_her.common.errors import UserError
from bonus_her.study.cells import Cell
from bonus_her.training.train import Trainer

STEPS = {"NG": 40_000, "G": 8_000}
REPLAYED = {("original", "NG"): 30_000, ("original", "G"): 6_000, ("relabelled", "NG"): 20_000,
            ("relabelled", "G"): 100_000}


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
    assert reward_check.expected_per_step(Cell.parse(label), stage, "relabelled") == reward_check.STAGE_REWARD[stage]


def _grid_cells() -> list[Cell]:
    text = resources.files("bonus_her").joinpath("data/paper_grid.csv").read_text()
    return [Cell(int(p), int(row["bonus"]), row["stage"])
            for row in csv.DictReader(text.splitlines()) for p in row["probabilities"].split()]


def _stage_rewards(cells: list[Cell], seeds: int = 2, seed: int = 3) -> pd.DataFrame:
    """Rollout and replay totals drawn as the rule says."""
    rng = np.random.default_rng(seed)
    rows = []
    for cell in cells:
        draw = 1 - cell.probability / 100
        columns = {"cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage}
        for train_seed in range(seeds):
            for stage, steps in STEPS.items():
                applied = int(rng.binomial(steps, reward_check.expected_bonus_rate(cell, stage)))
                rows.append({**columns, "train_seed": train_seed, "source": "rollout", "goal": "original",
                             "stage": stage, "steps": steps, "bonus_steps": applied, "drawn_steps": np.nan,
                             "reward_sum": reward_check.STAGE_REWARD[stage] * steps + cell.bonus * applied})
            for (goal, stage), transitions in REPLAYED.items():
                drawn = int(rng.binomial(transitions, draw))
                applied = drawn if reward_check.expected_bonus_rate(cell, stage, goal) > 0 and cell.bonus else 0
                rows.append({**columns, "train_seed": train_seed, "source": "replay", "goal": goal, "stage": stage,
                             "steps": transitions, "bonus_steps": applied, "drawn_steps": drawn,
                             "reward_sum": reward_check.STAGE_REWARD[stage] * transitions + cell.bonus * applied})
    return pd.DataFrame(rows)


def _row(check: pd.DataFrame, cell: str, source: str, goal: str, stage: str) -> pd.Series:
    return check.set_index(["cell", "source", "goal", "stage"]).loc[(cell, source, goal, stage)]


def _flagged(check: pd.DataFrame) -> set[tuple[str, ...]]:
    return set(map(tuple, check.loc[check["flagged"], ["cell", "source", "goal", "stage"]].values.tolist()))


def test_totals_that_follow_the_rule_are_not_flagged() -> None:
    check = reward_check.build_reward_check(_stage_rewards(_grid_cells()))
    assert list(check.columns) == list(reward_check.CHECK_COLUMNS)
    assert len(check) == 6 * 76
    assert not check["flagged"].any()
    assert (check["rate_z"].abs().fillna(0) <= reward_check.Z_LIMIT).all()
    assert np.allclose(check["measured_per_step"], check["expected_per_step"], atol=0.2)


def test_rows_are_pooled_over_seeds_cells_in_input_order_the_rest_fixed() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-5:NG"), Cell.parse("100:0:REF")], seeds=3)
    check = reward_check.build_reward_check(stage_rewards.iloc[::-1])
    assert check[["cell", "source", "goal", "stage"]].values.tolist()[:7] == [
        ["100:0:REF", "rollout", "original", "NG"], ["100:0:REF", "rollout", "original", "G"],
        ["100:0:REF", "replay", "original", "NG"], ["100:0:REF", "replay", "original", "G"],
        ["100:0:REF", "replay", "relabelled", "NG"], ["100:0:REF", "replay", "relabelled", "G"],
        ["50:-5:NG", "rollout", "original", "NG"],
    ]
    first = stage_rewards[(stage_rewards["cell"] == "100:0:REF") & (stage_rewards["source"] == "replay")
                          & (stage_rewards["goal"] == "original") & (stage_rewards["stage"] == "NG")]
    row = _row(check, "100:0:REF", "replay", "original", "NG")
    assert row["steps"] == 3 * REPLAYED["original", "NG"] == first["steps"].sum()
    assert row["expected_bonus_steps"] == 0 and row["drawn_rate"] == 0


def test_the_replayed_bonus_count_must_match_the_stored_draws_exactly() -> None:
    check = reward_check.build_reward_check(_stage_rewards([Cell.parse("50:-5:NG")], seeds=1))
    row = _row(check, "50:-5:NG", "replay", "original", "NG")
    assert row["bonus_steps"] == row["expected_bonus_steps"] and row["expected_bonus_steps"] > 0
    assert _row(check, "50:-5:NG", "replay", "original", "G")["expected_bonus_steps"] == 0


def test_a_bonus_on_relabelled_transitions_is_flagged() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-5:B")], seeds=1)
    relabelled = stage_rewards["goal"] == "relabelled"
    stage_rewards.loc[relabelled, "bonus_steps"] = stage_rewards.loc[relabelled, "drawn_steps"]
    stage_rewards.loc[relabelled, "reward_sum"] += -5.0 * stage_rewards.loc[relabelled, "drawn_steps"]
    assert _flagged(reward_check.build_reward_check(stage_rewards)) == {
        ("50:-5:B", "replay", "relabelled", "NG"), ("50:-5:B", "replay", "relabelled", "G")}


def test_a_bonus_from_another_step_than_the_stored_draw_is_flagged() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-5:NG")], seeds=1)
    row = (stage_rewards["goal"] == "original") & (stage_rewards["stage"] == "NG") & (stage_rewards["source"] == "replay")
    # Same rate (the draws are independent), but not the transitions' own draws.
    stage_rewards.loc[row, "bonus_steps"] -= 7
    stage_rewards.loc[row, "reward_sum"] += 35.0
    check = reward_check.build_reward_check(stage_rewards)
    assert _flagged(check) == {("50:-5:NG", "replay", "original", "NG")}
    assert abs(_row(check, "50:-5:NG", "replay", "original", "NG")["rate_z"]) < reward_check.Z_LIMIT


def test_stored_draws_that_never_fire_are_flagged_by_the_drawn_rate() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-1:B")], seeds=1)
    replayed = stage_rewards["source"] == "replay"
    stage_rewards.loc[replayed, "reward_sum"] -= -1.0 * stage_rewards.loc[replayed, "bonus_steps"]
    stage_rewards.loc[replayed, ["bonus_steps", "drawn_steps"]] = 0
    check = reward_check.build_reward_check(stage_rewards)
    assert len(_flagged(check)) == 4 and (check.loc[check["source"] == "replay", "rate_z"] < -reward_check.Z_LIMIT).all()


def test_a_wrong_bonus_size_breaks_the_reward_identity() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-1:B"), Cell.parse("0:-5:NG")], seeds=1)
    row = (stage_rewards["cell"] == "50:-1:B") & (stage_rewards["source"] == "rollout")
    stage_rewards.loc[row, "reward_sum"] -= stage_rewards.loc[row, "bonus_steps"]  # -2 added, not -1
    check = reward_check.build_reward_check(stage_rewards)
    assert _flagged(check) == {("50:-1:B", "rollout", "original", "NG"), ("50:-1:B", "rollout", "original", "G")}
    assert _row(check, "50:-1:B", "rollout", "original", "NG")["reward_residual"] == pytest.approx(-0.5, abs=0.01)


def test_a_bonus_on_the_wrong_stage_is_flagged() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-5:NG")], seeds=1)
    wrong = (stage_rewards["stage"] == "G") & (stage_rewards["source"] == "rollout")
    stage_rewards.loc[wrong, "bonus_steps"] = 100
    stage_rewards.loc[wrong, "reward_sum"] = -5.0 * 100
    check = reward_check.build_reward_check(stage_rewards)
    assert _flagged(check) == {("50:-5:NG", "rollout", "original", "G")}
    assert _row(check, "50:-5:NG", "rollout", "original", "G")["expected_bonus_steps"] == 0


def test_a_bonus_drawn_too_often_is_flagged_by_its_rate() -> None:
    stage_rewards = _stage_rewards([Cell.parse("90:-1:NG")], seeds=1)
    ng = (stage_rewards["stage"] == "NG") & (stage_rewards["source"] == "rollout")
    steps = int(stage_rewards.loc[ng, "steps"].iloc[0])
    stage_rewards.loc[ng, "bonus_steps"] = int(0.2 * steps)  # rate 0.2 where the rule gives 0.1
    stage_rewards.loc[ng, "reward_sum"] = -steps - 0.2 * steps
    row = _row(reward_check.build_reward_check(stage_rewards), "90:-1:NG", "rollout", "original", "NG")
    assert row["flagged"] and row["rate_z"] > reward_check.Z_LIMIT and row["reward_residual"] == pytest.approx(0)


def test_deterministic_rows_are_checked_exactly() -> None:
    check = reward_check.build_reward_check(_stage_rewards([Cell.parse("0:-1:G"), Cell.parse("100:0:REF")]))
    assert not check["flagged"].any() and check["rate_z"].isna().all()
    row = _row(check, "0:-1:G", "rollout", "original", "G")
    assert row["measured_per_step"] == -1.0 and row["expected_bonus_steps"] == row["steps"]


def test_a_stage_without_steps_is_not_flagged() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:+1:G")], seeds=1)
    goal = stage_rewards["stage"] == "G"
    stage_rewards.loc[goal, ["steps", "reward_sum", "bonus_steps", "drawn_steps"]] = 0
    stage_rewards.loc[goal & (stage_rewards["source"] == "rollout"), "drawn_steps"] = np.nan
    check = reward_check.build_reward_check(stage_rewards)
    row = _row(check, "50:+1:G", "rollout", "original", "G")
    assert np.isnan(row["measured_per_step"]) and np.isnan(row["rate_z"]) and not row["flagged"]
    assert row["expected_per_step"] == 0.5 and not check["flagged"].any()


def test_the_check_is_the_same_twice() -> None:
    stage_rewards = _stage_rewards(_grid_cells()[:10])
    pd.testing.assert_frame_equal(reward_check.build_reward_check(stage_rewards),
                                  reward_check.build_reward_check(stage_rewards))


def test_bad_input_is_refused_with_its_reason() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-1:B")], seeds=1)
    with pytest.raises(UserError, match="unknown stage"):
        reward_check.build_reward_check(stage_rewards.assign(stage="X"))
    with pytest.raises(UserError, match="unknown source"):
        reward_check.build_reward_check(stage_rewards.assign(source="buffer"))
    with pytest.raises(UserError, match="bonus_steps <= steps"):
        reward_check.build_reward_check(stage_rewards.assign(bonus_steps=10**9))
    with pytest.raises(UserError, match="drawn_steps"):
        reward_check.build_reward_check(stage_rewards.assign(drawn_steps=np.nan))
    with pytest.raises(UserError, match="reward_sum"):
        reward_check.build_reward_check(stage_rewards.drop(columns="reward_sum"))


# ---- a real trainer, with its replay intact or broken on purpose --------------------------

CELL = Cell.parse("50:-5:B")  # covers both stages, so relabelled transitions could wrongly get it
# +1 on a failing step gives the reward of a reached goal: the stage must come from the
# original reward, not the training one.
SIGN_FLIP = Cell.parse("50:+1:NG")


def _check_of_training(tiny_config, cell: Cell = CELL, seed: int = 3) -> pd.DataFrame:
    """Train a few cycles, then the reward check of the totals, as aggregate reads train.json."""
    trainer = Trainer(cell, tiny_config, seed)
    trainer.run(None, open("/dev/null", "w"))
    summary = {"stage_rewards": {stage: asdict(totals) for stage, totals in trainer.progress.stages.items()},
               "replay_rewards": {key: asdict(totals) for key, totals in trainer.progress.replay.items()}}
    runs = aggregate.Runs([{"cell": cell.label, "seed": seed, **summary}])
    return reward_check.build_reward_check(aggregate.collect_stage_rewards(runs))


@pytest.mark.slow
@pytest.mark.parametrize("cell", [CELL, SIGN_FLIP], ids=str)
def test_a_real_training_passes_the_check(tiny_config, cell: Cell) -> None:
    check = _check_of_training(tiny_config, cell)
    assert not check["flagged"].any()
    replayed = check[check["source"] == "replay"]
    assert replayed["steps"].sum() == tiny_config.total_cycles * tiny_config.n_batches * tiny_config.batch_size * 2
    assert (replayed.loc[replayed["goal"] == "relabelled", "bonus_steps"] == 0).all()


@pytest.mark.slow
def test_a_bonus_on_relabelled_transitions_in_training_is_flagged(tiny_config, monkeypatch) -> None:
    honest = replay.her_transitions

    def also_relabelled(episodes, indices, reward_function, cell):
        batch = honest(episodes, indices, reward_function, cell)
        drawn = episodes.bonus_drawn[indices.episode, indices.t] & stage_matches(batch.original_reward, cell.stage)
        return replace(batch, reward=np.where(batch.relabelled & drawn, batch.reward + cell.bonus, batch.reward))

    monkeypatch.setattr(replay, "her_transitions", also_relabelled)
    flagged = _flagged(_check_of_training(tiny_config))
    assert ("50:-5:B", "replay", "relabelled", "G") in flagged
    assert all(source == "replay" and goal == "relabelled" for _, source, goal, _ in flagged)


@pytest.mark.slow
def test_a_bonus_draw_off_by_one_step_in_training_is_flagged(tiny_config, monkeypatch) -> None:
    honest = replay.her_transitions

    def off_by_one(episodes, indices, reward_function, cell):
        # bonus_drawn[rows, t - 1] in place of bonus_drawn[rows, t]: same rate, wrong steps.
        shifted = replace(episodes, bonus_drawn=np.roll(episodes.bonus_drawn, 1, axis=1))
        batch = honest(shifted, indices, reward_function, cell)
        return replace(batch, obs=episodes.obs[indices.episode, indices.t])

    monkeypatch.setattr(replay, "her_transitions", off_by_one)
    check = _check_of_training(tiny_config)
    assert ("50:-5:B", "replay", "original", "NG") in _flagged(check)
    assert not check.loc[check["source"] == "rollout", "flagged"].any()
