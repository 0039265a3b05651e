"""The bonus reward rule of docs/SEMANTICS.md section 1, as pure functions over numpy arrays.

A step keeps its original reward r (0 at the goal, -1 elsewhere) unless its bonus was
drawn (u >= P/100 for u ~ U[0, 1)) and its stage matches N; then it gets r + B.
"""

from __future__ import annotations

import numpy as np

from bonus_her.study.cells import Cell


def draw_bonus(uniform_draws: np.ndarray, probability: int) -> np.ndarray:
    """Which steps draw the bonus: those with u >= P/100, so the rate is 1 - P/100."""
    return uniform_draws >= probability / 100.0


def stage_matches(original_reward: np.ndarray, stage: str) -> np.ndarray:
    """Steps whose stage is N: NG where the goal is not reached (r < 0), G where it is."""
    if stage == "NG":
        return original_reward < 0
    if stage == "G":
        return original_reward >= 0
    if stage == "B":
        return np.ones(np.shape(original_reward), dtype=bool)
    return np.zeros(np.shape(original_reward), dtype=bool)


def bonus_reward(original_reward: np.ndarray, bonus_drawn: np.ndarray, cell: Cell) -> np.ndarray:
    """The training reward: r + B where the bonus was drawn and the stage matches, else r."""
    applies = np.logical_and(bonus_drawn, stage_matches(original_reward, cell.stage))
    return original_reward + np.where(applies, np.float32(cell.bonus), np.float32(0.0)).astype(
        original_reward.dtype
    )
