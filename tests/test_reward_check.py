"""The check of the bonus rule: expected values by hand, recorded totals that follow the rule
(not flagged) or break it (flagged), and a real trainer whose replay is deliberately broken."""

from __future__ import annotations

import csv
from dataclasses import asdict, replace
from importlib import resources

import numpy as np
import output_columns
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
# A schedule that gives those totals with 8 workers: 60 x 8 x 2 episodes of 50 steps are the
# 48,000 rollout steps, 60 x 8 x 5 x 65 the 156,000 replayed transitions (77% relabelled).
SCHEDULE = reward_check.ReplaySchedule(horizon=50, cycles=60, episodes_per_cycle=2, capacity=20_000,
                                       batches_per_cycle=5, batch_size=65, future_p=0.8)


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
    check = reward_check.build_reward_check(_stage_rewards(_grid_cells()), SCHEDULE)
    assert tuple(check.columns) == output_columns.REWARD_CHECK
    assert len(check) == 6 * 76
    assert not check["flagged"].any()
    assert (check["rate_z"].abs().fillna(0) <= reward_check.Z_LIMIT).all()
    assert np.allclose(check["measured_per_step"], check["expected_per_step"], atol=0.2)


def test_rows_are_pooled_over_seeds_cells_in_input_order_the_rest_fixed() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-5:NG"), Cell.parse("100:0:REF")], seeds=3)
    check = reward_check.build_reward_check(stage_rewards.iloc[::-1], SCHEDULE)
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
    check = reward_check.build_reward_check(_stage_rewards([Cell.parse("50:-5:NG")], seeds=1), SCHEDULE)
    row = _row(check, "50:-5:NG", "replay", "original", "NG")
    assert row["bonus_steps"] == row["expected_bonus_steps"] and row["expected_bonus_steps"] > 0
    assert _row(check, "50:-5:NG", "replay", "original", "G")["expected_bonus_steps"] == 0


def test_a_bonus_on_relabelled_transitions_is_flagged() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-5:B")], seeds=1)
    relabelled = stage_rewards["goal"] == "relabelled"
    stage_rewards.loc[relabelled, "bonus_steps"] = stage_rewards.loc[relabelled, "drawn_steps"]
    stage_rewards.loc[relabelled, "reward_sum"] += -5.0 * stage_rewards.loc[relabelled, "drawn_steps"]
    assert _flagged(reward_check.build_reward_check(stage_rewards, SCHEDULE)) == {
        ("50:-5:B", "replay", "relabelled", "NG"), ("50:-5:B", "replay", "relabelled", "G")}


def test_a_bonus_from_another_step_than_the_stored_draw_is_flagged() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-5:NG")], seeds=1)
    row = (stage_rewards["goal"] == "original") & (stage_rewards["stage"] == "NG") & (stage_rewards["source"] == "replay")
    # Same rate (the draws are independent), but not the transitions' own draws.
    stage_rewards.loc[row, "bonus_steps"] -= 7
    stage_rewards.loc[row, "reward_sum"] += 35.0
    check = reward_check.build_reward_check(stage_rewards, SCHEDULE)
    assert _flagged(check) == {("50:-5:NG", "replay", "original", "NG")}
    assert abs(_row(check, "50:-5:NG", "replay", "original", "NG")["rate_z"]) < reward_check.Z_LIMIT


def test_stored_draws_that_never_fire_are_flagged_by_the_drawn_rate() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-1:B")], seeds=1)
    replayed = stage_rewards["source"] == "replay"
    stage_rewards.loc[replayed, "reward_sum"] -= -1.0 * stage_rewards.loc[replayed, "bonus_steps"]
    stage_rewards.loc[replayed, ["bonus_steps", "drawn_steps"]] = 0
    check = reward_check.build_reward_check(stage_rewards, SCHEDULE)
    assert len(_flagged(check)) == 4 and (check.loc[check["source"] == "replay", "rate_z"] < -reward_check.Z_LIMIT).all()


def test_a_wrong_bonus_size_breaks_the_reward_identity() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-1:B"), Cell.parse("0:-5:NG")], seeds=1)
    row = (stage_rewards["cell"] == "50:-1:B") & (stage_rewards["source"] == "rollout")
    stage_rewards.loc[row, "reward_sum"] -= stage_rewards.loc[row, "bonus_steps"]  # -2 added, not -1
    check = reward_check.build_reward_check(stage_rewards, SCHEDULE)
    assert _flagged(check) == {("50:-1:B", "rollout", "original", "NG"), ("50:-1:B", "rollout", "original", "G")}
    assert _row(check, "50:-1:B", "rollout", "original", "NG")["reward_residual"] == pytest.approx(-0.5, abs=0.01)


def test_a_bonus_on_the_wrong_stage_is_flagged() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-5:NG")], seeds=1)
    wrong = (stage_rewards["stage"] == "G") & (stage_rewards["source"] == "rollout")
    stage_rewards.loc[wrong, "bonus_steps"] = 100
    stage_rewards.loc[wrong, "reward_sum"] = -5.0 * 100
    check = reward_check.build_reward_check(stage_rewards, SCHEDULE)
    assert _flagged(check) == {("50:-5:NG", "rollout", "original", "G")}
    assert _row(check, "50:-5:NG", "rollout", "original", "G")["expected_bonus_steps"] == 0


def test_a_bonus_drawn_too_often_is_flagged_by_its_rate() -> None:
    stage_rewards = _stage_rewards([Cell.parse("90:-1:NG")], seeds=1)
    ng = (stage_rewards["stage"] == "NG") & (stage_rewards["source"] == "rollout")
    steps = int(stage_rewards.loc[ng, "steps"].iloc[0])
    stage_rewards.loc[ng, "bonus_steps"] = int(0.2 * steps)  # rate 0.2 where the rule gives 0.1
    stage_rewards.loc[ng, "reward_sum"] = -steps - 0.2 * steps
    row = _row(reward_check.build_reward_check(stage_rewards, SCHEDULE), "90:-1:NG", "rollout", "original", "NG")
    assert row["flagged"] and row["rate_z"] > reward_check.Z_LIMIT and row["reward_residual"] == pytest.approx(0)


def test_deterministic_rows_are_checked_exactly() -> None:
    check = reward_check.build_reward_check(_stage_rewards([Cell.parse("0:-1:G"), Cell.parse("100:0:REF")]), SCHEDULE)
    assert not check["flagged"].any() and check["rate_z"].isna().all()
    row = _row(check, "0:-1:G", "rollout", "original", "G")
    assert row["measured_per_step"] == -1.0 and row["expected_bonus_steps"] == row["steps"]


def test_a_stage_without_steps_is_not_flagged() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:+1:G")], seeds=1)
    goal = stage_rewards["stage"] == "G"
    stage_rewards.loc[goal, ["steps", "reward_sum", "bonus_steps", "drawn_steps"]] = 0
    stage_rewards.loc[goal & (stage_rewards["source"] == "rollout"), "drawn_steps"] = np.nan
    check = reward_check.build_reward_check(stage_rewards, SCHEDULE)
    row = _row(check, "50:+1:G", "rollout", "original", "G")
    assert np.isnan(row["measured_per_step"]) and np.isnan(row["rate_z"]) and not row["flagged"]
    assert row["expected_per_step"] == 0.5 and not check["flagged"].any()


def test_the_check_is_the_same_twice() -> None:
    stage_rewards = _stage_rewards(_grid_cells()[:10])
    pd.testing.assert_frame_equal(reward_check.build_reward_check(stage_rewards, SCHEDULE),
                                  reward_check.build_reward_check(stage_rewards, SCHEDULE))


def test_bad_input_is_refused_with_its_reason() -> None:
    stage_rewards = _stage_rewards([Cell.parse("50:-1:B")], seeds=1)
    with pytest.raises(UserError, match="unknown stage"):
        reward_check.build_reward_check(stage_rewards.assign(stage="X"), SCHEDULE)
    with pytest.raises(UserError, match="unknown source"):
        reward_check.build_reward_check(stage_rewards.assign(source="buffer"), SCHEDULE)
    with pytest.raises(UserError, match="bonus_steps <= steps"):
        reward_check.build_reward_check(stage_rewards.assign(bonus_steps=10**9), SCHEDULE)
    with pytest.raises(UserError, match="drawn_steps"):
        reward_check.build_reward_check(stage_rewards.assign(drawn_steps=np.nan), SCHEDULE)
    replay = stage_rewards["source"] == "replay"
    with pytest.raises(UserError, match="0 <= drawn_steps"):
        reward_check.build_reward_check(stage_rewards.assign(drawn_steps=np.where(replay, -1.0, np.nan)), SCHEDULE)
    with pytest.raises(UserError, match="bonus_steps <= steps"):
        reward_check.build_reward_check(stage_rewards.assign(bonus_steps=-1), SCHEDULE)
    with pytest.raises(UserError, match=r"stage rewards lacks column\(s\) reward_sum"):
        reward_check.build_reward_check(stage_rewards.drop(columns="reward_sum"), SCHEDULE)


# ---- every output column against the rule, row by row ---------------------------------------


def _totals(cell: str, seed: int, source: str, goal: str, stage: str, steps: int, bonus_steps: int,
            drawn_steps: float = np.nan, reward_off: float = 0.0) -> dict:
    """One input row whose reward follows from its bonus count (r_s per step plus B per bonus),
    unless reward_off breaks that identity."""
    parsed = Cell.parse(cell)
    reward_sum = {"NG": -1.0, "G": 0.0}[stage] * steps + parsed.bonus * bonus_steps + reward_off
    return {"cell": cell, "P": parsed.probability, "B": parsed.bonus, "N": parsed.stage, "train_seed": seed,
            "source": source, "goal": goal, "stage": stage, "steps": steps, "reward_sum": reward_sum,
            "bonus_steps": bonus_steps, "drawn_steps": drawn_steps}


# 50:-5:B is random everywhere, 0:-1:G and 100:0:REF are exact. Rows with 0 and 1 step, two
# spellings of one cell, counts and draws off the rule on the exact cells, a broken identity
# and a replay rate beyond the limit.
HAND_MADE = [
    _totals("50:-5:B", 0, "rollout", "original", "NG", 300, 140),
    _totals("P50_B-5_B", 1, "rollout", "original", "NG", 100, 70),
    _totals("50:-5:B", 0, "rollout", "original", "G", 60, 20),
    _totals("P50_B-5_B", 1, "rollout", "original", "G", 40, 25),
    _totals("50:-5:B", 0, "replay", "original", "NG", 200, 90, 90),
    # Pooled, 7000 of 10,000 drawn, a step replayed at most M = 17.4 times: z = 0.2 / sqrt(1/4 x M / 10^4) = 9.6.
    _totals("50:-5:B", 0, "replay", "original", "G", 5000, 2400, 2400),
    _totals("50:-5:B", 1, "replay", "original", "G", 5000, 4600, 4600),
    _totals("50:-5:B", 0, "replay", "relabelled", "NG", 80, 0, 44, reward_off=5.0),
    _totals("50:-5:B", 0, "replay", "relabelled", "G", 120, 0, 50),
    _totals("0:-1:G", 0, "rollout", "original", "NG", 30, 2),  # a bonus where the rate is 0
    _totals("0:-1:G", 0, "rollout", "original", "G", 20, 19),  # one missing where it is 1
    _totals("0:-1:G", 0, "replay", "original", "NG", 1, 0, 1),
    _totals("0:-1:G", 0, "replay", "original", "G", 10, 9, 9),  # P = 0, yet a draw not set
    _totals("0:-1:G", 0, "replay", "relabelled", "NG", 0, 0, 0),
    _totals("0:-1:G", 0, "replay", "relabelled", "G", 5, 0, 5),
    _totals("100:0:REF", 0, "rollout", "original", "NG", 10, 0),
    _totals("100:0:REF", 0, "rollout", "original", "G", 0, 0),
    _totals("100:0:REF", 0, "replay", "original", "NG", 8, 0, 3),  # P = 100, yet draws set
    _totals("100:0:REF", 0, "replay", "original", "G", 0, 0, 0),
    _totals("100:0:REF", 0, "replay", "relabelled", "NG", 4, 0, 0),
    _totals("100:0:REF", 0, "replay", "relabelled", "G", 2, 0, 0),
]


def _most_replays_by_hand(goal: str, rollout_steps: int) -> float:
    """SCHEDULE's first step: 5 x 65 / 50 replays a cycle over a buffer of 2, 4, ... 120
    episodes, the goal's share of them, plus Bernstein's margin for a 1e-3 union bound."""
    lam = (0.8 if goal == "relabelled" else 0.2) * 5 * 65 / 50 * sum(1 / (2 * c) for c in range(1, 61))
    log_term = np.log(rollout_steps / 1e-3)
    return lam + log_term / 3 + np.sqrt(log_term**2 / 9 + 2 * log_term * lam)


def _rule_row(cell: Cell, source: str, goal: str, stage: str, totals: dict, rollout_steps: int) -> dict:
    """The check of one pooled row, scalar by scalar from the module docstring."""
    steps, bonus_steps, drawn = totals["steps"], totals["bonus_steps"], totals["drawn_steps"]
    r_s = {"NG": -1.0, "G": 0.0}[stage]
    draw = 1 - cell.probability / 100
    q = draw if goal == "original" and cell.stage in (stage, "B") else 0.0
    nan = float("nan")
    if source == "rollout":
        exact = 0.0 if q == 0 else float(steps) if q == 1 else nan
        tested, observed = q, bonus_steps / steps if steps else nan
        variance = q * (1 - q) / steps if steps else nan
    else:
        exact = float(drawn) if q > 0 and cell.bonus != 0 else 0.0
        tested, observed = draw, drawn / steps if steps else nan
        variance = draw * (1 - draw) * _most_replays_by_hand(goal, rollout_steps) / steps if steps else nan
    z = (observed - tested) / np.sqrt(variance) if steps and 0 < tested < 1 else nan
    residual = (totals["reward_sum"] - r_s * steps - cell.bonus * bonus_steps) / steps if steps else nan
    wrong = bool(steps) and (
        (not np.isnan(exact) and bonus_steps != exact)
        or (source == "replay" and ((draw == 0 and drawn != 0) or (draw == 1 and drawn != steps))))
    return {
        "cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage, "source": source,
        "goal": goal, "stage": stage, "steps": steps, "expected_per_step": r_s + cell.bonus * q,
        "measured_per_step": totals["reward_sum"] / steps if steps else nan, "expected_bonus_rate": q,
        "bonus_rate": bonus_steps / steps if steps else nan, "expected_bonus_steps": exact if steps else nan,
        "bonus_steps": bonus_steps, "drawn_rate": drawn / steps if steps and source == "replay" else nan,
        "rate_z": z, "reward_residual": residual,
        "flagged": abs(np.nan_to_num(z)) > 4 or wrong or abs(np.nan_to_num(residual)) > 1e-9,
    }


@pytest.mark.filterwarnings("error::RuntimeWarning")  # rows without steps divide by zero silently
def test_every_column_follows_the_rule_on_hand_made_totals() -> None:
    pooled: dict[tuple[str, str, str, str], dict] = {}
    for row in HAND_MADE:
        key = (Cell.parse(row["cell"]).label, row["source"], row["goal"], row["stage"])
        into = pooled.setdefault(key, {"steps": 0, "reward_sum": 0.0, "bonus_steps": 0, "drawn_steps": 0.0})
        for column in into:
            into[column] += row[column]
    rollout_steps = {(cell, stage): totals["steps"] for (cell, source, _, stage), totals in pooled.items()
                     if source == "rollout"}
    # Shuffled: cells come in the order they first appear in the input, the rest in a fixed order.
    shuffled = pd.DataFrame(HAND_MADE).sample(frac=1, random_state=5).reset_index(drop=True)
    expected = []
    for cell in dict.fromkeys(Cell.parse(label).label for label in shuffled["cell"]):
        for source, goal in (("rollout", "original"), ("replay", "original"), ("replay", "relabelled")):
            for stage in ("NG", "G"):
                expected.append(_rule_row(Cell.parse(cell), source, goal, stage, pooled[cell, source, goal, stage],
                                          rollout_steps[cell, "NG"] + rollout_steps[cell, "G"]))
    expected = pd.DataFrame(expected)
    assert expected["flagged"].tolist().count(True) == 6  # the six rows built to break the rule
    check = reward_check.build_reward_check(shuffled, SCHEDULE)
    pd.testing.assert_frame_equal(check, expected, check_exact=False, rtol=1e-12, atol=1e-12)


def test_a_rate_z_exactly_at_the_limit_is_not_flagged() -> None:
    # 48 of 64 steps at q = 1/2: z = (3/4 - 1/2) / sqrt(1/4 / 64) = 4 exactly; "beyond" the limit
    # flags 49 of 64.
    rows = [_totals("50:-1:NG", 0, "rollout", "original", "NG", 64, 48),
            _totals("50:-1:NG", 0, "rollout", "original", "G", 64, 0)]
    check = reward_check.build_reward_check(pd.DataFrame(rows), SCHEDULE)
    assert check["rate_z"].iloc[0] == 4.0 and not check["flagged"].any()
    rows[0] = _totals("50:-1:NG", 0, "rollout", "original", "NG", 64, 49)
    assert reward_check.build_reward_check(pd.DataFrame(rows), SCHEDULE)["flagged"].tolist() == [True, False]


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
    return reward_check.build_reward_check(aggregate.collect_stage_rewards(runs),
                                           reward_check.ReplaySchedule.of(tiny_config))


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


# ---- a replay stream that resamples few distinct steps, with and without a leak -------------

# One worker's schedule with the pilot's replay per step (about 80 relabelled replays of a step
# on average, several hundred of its first episodes' steps).
RESAMPLING = reward_check.ReplaySchedule(horizon=50, cycles=20, episodes_per_cycle=2, capacity=1000,
                                         batches_per_cycle=40, batch_size=256, future_p=0.8)


def _resampled_stream(seed: int, leak: bool = False) -> pd.DataFrame:
    """The totals of a simulated buffer under RESAMPLING for 50:+1:B: draws independent
    Bernoulli(1/2) per step; a relabelled transition fails its goal (NG) only in the first
    episode (its puck moves at step 30, when the new goal comes from after the move), as in
    a cell whose policy rarely moves the puck. So its relabelled NG row resamples 30 distinct
    steps thousands of times. With `leak`, replay rejects a transition whose draw is unset
    half the time: the draw leaks into what the critic learns from."""
    rng = np.random.default_rng(seed)
    horizon, episodes = RESAMPLING.horizon, RESAMPLING.cycles * RESAMPLING.episodes_per_cycle
    drawn = rng.random((episodes, horizon)) >= 0.5
    reached = np.zeros((episodes, horizon), bool)
    reached[::8, 40:] = True
    sampled = []
    for cycle in range(RESAMPLING.cycles):
        count = RESAMPLING.batches_per_cycle * RESAMPLING.batch_size
        episode = rng.integers(0, RESAMPLING.episodes_per_cycle * (cycle + 1), count)
        t = rng.integers(0, horizon, count)
        relabelled = rng.random(count) < RESAMPLING.future_p
        future = t + 1 + (rng.random(count) * (horizon - t)).astype(int)
        kept = drawn[episode, t] | (rng.random(count) < 0.5) if leak else np.ones(count, bool)
        sampled.append(np.stack([episode, t, relabelled, future])[:, kept])
    episode, t, relabelled, future = np.concatenate(sampled, axis=1)
    relabelled = relabelled.astype(bool)
    fails = np.where(relabelled, (episode == 0) & (t + 1 <= 30) & (future > 30), ~reached[episode, t])
    base = {"cell": "50:+1:B", "P": 50, "B": 1, "N": "B", "train_seed": 0}
    rows = [_totals("50:+1:B", 0, "rollout", "original", stage, int(mask.sum()), int(drawn[mask].sum()))
            for stage, mask in (("NG", ~reached), ("G", reached))]
    for goal, of_goal in (("original", ~relabelled), ("relabelled", relabelled)):
        for stage, of_stage in (("NG", fails), ("G", ~fails)):
            row = of_goal & of_stage
            draws = int(drawn[episode[row], t[row]].sum())
            rows.append(_totals("50:+1:B", 0, "replay", goal, stage, int(row.sum()),
                                draws if goal == "original" else 0, draws))
    return pd.DataFrame(rows).assign(**base)


def _z_counting_replays(frame: pd.DataFrame) -> pd.Series:
    """The drawn rate's z score as the check had it up to issue 43: variance q (1 - q) (2 / K + 1 / n),
    K the rollout steps whose draws the row resamples (its stage's, or all for relabelled rows)."""
    rollout = frame[frame["source"] == "rollout"].set_index("stage")["steps"]
    replayed = frame[frame["source"] == "replay"]
    stored = np.where(replayed["goal"] == "original", rollout.reindex(replayed["stage"]).to_numpy(), rollout.sum())
    z = (replayed["drawn_steps"] / replayed["steps"] - 0.5) / np.sqrt(0.25 * (2 / stored + 1 / replayed["steps"]))
    return pd.Series(z.to_numpy(), index=list(zip(replayed["goal"], replayed["stage"])))


def test_a_row_resampling_few_distinct_steps_is_not_flagged_where_counting_replays_was() -> None:
    streams = [_resampled_stream(seed) for seed in range(20)]
    counted_as_replays = [abs(_z_counting_replays(frame)["relabelled", "NG"]) > reward_check.Z_LIMIT
                          for frame in streams]
    assert sum(counted_as_replays) >= 5  # 8 of these 20 streams: false alarms at a nominal 6e-5
    for frame in streams:
        check = reward_check.build_reward_check(frame, RESAMPLING)
        assert not check["flagged"].any()
        assert _row(check, "50:+1:B", "replay", "relabelled", "NG")["steps"] > 4000


def test_a_draw_that_leaks_into_the_replay_is_flagged_either_way() -> None:
    for seed in range(5):
        frame = _resampled_stream(seed, leak=True)
        check = reward_check.build_reward_check(frame, RESAMPLING)
        flagged = _flagged(check)
        assert {("50:+1:B", "replay", "original", "NG"), ("50:+1:B", "replay", "relabelled", "G")} <= flagged
        assert all(abs(_z_counting_replays(frame)[goal, stage]) > reward_check.Z_LIMIT for _, _, goal, stage in flagged)


def test_a_step_is_replayed_at_most_the_bound_in_a_simulated_buffer() -> None:
    """The bound M of the variance against the most-replayed step of simulated buffers."""
    rng = np.random.default_rng(7)
    counts = np.zeros((10, RESAMPLING.cycles * RESAMPLING.episodes_per_cycle, RESAMPLING.horizon), int)
    for buffer in counts:
        for cycle in range(RESAMPLING.cycles):
            count = RESAMPLING.batches_per_cycle * RESAMPLING.batch_size
            episode = rng.integers(0, RESAMPLING.episodes_per_cycle * (cycle + 1), count)
            relabelled = rng.random(count) < RESAMPLING.future_p
            np.add.at(buffer, (episode[relabelled], rng.integers(0, RESAMPLING.horizon, count)[relabelled]), 1)
    bound = reward_check.most_replays(RESAMPLING, "relabelled", counts[0].size)
    expected = reward_check.expected_replays_of_first_step(RESAMPLING) * RESAMPLING.future_p
    assert counts[:, 0].mean() == pytest.approx(expected, rel=0.02)  # the first episode is replayed most
    assert counts.max() <= bound < 1.5 * expected
