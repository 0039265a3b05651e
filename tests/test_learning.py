"""The algorithm is right, not only running: HER solves FetchReach within a short training."""

import pytest

from bonus_her.files.run_files import TrainOutputs
from bonus_her.study.cells import REFERENCE
from bonus_her.study.config import TrainConfig
from bonus_her.training.evaluate import evaluate_model
from bonus_her.training.train import train_cell


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["fp32", "bf16"])
def test_fetch_reach_is_learned(tmp_path, precision):
    config = TrainConfig(env_id="FetchReach-v4", horizon=50, n_cycles=10, episodes=120, precision=precision)
    summary = train_cell(REFERENCE, config, seed=0, outputs=TrainOutputs.in_directory(tmp_path))
    result = evaluate_model(tmp_path / "model.safetensors", seed=2024, episodes=100)
    print(f"{precision}: FetchReach test success {result['test_success_rate']:.3f} after 120 episodes")
    assert result["test_success_rate"] >= 0.9, result["test_success_rate"]
    # A random policy almost never ends within 5 cm of a random goal: training must have moved it.
    assert summary["train_success_rate"] < result["test_success_rate"]
