"""A check of the bonus rule, on the rollouts and on the transitions the critic learned from.

docs/SEMANTICS.md section 1 fixes what a cell does to the reward. On a step whose original reward puts
it in stage s (NG: r = -1, G: r = 0) the bonus B is drawn with probability q = 1 - P/100
and applied when the cell's stage N covers s (N == s or N == 'B'). Only transitions
replayed with their original goal carry it; a relabelled transition gets exactly its
recomputed reward.

Rows come from two sources, pooled over training seeds:

* **rollout**, per stage: the fraction of steps that got the bonus must match q (binomial
  z score, flagged beyond Z_LIMIT; exactly 0 or all steps where q is 0 or 1).
* **replay**, per goal (original, relabelled) and stage of the original reward of the
  replayed transition: the count of transitions whose training reward differs from the
  original reward must be exactly the count whose stored draw is set (looked up by the
  trainer from the sampled indices, not from the gathering under check) where the bonus
  applies, and exactly 0 where it does not (every relabelled transition). The drawn
  fraction must match 1 - P/100 (exactly where that is 0 or 1). Its variance counts distinct
  rollout steps, not replayed transitions: see `drawn_rate_variance`.

On every row the reward must equal r_s + B x (bonus fraction) exactly (rewards are small
integers, so their float sums are exact): a bonus of the wrong size, or one counted but
not added, breaks that identity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from bonus_her.agent.her import future_probability
from bonus_her.common.errors import UserError
from bonus_her.common.frames import require_columns
from bonus_her.files.run_files import REPLAY_GOALS, REWARD_STAGES
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig

STAGE_REWARD = {"NG": -1.0, "G": 0.0}
SOURCES = ("rollout", "replay")
Z_LIMIT = 4.0
EXACT_TOLERANCE = 1e-9
# Chance that some rollout step of a cell is replayed more often than `most_replays` says.
REPLAY_BOUND_RISK = 1e-3

STAGE_REWARD_COLUMNS = (
    "cell", "P", "B", "N", "train_seed", "source", "goal", "stage", "steps", "reward_sum", "bonus_steps", "drawn_steps",
)
CHECK_COLUMNS = (
    "cell", "P", "B", "N", "source", "goal", "stage", "steps", "expected_per_step", "measured_per_step",
    "expected_bonus_rate", "bonus_rate", "expected_bonus_steps", "bonus_steps", "drawn_rate", "rate_z",
    "reward_residual", "flagged",
)


def bonus_may_apply(cell: Cell, stage: str) -> bool:
    """Whether the cell's bonus may apply on steps of this stage."""
    return cell.stage == stage or cell.stage == "B"


def expected_bonus_rate(cell: Cell, stage: str, goal: str = "original") -> float:
    """Fraction of a stage's steps (or replayed transitions) that get the bonus."""
    return 1 - cell.probability / 100 if goal == "original" and bonus_may_apply(cell, stage) else 0.0


def expected_per_step(cell: Cell, stage: str, goal: str = "original") -> float:
    """Expected training reward of one step of the stage: r_s + B (1 - P/100) where the bonus applies."""
    if stage not in STAGE_REWARD:
        raise UserError(f"stage {stage!r} is unknown; allowed: {', '.join(REWARD_STAGES)}")
    return STAGE_REWARD[stage] + cell.bonus * expected_bonus_rate(cell, stage, goal)


def _validated(stage_rewards: pd.DataFrame) -> pd.DataFrame:
    require_columns(stage_rewards, STAGE_REWARD_COLUMNS, "stage rewards")
    frame = stage_rewards.copy()
    for column, allowed in (("stage", REWARD_STAGES), ("source", SOURCES), ("goal", REPLAY_GOALS)):
        unknown = sorted(set(frame[column].astype(str)) - set(allowed))
        if unknown:
            raise UserError(f"stage rewards have unknown {column}(s) {', '.join(unknown)}; allowed: {', '.join(allowed)}")
    if ((frame["steps"] < 0) | (frame["bonus_steps"] < 0) | (frame["bonus_steps"] > frame["steps"])).any():
        raise UserError("stage rewards need 0 <= bonus_steps <= steps in every row")
    replay = frame["source"] == "replay"
    drawn = frame.loc[replay, "drawn_steps"]
    if drawn.isna().any() or (drawn < 0).any() or (drawn > frame.loc[replay, "steps"]).any():
        raise UserError("stage rewards need 0 <= drawn_steps <= steps in every replay row")
    frame["cell"] = frame["cell"].astype(str).map(lambda label: Cell.parse(label).label)
    return frame


def _pooled(frame: pd.DataFrame) -> pd.DataFrame:
    """Sums over training seeds per (cell, source, goal, stage), in the input's cell order."""
    keys = ["cell", "source", "goal", "stage"]
    pooled = frame.groupby(keys, sort=False)[["steps", "reward_sum", "bonus_steps", "drawn_steps"]].sum(min_count=1)
    pooled = pooled.reset_index()
    cells = {label: position for position, label in enumerate(dict.fromkeys(frame["cell"]))}
    order = [(cells[c], SOURCES.index(s), REPLAY_GOALS.index(g), REWARD_STAGES.index(t))
             for c, s, g, t in zip(pooled["cell"], pooled["source"], pooled["goal"], pooled["stage"])]
    return pooled.iloc[sorted(range(len(pooled)), key=order.__getitem__)].reset_index(drop=True)


@dataclass(frozen=True)
class ReplaySchedule:
    """What fixes how often one rollout step can be replayed: each of a worker's cycles stores
    `episodes_per_cycle` episodes in its buffer (at most `capacity` episodes), then draws
    `batches_per_cycle` batches of `batch_size` transitions, each a uniform (episode, step) of
    the buffer, relabelled with probability `future_p`."""

    horizon: int
    cycles: int
    episodes_per_cycle: int
    capacity: int
    batches_per_cycle: int
    batch_size: int
    future_p: float

    @classmethod
    def of(cls, config: TrainConfig) -> "ReplaySchedule":
        return cls(horizon=config.horizon, cycles=config.total_cycles, episodes_per_cycle=config.rollouts_per_worker,
                   capacity=config.buffer_size // config.horizon, batches_per_cycle=config.n_batches,
                   batch_size=config.batch_size, future_p=future_probability(config.replay_k))


def expected_replays_of_first_step(schedule: ReplaySchedule) -> float:
    """The mean count of replays (either goal) of a step of a worker's first episode, the one
    replayed most: every batch after it is stored names it with probability 1 / (buffer's
    episodes x T). Overwriting in a full buffer can only lower the count, so it is ignored."""
    filled = np.minimum(schedule.capacity, schedule.episodes_per_cycle * np.arange(1, schedule.cycles + 1))
    per_cycle = schedule.batches_per_cycle * schedule.batch_size / schedule.horizon
    return float(per_cycle * np.sum(1.0 / filled))


def most_replays(schedule: ReplaySchedule, goal: str, rollout_steps: float) -> float:
    """A bound on the replays with this goal of any one of `rollout_steps` steps, exceeded with
    probability below REPLAY_BOUND_RISK: a step's count is a sum of independent Bernoulli
    draws of mean at most lam, so Bernstein's inequality with a union over the steps gives
    lam + a, a = L/3 + sqrt(L^2/9 + 2 L lam), L = ln(steps / risk)."""
    share = schedule.future_p if goal == "relabelled" else 1.0 - schedule.future_p
    lam = share * expected_replays_of_first_step(schedule)
    log_term = math.log(max(rollout_steps, 1.0) / REPLAY_BOUND_RISK)
    return lam + log_term / 3 + math.sqrt(log_term**2 / 9 + 2 * log_term * lam)


def drawn_rate_variance(rate: float, transitions: np.ndarray, replays: np.ndarray) -> np.ndarray:
    """A bound on the variance of a replay row's drawn fraction. The n transitions of a row
    resample the stored draws of fewer distinct rollout steps, step s m_s times, and a step's
    draw is independent of whether it is sampled and of its trajectory (the draws change no
    action of their own episode), so the variance is q (1 - q) sum(m_s^2) / n^2. With
    m_s <= M (`most_replays`), sum(m_s^2) <= M n: the variance is at most q (1 - q) M / n,
    n / M distinct draws at least. It holds for a row of few steps replayed often (the
    relabelled NG transitions of a cell whose puck rarely moves) as for one that covers all."""
    return rate * (1 - rate) * replays / transitions


def _most_replays_per_row(pooled: pd.DataFrame, schedule: ReplaySchedule) -> np.ndarray:
    """Per row, M of `drawn_rate_variance` for the row's goal, the union bound over all the
    cell's pooled rollout steps (NaN for rollout rows)."""
    rollout = pooled[pooled["source"] == "rollout"]
    per_cell = rollout.groupby("cell")["steps"].sum()
    return np.array([
        most_replays(schedule, goal, per_cell.get(cell, 0)) if source == "replay" else np.nan
        for cell, source, goal in zip(pooled["cell"], pooled["source"], pooled["goal"])
    ], dtype=float)


def build_reward_check(stage_rewards: pd.DataFrame, schedule: ReplaySchedule) -> pd.DataFrame:
    """One row per (cell, source, goal, stage), pooled over training seeds: expected against
    measured reward and bonus rate, the exact bonus count where the rule fixes it, the rate's
    z score, the reward identity's residual and the flag (see the module docstring). A row
    without steps has NaN measured values and is never flagged. `schedule` is the run's
    replay schedule, which bounds how often one rollout step is replayed."""
    pooled = _pooled(_validated(stage_rewards))
    cells = [Cell.parse(label) for label in pooled["cell"]]
    goals, stages = pooled["goal"].tolist(), pooled["stage"].tolist()
    replay = (pooled["source"] == "replay").to_numpy()
    steps = pooled["steps"].to_numpy(float)
    bonus_steps = pooled["bonus_steps"].to_numpy(float)
    drawn = pooled["drawn_steps"].to_numpy(float)
    bonus = np.array([cell.bonus for cell in cells], float)
    rate = np.array([expected_bonus_rate(c, s, g) for c, s, g in zip(cells, stages, goals)])
    draw_rate = np.array([1 - cell.probability / 100 for cell in cells])
    stage_reward = np.array([STAGE_REWARD[stage] for stage in stages])
    has_steps = steps > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        measured = np.where(has_steps, pooled["reward_sum"].to_numpy(float) / steps, np.nan)
        bonus_rate = np.where(has_steps, bonus_steps / steps, np.nan)
        drawn_rate = np.where(has_steps & replay, drawn / steps, np.nan)
        # Replay: a bonus of 0 changes no reward, so no transition can show one.
        applies = (rate > 0) & (bonus != 0)
        exact = np.where(replay, np.where(applies, drawn, 0.0),
                         np.where(rate == 0, 0.0, np.where(rate == 1, steps, np.nan)))
        tested_rate, observed = np.where(replay, draw_rate, rate), np.where(replay, drawn_rate, bonus_rate)
        variance = np.where(replay, drawn_rate_variance(tested_rate, steps, _most_replays_per_row(pooled, schedule)),
                            tested_rate * (1 - tested_rate) / steps)
        random = (tested_rate > 0) & (tested_rate < 1) & has_steps
        rate_z = np.where(random, (observed - tested_rate) / np.sqrt(variance), np.nan)
        residual = np.where(has_steps, measured - (stage_reward + bonus * bonus_rate), np.nan)
    wrong_count = has_steps & np.isfinite(exact) & (bonus_steps != exact)
    # P = 100 draws no bonus and P = 0 draws it everywhere: the stored draws must say so exactly.
    wrong_count |= replay & has_steps & (((draw_rate == 0) & (drawn != 0)) | ((draw_rate == 1) & (drawn != steps)))
    flagged = (np.abs(np.nan_to_num(rate_z)) > Z_LIMIT) | wrong_count | (np.abs(np.nan_to_num(residual)) > EXACT_TOLERANCE)
    check = pd.DataFrame({
        "cell": pooled["cell"], "P": [c.probability for c in cells], "B": [c.bonus for c in cells],
        "N": [c.stage for c in cells], "source": pooled["source"], "goal": goals, "stage": stages,
        "steps": pooled["steps"].astype(int),
        "expected_per_step": [expected_per_step(c, s, g) for c, s, g in zip(cells, stages, goals)],
        "measured_per_step": measured, "expected_bonus_rate": rate, "bonus_rate": bonus_rate,
        "expected_bonus_steps": np.where(has_steps, exact, np.nan), "bonus_steps": pooled["bonus_steps"].astype(int),
        "drawn_rate": drawn_rate, "rate_z": rate_z, "reward_residual": residual, "flagged": flagged,
    })
    return check[list(CHECK_COLUMNS)]
