import numpy as np
import pytest

from bonus_her.agent.reward import bonus_reward, draw_bonus, stage_matches
from bonus_her.study.cells import Cell

ORIGINAL = np.array([-1, -1, 0, 0, -1, 0], np.float32)
DRAWN = np.array([True, False, True, False, True, True])


@pytest.mark.parametrize(
    ("cell", "expected"),
    [
        (Cell(50, -5, "NG"), [-6, -1, 0, 0, -6, 0]),
        (Cell(50, -5, "G"), [-1, -1, -5, 0, -1, -5]),
        (Cell(50, -5, "B"), [-6, -1, -5, 0, -6, -5]),
        (Cell(50, 1, "NG"), [0, -1, 0, 0, 0, 0]),
        (Cell(50, 10, "G"), [-1, -1, 10, 0, -1, 10]),
        (Cell(100, 0, "REF"), [-1, -1, 0, 0, -1, 0]),
    ],
)
def test_bonus_rule_on_hand_made_arrays(cell, expected):
    np.testing.assert_array_equal(bonus_reward(ORIGINAL, DRAWN, cell), np.array(expected, np.float32))


def test_reference_never_changes_the_reward_even_if_drawn():
    drawn = np.ones_like(DRAWN)
    np.testing.assert_array_equal(bonus_reward(ORIGINAL, drawn, Cell(100, 0, "REF")), ORIGINAL)


def test_stages():
    np.testing.assert_array_equal(stage_matches(ORIGINAL, "NG"), ORIGINAL < 0)
    np.testing.assert_array_equal(stage_matches(ORIGINAL, "G"), ORIGINAL == 0)
    assert stage_matches(ORIGINAL, "B").all()
    assert not stage_matches(ORIGINAL, "REF").any()


def test_draw_threshold_is_inclusive_at_p_over_100():
    u = np.array([0.0, 0.2999, 0.3, 0.9999])
    np.testing.assert_array_equal(draw_bonus(u, 30), [False, False, True, True])
    assert draw_bonus(u, 0).all()
    assert not draw_bonus(u, 100).any()


@pytest.mark.parametrize("probability", [0, 10, 30, 50, 90, 100])
def test_empirical_bonus_rate_matches_one_minus_p(probability, rng):
    n = 200_000
    rate = draw_bonus(rng.random(n), probability).mean()
    expected = 1 - probability / 100
    bound = 5 * np.sqrt(expected * (1 - expected) / n) + 1e-12  # five binomial standard errors
    assert abs(rate - expected) <= bound
