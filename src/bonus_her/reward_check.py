"""An analytic check of the bonus rule against the training rewards the run recorded.

SPEC section 1 fixes what a cell does to the reward of each training step. On a step whose
original reward puts it in stage s (NG: r = -1, G: r = 0), the bonus B is applied with
probability q = 1 - P/100 when the cell's stage N covers s (N == s or N == 'B'), and never
otherwise. So the expected training reward per step of stage s is r_s + B * q, and the
fraction of the stage's steps that got the bonus is q. The reference 100:0:REF never adds
a bonus.

The measured reward per step differs from the expected one only by binomial noise in the
number of bonus draws: its standard error is |B| * sqrt(q (1 - q) / steps). A row is
flagged when the measured value lies more than Z_LIMIT standard errors away, or when the
rule is deterministic there (q = 0 or 1, or B = 0) and the value differs at all. The bonus
rate is checked the same way, so a bonus counted on the wrong steps is caught even when
the rewards happen to match.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from bonus_her.cells import Cell
from bonus_her.errors import UserError
from bonus_her.frames import require_columns

STAGE_REWARD = {"NG": -1.0, "G": 0.0}
STAGE_ORDER = ("NG", "G")
Z_LIMIT = 4.0
EXACT_TOLERANCE = 1e-9

STAGE_REWARD_COLUMNS = ("cell", "P", "B", "N", "train_seed", "stage", "steps", "reward_sum", "bonus_steps")
CHECK_COLUMNS = (
    "cell", "P", "B", "N", "stage", "steps", "expected_per_step", "measured_per_step", "deviation",
    "bonus_rate", "expected_bonus_rate", "z", "rate_z", "flagged",
)



def bonus_may_apply(cell: Cell, stage: str) -> bool:
    """Whether the cell's bonus may apply on steps of this stage."""
    return cell.stage == stage or cell.stage == "B"


def expected_bonus_rate(cell: Cell, stage: str) -> float:
    return 1 - cell.probability / 100 if bonus_may_apply(cell, stage) else 0.0


def expected_per_step(cell: Cell, stage: str) -> float:
    """Expected training reward of one step of the stage: r_s + B (1 - P/100) where the bonus applies."""
    if stage not in STAGE_REWARD:
        raise UserError(f"stage {stage!r} is unknown; allowed: {', '.join(STAGE_ORDER)}")
    return STAGE_REWARD[stage] + cell.bonus * expected_bonus_rate(cell, stage)


def _z_scores(deviation: np.ndarray, standard_error: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Deviation in standard errors; where the standard error is 0 the deviation itself decides:
    z = 0 if it is within tolerance, else +-inf. Returns (z, flagged); NaN deviations give
    NaN z and no flag."""
    with np.errstate(divide="ignore", invalid="ignore"):
        z = deviation / standard_error
    exact = standard_error == 0
    off = np.abs(deviation) > EXACT_TOLERANCE
    z = np.where(exact, np.where(off, np.copysign(np.inf, deviation), 0.0), z)
    z = np.where(np.isnan(deviation), np.nan, z)
    flagged = np.where(exact, off, np.abs(z) > Z_LIMIT)
    return z, flagged & ~np.isnan(deviation)


def build_reward_check(stage_rewards: pd.DataFrame) -> pd.DataFrame:
    """One row per (cell, stage), pooled over training seeds: expected against measured
    reward per step and bonus rate, their z scores and the flag (see the module docstring).
    A stage with no steps has NaN measured values and is never flagged."""
    require_columns(stage_rewards, STAGE_REWARD_COLUMNS, "stage rewards")
    frame = stage_rewards.copy()
    unknown = sorted(set(frame["stage"].astype(str)) - set(STAGE_ORDER))
    if unknown:
        raise UserError(f"stage rewards have unknown stage(s) {', '.join(unknown)}; allowed: {', '.join(STAGE_ORDER)}")
    if (frame["steps"] < 0).any() or (frame["bonus_steps"] < 0).any() or (frame["bonus_steps"] > frame["steps"]).any():
        raise UserError("stage rewards need 0 <= bonus_steps <= steps in every row")
    frame["cell"] = frame["cell"].astype(str).map(lambda label: Cell.parse(label).label)
    frame["stage"] = frame["stage"].astype(str)
    order = {label: position for position, label in enumerate(dict.fromkeys(frame["cell"]))}
    pooled = (
        frame.groupby(["cell", "stage"], sort=False)[["steps", "reward_sum", "bonus_steps"]].sum().reset_index()
    )
    pooled["_order"] = [(order[c], STAGE_ORDER.index(s)) for c, s in zip(pooled["cell"], pooled["stage"])]
    pooled = pooled.sort_values("_order", kind="stable").drop(columns="_order").reset_index(drop=True)

    cells = [Cell.parse(label) for label in pooled["cell"]]
    stages = pooled["stage"].tolist()
    steps = pooled["steps"].to_numpy(dtype=float)
    rate = np.array([expected_bonus_rate(cell, stage) for cell, stage in zip(cells, stages)])
    bonus = np.array([abs(cell.bonus) for cell in cells], dtype=float)
    expected = np.array([expected_per_step(cell, stage) for cell, stage in zip(cells, stages)])
    with np.errstate(divide="ignore", invalid="ignore"):
        measured = np.where(steps > 0, pooled["reward_sum"].to_numpy(dtype=float) / steps, np.nan)
        measured_rate = np.where(steps > 0, pooled["bonus_steps"].to_numpy(dtype=float) / steps, np.nan)
        rate_error = np.where(steps > 0, np.sqrt(rate * (1 - rate) / steps), np.nan)
    deviation = measured - expected
    z, reward_flag = _z_scores(deviation, bonus * rate_error)
    rate_z, rate_flag = _z_scores(measured_rate - rate, rate_error)

    check = pd.DataFrame({
        "cell": pooled["cell"],
        "P": [cell.probability for cell in cells],
        "B": [cell.bonus for cell in cells],
        "N": [cell.stage for cell in cells],
        "stage": stages,
        "steps": pooled["steps"].astype(int),
        "expected_per_step": expected,
        "measured_per_step": measured,
        "deviation": deviation,
        "bonus_rate": measured_rate,
        "expected_bonus_rate": rate,
        "z": z,
        "rate_z": rate_z,
        "flagged": reward_flag | rate_flag,
    })
    return check[list(CHECK_COLUMNS)]
