"""The columns of every CSV file the pipeline writes under results/<run>/, written out by hand.

This is the one place that fixes what users read: the tests compare the files the real code
writes with these lists, never with the code's own column constants, so a column deleted,
renamed or moved in the code fails them (tests/test_output_columns.py). A column changed on
purpose is changed here, in the one list of its file, and in the docs that describe it.
"""

from __future__ import annotations

# ---- table.csv and seeds.csv: one list each (docs/STATISTICS.md and README describe them) ----
TABLE = (
    "id", "cell", "P", "B", "N", "env", "horizon", "episodes", "train_seeds", "test_episodes",
    "test_reward_mean", "test_reward_std", "test_success_mean", "test_success_std",
    "test_success_ci_low", "test_success_ci_high", "test_success_wilson_low", "test_success_wilson_high",
    "test_success_median", "test_success_median_low", "test_success_median_high", "seed_sd_success",
    "train_reward", "train_success", "auc_test_success", "episodes_to_50", "reached_50", "episodes_to_90",
    "reached_90",
)
SEEDS = (
    "cell", "P", "B", "N", "train_seed", "test_episodes", "test_successes", "test_success", "test_reward",
    "train_reward", "train_success", "episodes", "auc_test_success", "episodes_to_50", "reached_50",
    "episodes_to_90", "reached_90", "realised_pressure",
)
# ---- the other tables of the aggregate step ----
CURVES = (
    "cell", "P", "B", "N", "train_seed", "epoch", "episodes", "updates", "train_reward", "train_success_rate",
    "test_reward", "test_success_rate",
)
EVALUATIONS = (
    "cell", "P", "B", "N", "train_seed", "test_seed", "test_episodes", "test_successes", "test_reward",
    "test_success_rate",
)
STAGE_REWARDS = (
    "cell", "P", "B", "N", "train_seed", "source", "goal", "stage", "steps", "reward_sum", "bonus_steps",
    "drawn_steps",
)
TIMING = ("cell", "train_seed", "episodes", "seconds", "device")
PROVENANCE = (
    "cell", "train_seed", "git_commit", "git_dirty", "hostname", "cpu", "torch_threads", "device_name", "platform",
    "code_parts",
)
# ---- the analysis step ----
COMPARISON = (
    "cell", "P", "B", "N", "paper_id", "status", "paper_suspicious", "basis", "train_seeds",
    "test_reward_paper", "test_reward_reproduced", "test_reward_difference", "test_reward_pi_low",
    "test_reward_pi_high", "test_reward_paper_in_pi",
    "test_success_paper", "test_success_reproduced", "test_success_difference", "test_success_pi_low",
    "test_success_pi_high", "test_success_paper_in_pi",
    "train_reward_paper", "train_reward_reproduced", "train_reward_difference", "train_reward_pi_low",
    "train_reward_pi_high", "train_reward_paper_in_pi",
    "train_success_paper", "train_success_reproduced", "train_success_difference", "train_success_pi_low",
    "train_success_pi_high", "train_success_paper_in_pi",
)
CLAIMS = (
    "claim", "statement", "test", "method", "estimate", "p_support", "p_contradict", "p_value", "p_adjusted",
    "look", "alpha", "n", "n_unit", "min_seeds", "verdict", "note",
)
REWARD_CHECK = (
    "cell", "P", "B", "N", "source", "goal", "stage", "steps", "expected_per_step", "measured_per_step",
    "expected_bonus_rate", "bonus_rate", "expected_bonus_steps", "bonus_steps", "drawn_rate", "rate_z",
    "reward_residual", "flagged",
)
# ---- Fig. 1's episode and the benchmark presets' curve ----
EPISODE_EXAMPLE = ("step", "reward", "bonus_drawn", "reward_with_bonus")
BENCHMARK = ("epochs_trained", "episodes", "seeds", "median", "low", "high", "published", "difference",
             "published_curve")
# ---- what each training writes (the study's finished trainings must stay readable) ----
CELL_CURVE = ("epoch", "episodes", "updates", "train_reward", "train_success_rate", "test_reward",
              "test_success_rate")
CELL_TIMING = ("epoch", "seconds")

# Every CSV file, by its path under results/<run>/ (the per-cell ones as the rules' patterns).
PINNED_COLUMNS = {
    "table.csv": TABLE,
    "seeds.csv": SEEDS,
    "curves.csv": CURVES,
    "evaluations.csv": EVALUATIONS,
    "stage_rewards.csv": STAGE_REWARDS,
    "timing.csv": TIMING,
    "provenance.csv": PROVENANCE,
    "comparison.csv": COMPARISON,
    "claims.csv": CLAIMS,
    "reward_check.csv": REWARD_CHECK,
    "episode_example.csv": EPISODE_EXAMPLE,
    "benchmark.csv": BENCHMARK,
    "cells/{cell}/seed{seed}/curve.csv": CELL_CURVE,
    "cells/{cell}/seed{seed}/timing.csv": CELL_TIMING,
}
