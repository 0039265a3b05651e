"""The study preset (config/study.yaml) through the whole pipeline at a tiny budget.

Its grid, its env, its 8 workers and its curve point every n_cycles stay; the budget, the
networks and the test episodes shrink so that its 4 cells x 2 training seeds run in a few
minutes, as the first look of a design of blocks of 2 seeds. It checks that the preset's
shape reaches the claim tests: with 2 seeds each of the five claims is in the table at look
1, at that look's level, and names the number of training seeds its test needs there.
"""

from __future__ import annotations

import pandas as pd
import pytest
import yaml
from pipeline_helpers import snakemake, workdir

from bonus_her.analysis.claim_tests import min_seeds
from bonus_her.study.preset import read_study

pytestmark = pytest.mark.slow

SMOKE_TRAINING = {"episodes": 32, "n_batches": 2, "batch_size": 32, "hidden_units": 16, "buffer_size": 2000,
                  "n_test_rollouts": 1}


def test_the_study_preset_runs_end_to_end_at_a_tiny_budget(tmp_path):
    cwd = workdir(tmp_path / "study")
    config = yaml.safe_load((cwd / "config" / "study.yaml").read_text())
    preset = read_study(cwd, [cwd / "config" / "study.yaml"])
    config.update(run="study-smoke", train_seeds=[0, 1], test_seeds=[1001], test_episodes=4,
                  design={**config["design"], "block_seeds": 2, "spending": [0.025, 0.025]})
    config["training"].update(SMOKE_TRAINING)
    (cwd / "smoke.yaml").write_text(yaml.safe_dump(config, sort_keys=False))

    result = snakemake(cwd, "--configfile", "smoke.yaml", timeout=1500)
    assert result.returncode == 0, (result.stdout + result.stderr)[-4000:]

    results = cwd / "results" / "study-smoke"
    seeds = pd.read_csv(results / "seeds.csv")
    assert len(seeds) == len(preset.cells) * 2 == 8
    # The smoke budget is 2 cycles, less than the preset's epoch of n_cycles = 10: one curve
    # point per run, after the partial epoch, and the same for every run.
    points = pd.read_csv(results / "curves.csv").groupby(["cell", "train_seed"]).size()
    assert len(points) == 8 and (points == 1).all(), points.value_counts()
    claims = pd.read_csv(results / "claims.csv").set_index("claim")
    assert len(claims) == 5
    assert (claims["look"] == 1).all() and (claims["alpha"] == 0.025).all(), claims[["look", "alpha"]]
    # Claim 3 flips signs over pairs of seeds: it needs twice the seeds.
    needed = {claim: (2 if claim == 3 else 1) * min_seeds(0.025) for claim in claims.index}
    assert claims["verdict"].to_dict() == {claim: f"inconclusive: needs {n} training seeds" for claim, n in needed.items()}
    assert (results / "paper.pdf").stat().st_size > 0
