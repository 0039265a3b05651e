"""The measured spread of real trainings (bonus_her.planning.spread) on tables small enough to
check by hand."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pandas as pd
import pytest
from scipy.special import logit

from bonus_her.planning import spread

REF, NEG = "100:0:REF", "50:-10:NG"


def _seeds(successes: dict[str, list[int]], times: dict[str, list[float]] | None = None, episodes: int = 99) -> pd.DataFrame:
    rows = []
    for cell, counts in successes.items():
        for seed, count in enumerate(counts):
            rows.append({"cell": cell, "train_seed": seed, "test_episodes": episodes, "test_successes": count,
                         "episodes_to_50": (times or {}).get(cell, [1000.0] * len(counts))[seed],
                         "auc_test_success": count / episodes})
    return pd.DataFrame(rows)


def test_seed_spreads_are_per_cell_standard_deviations_on_the_logit_scale() -> None:
    seeds = _seeds({REF: [19, 49, 79], NEG: [49, 49, 49]})
    rows = spread.seed_spreads(seeds).set_index(["cell", "quantity"])
    expected = logit((np.array([19, 49, 79]) + 0.5) / 100)
    assert rows.loc[(REF, "logit success"), "sd"] == pytest.approx(np.std(expected, ddof=1))
    assert rows.loc[(REF, "logit success"), "mean"] == pytest.approx(expected.mean())
    assert rows.loc[(NEG, "logit success"), "sd"] == 0.0
    assert rows.loc[(REF, "auc"), "sd"] == pytest.approx(np.std([19 / 99, 49 / 99, 79 / 99], ddof=1))
    assert rows.loc[(REF, "logit success"), "seeds"] == 3


def test_the_pooled_sd_takes_each_cells_own_mean_out() -> None:
    seeds = _seeds({REF: [19, 49, 79], NEG: [29, 59, 89]})
    values = logit((np.array([[19, 49, 79], [29, 59, 89]]) + 0.5) / 100)
    deviations = values - values.mean(axis=1, keepdims=True)
    assert spread.pooled_sd(seeds, "logit success") == pytest.approx(np.sqrt((deviations**2).sum() / 4))


def test_cells_that_move_together_over_seeds_correlate_and_opposite_ones_anticorrelate() -> None:
    seeds = _seeds({REF: [10, 50, 90], NEG: [20, 60, 95], "50:+1:B": [90, 50, 10]})
    correlations = spread.cell_correlations(seeds, "auc")
    assert correlations.loc[REF, NEG] > 0.99
    assert correlations.loc[REF, "50:+1:B"] == pytest.approx(-1.0)
    assert spread.mean_correlation(correlations) == pytest.approx(
        np.mean([correlations.loc[REF, NEG], correlations.loc[REF, "50:+1:B"], correlations.loc[NEG, "50:+1:B"]]))


@pytest.mark.parametrize("shared", [1, 2])
def test_cells_of_a_pilot_that_share_fewer_than_three_seeds_have_no_correlation_and_no_warning(shared) -> None:
    """A pilot still training: the reference has 4 seeds, the other cell 1 or 2. Two seeds
    would always correlate +1 or -1: no correlation is given."""
    seeds = _seeds({REF: [10, 50, 90, 30], NEG: [20, 70][:shared]})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        correlations = spread.cell_correlations(seeds, "auc")
        assert np.isnan(correlations.loc[REF, NEG])
        assert np.isnan(spread.mean_correlation(correlations))


def test_the_fewest_seeds_two_cells_share_counts_only_seeds_both_have() -> None:
    seeds = _seeds({REF: [10, 50, 90, 30], NEG: [20, 70, 40]})
    assert spread.fewest_shared_seeds(seeds, "auc") == 3
    assert spread.fewest_shared_seeds(_seeds({REF: [10, 50]}), "auc") == 0


def test_a_correlations_lower_bound_is_fishers_and_needs_four_seeds() -> None:
    assert spread.correlation_lower_bound(0.5, 12) == pytest.approx(np.tanh(np.arctanh(0.5) - 1.6448536269514722 / 3))
    assert spread.correlation_lower_bound(0.5, 12, level=0.5) == pytest.approx(0.5)
    # The pilot's case: 4 seeds show nothing of even a strong correlation.
    assert spread.correlation_lower_bound(0.9, 4) < 0
    assert spread.correlation_lower_bound(0.999, 10) > 0.99
    for correlation, seeds in ((0.5, 3), (float("nan"), 12)):
        assert np.isnan(spread.correlation_lower_bound(correlation, seeds))


def _evaluations(runs: dict[tuple[str, int], list[int]], episodes: int = 100) -> pd.DataFrame:
    return pd.DataFrame([{"cell": cell, "train_seed": seed, "test_seed": 1001 + index, "test_episodes": episodes,
                          "test_successes": count}
                         for (cell, seed), counts in runs.items() for index, count in enumerate(counts)])


def test_test_seeds_alike_show_no_overdispersion_and_a_chi_square_by_hand() -> None:
    found = spread.test_seed_overdispersion(_evaluations({(REF, 0): [50, 50, 50], (REF, 1): [30, 50, 70]}))
    # Run 1: rate 0.5, expected 50 each: chi-square (400 + 0 + 400) / (100 * 0.5 * 0.5) = 32.
    assert found["chi_square"] == pytest.approx(32.0) and found["df"] == 4
    assert found["dispersion"] == pytest.approx(8.0)
    # Excess per run: (0 / 2 - 1) and (32 / 2 - 1), over m p (1 - p) = 25 -> mean (-1 + 15) / 2 / 25.
    assert found["logit_sd"] == pytest.approx(np.sqrt(7 / 25))


def test_runs_at_zero_or_full_success_say_nothing_of_overdispersion() -> None:
    found = spread.test_seed_overdispersion(_evaluations({(REF, 0): [0, 0, 0], (NEG, 0): [100, 100, 100]}))
    assert found["df"] == 0 and np.isnan(found["dispersion"]) and np.isnan(found["logit_sd"])


def test_binomial_test_seeds_have_a_dispersion_near_one() -> None:
    rng = np.random.default_rng(3)
    runs = {(REF, seed): list(rng.binomial(100, 0.4, 5)) for seed in range(400)}
    found = spread.test_seed_overdispersion(_evaluations(runs))
    assert found["dispersion"] == pytest.approx(1.0, abs=0.1) and found["logit_sd"] < 0.1


def test_effect_to_noise_is_the_paired_contrasts_mean_over_its_sd_with_fewer_episodes_better() -> None:
    seeds = _seeds({REF: [20, 40, 60], NEG: [40, 50, 90]},
                   times={REF: [2000.0, 3000.0, 4000.0], NEG: [1000.0, 3000.0, 2000.0]})
    rows = spread.effect_to_noise(seeds).set_index(["cell", "quantity"])
    contrast = logit((np.array([40, 50, 90]) + 0.5) / 100) - logit((np.array([20, 40, 60]) + 0.5) / 100)
    assert rows.loc[(NEG, "logit success"), "ratio"] == pytest.approx(contrast.mean() / contrast.std(ddof=1))
    faster = -(np.log([1000.0, 3000.0, 2000.0]) - np.log([2000.0, 3000.0, 4000.0]))
    assert rows.loc[(NEG, "log episodes to 50%"), "mean"] == pytest.approx(faster.mean())
    assert REF not in rows.index.get_level_values("cell")


def test_curve_effects_smooth_each_run_and_compare_cells_point_by_point() -> None:
    curves = pd.DataFrame([
        {"cell": cell, "train_seed": seed, "episodes": 160 * (point + 1), "test_success_rate": rate}
        for cell, rates in ((REF, [[0.1, 0.3], [0.2, 0.4]]), (NEG, [[0.3, 0.5], [0.2, 0.8]]))
        for seed, seed_rates in enumerate(rates) for point, rate in enumerate(seed_rates)])
    rows = spread.curve_effects(curves, window=2).set_index("episodes")
    assert rows.loc[160, "reference_success"] == pytest.approx(0.15)
    assert rows.loc[320, "reference_success"] == pytest.approx(np.mean([0.2, 0.3]))  # running means of 2 points
    contrast = logit(np.array([0.4, 0.5])) - logit(np.array([0.2, 0.3]))
    assert rows.loc[320, f"ratio {NEG}"] == pytest.approx(contrast.mean() / contrast.std(ddof=1))


def _benchmark(path, cpu_time: float, wall: float) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"s\th:m:s\tmax_rss\tcpu_time\n{wall}\t0:00:00\t100.0\t{cpu_time}\n")


def _summary(path, parts: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"provenance": {"code_parts": [{"from_episode": 800 * k} for k in range(parts)]}}))


def test_a_trainings_cost_leaves_out_the_resumed_ones(tmp_path) -> None:
    """Three trainings, one resumed (two code parts): its benchmark file holds its last job's
    CPU time alone, so the mean is over the other two; the evaluations are per training of
    all three."""
    for cell, seed, cpu, wall, parts in (("P100_B0_REF", 0, 3600.0, 7200.0, 1), ("P100_B0_REF", 1, 900.0, 1000.0, 2),
                                         ("P50_B1_B", 0, 5400.0, 9000.0, 1)):
        _benchmark(tmp_path / "benchmarks" / "train" / cell / f"seed{seed}.tsv", cpu, wall)
        _summary(tmp_path / "cells" / cell / f"seed{seed}" / "train.json", parts)
        _benchmark(tmp_path / "benchmarks" / "evaluate" / cell / f"seed{seed}-test1001.tsv", 36.0, 40.0)
    cost = spread.training_cost(tmp_path)
    assert cost == pytest.approx({"trainings": 2, "resumed_trainings_left_out": 1, "train_cpu_hours": 1.25,
                                  "train_wall_hours": 2.25, "evaluate_cpu_hours": 0.01})
    assert not spread.trained_in_one_job(tmp_path / "cells" / "P100_B0_REF" / "seed1" / "train.json")
    assert not spread.trained_in_one_job(tmp_path / "cells" / "P100_B0_REF" / "seed9" / "train.json")  # no summary


def test_a_run_with_no_training_in_one_job_has_no_cost(tmp_path) -> None:
    _benchmark(tmp_path / "benchmarks" / "train" / "P100_B0_REF" / "seed0.tsv", 900.0, 1000.0)
    _summary(tmp_path / "cells" / "P100_B0_REF" / "seed0" / "train.json", 2)
    assert spread.training_cost(tmp_path) == {}
