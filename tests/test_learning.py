"""The algorithm is right, not only running: HER solves FetchReach within a short training."""

import pytest

from bonus_her.agent.device import cpu_bf16_flags
from bonus_her.files.run_files import TrainOutputs
from bonus_her.study.cells import REFERENCE
from bonus_her.study.config import TrainConfig
from bonus_her.training.evaluate import evaluate_model
from bonus_her.training.train import train_cell


# Without bfloat16 units the CPU emulates bf16 products: this training took 572 s against
# fp32's 49 s on a 2-core AMD EPYC (docs/CLUSTER.md), a third of the suite's time for an
# option nobody would pick there. test_ddpg checks bf16's arithmetic on every machine.
BF16 = pytest.param("bf16", marks=pytest.mark.skipif(
    not cpu_bf16_flags(), reason="no bfloat16 units on this CPU (AVX512-BF16 or AMX): bf16 is emulated, 12x slower"))


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["fp32", BF16])
def test_fetch_reach_is_learned(tmp_path, precision):
    config = TrainConfig(env_id="FetchReach-v4", horizon=50, n_cycles=10, episodes=120, precision=precision)
    summary = train_cell(REFERENCE, config, seed=0, outputs=TrainOutputs.in_directory(tmp_path))
    result = evaluate_model(tmp_path / "model.safetensors", seed=2024, episodes=100)
    print(f"{precision}: FetchReach test success {result['test_success_rate']:.3f} after 120 episodes")
    assert result["test_success_rate"] >= 0.9, result["test_success_rate"]
    # A random policy almost never ends within 5 cm of a random goal: training must have moved it.
    assert summary["train_success_rate"] < result["test_success_rate"]
