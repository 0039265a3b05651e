"""Property-based tests of the pure science functions, each against an independent statement
of the rule it implements (docs/SEMANTICS.md section 1, baselines her_sampler.py and normalizer.py)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy import stats

from bonus_her.agent.her import future_probability, sample_her_indices
from bonus_her.agent.normalizer import Normalizer
from bonus_her.agent.reward import bonus_reward, draw_bonus, stage_matches
from bonus_her.study.cells import MAX_BONUS, STAGES, Cell

settings.register_profile("bonus-her", deadline=None, max_examples=150, derandomize=True)
settings.load_profile("bonus-her")


@st.composite
def cells(draw) -> Cell:
    stage = draw(st.sampled_from(STAGES))
    if stage == "REF":
        return Cell(100, 0, "REF")
    return Cell(draw(st.integers(0, 100)), draw(st.integers(-MAX_BONUS, MAX_BONUS)), stage)


rewards = hnp.arrays(np.float32, st.integers(1, 40), elements=st.sampled_from([-1.0, 0.0]))


@given(cell=cells(), data=st.data(), original=rewards)
def test_bonus_rule_over_all_cells(cell, data, original):
    drawn = data.draw(hnp.arrays(np.bool_, original.shape))
    training = bonus_reward(original, drawn, cell)
    for r, u_drawn, value in zip(original, drawn, training):
        covered = {"NG": r == -1.0, "G": r == 0.0, "B": True, "REF": False}[cell.stage]
        assert value == r + (cell.bonus if (u_drawn and covered) else 0), (cell, r, u_drawn, value)
    assert training.dtype == original.dtype


@given(probability=st.integers(0, 100), u=hnp.arrays(np.float64, 50, elements=st.floats(0, 1, exclude_max=True)))
def test_bonus_is_drawn_exactly_when_u_reaches_p_over_100(probability, u):
    np.testing.assert_array_equal(draw_bonus(u, probability), [value >= probability / 100 for value in u])


@given(original=rewards)
def test_stages_partition_the_steps(original):
    not_reached, reached = stage_matches(original, "NG"), stage_matches(original, "G")
    np.testing.assert_array_equal(not_reached, original == -1)
    np.testing.assert_array_equal(not_reached ^ reached, np.ones(original.shape, bool))
    assert stage_matches(original, "B").all() and not stage_matches(original, "REF").any()


@given(
    seed=st.integers(0, 2**32 - 1),
    n_episodes=st.integers(1, 30),
    horizon=st.integers(1, 80),
    batch=st.integers(1, 300),
    replay_k=st.integers(0, 8),
)
def test_her_indices_follow_baselines_formula_draw_for_draw(seed, n_episodes, horizon, batch, replay_k):
    """baselines' make_sample_her_transitions: episode, t, relabel coin, then offset uniform."""
    future_p = 1 - 1.0 / (1 + replay_k)
    indices = sample_her_indices(np.random.default_rng(seed), n_episodes, horizon, batch, future_p)
    reference = np.random.default_rng(seed)
    episode = reference.integers(0, n_episodes, batch)
    t = reference.integers(0, horizon, batch)
    relabelled = reference.uniform(size=batch) < future_p
    future_t = t + 1 + (reference.uniform(size=batch) * (horizon - t)).astype(int)
    np.testing.assert_array_equal(indices.episode, episode)
    np.testing.assert_array_equal(indices.t, t)
    np.testing.assert_array_equal(indices.relabelled, relabelled)
    np.testing.assert_array_equal(indices.future_t[relabelled], future_t[relabelled])
    np.testing.assert_array_equal(indices.future_t[~relabelled], t[~relabelled] + 1)
    assert future_probability(replay_k) == future_p


def test_future_goal_index_is_uniform_over_the_later_achieved_goals():
    """For each t the relabelled goal index is uniform on {t+1, ..., T} (chi-square at 1e-4)."""
    horizon = 12
    indices = sample_her_indices(np.random.default_rng(5), 3, horizon, 400_000, 1.0)
    for t in range(horizon):
        chosen = indices.future_t[indices.t == t]
        counts = np.bincount(chosen - (t + 1), minlength=horizon - t)
        assert len(counts) == horizon - t, f"t = {t}: indices outside t+1..T"
        if horizon - t > 1:
            assert stats.chisquare(counts).pvalue > 1e-4, (t, counts)


@given(
    chunks=st.lists(
        hnp.arrays(np.float64, st.tuples(st.integers(1, 30), st.just(3)),
                   elements=st.floats(-1e3, 1e3, allow_nan=False)),
        min_size=1, max_size=5,
    ),
    eps=st.floats(1e-4, 1.0),
    clip=st.floats(0.5, 10.0),
)
def test_normaliser_matches_a_numpy_reference(chunks, eps, clip):
    normalizer = Normalizer(3, eps=eps, clip_range=clip)
    for chunk in chunks:
        normalizer.update(chunk)
    everything = np.concatenate(chunks)
    mean = everything.mean(axis=0)
    variance = (everything**2).mean(axis=0) - mean**2
    std = np.sqrt(np.maximum(eps**2, variance))
    np.testing.assert_allclose(normalizer.mean, mean, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(normalizer.std, std, rtol=1e-6, atol=1e-9)
    probe = everything[:4] * 3 - 7
    np.testing.assert_allclose(normalizer.normalize(probe), np.clip((probe - mean) / std, -clip, clip),
                               rtol=1e-6, atol=1e-6)
    assert normalizer.count == len(everything)
