"""Same config and seed, same bits; a run killed with SIGKILL resumes to the same bits."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml

from bonus_her.files.model import load_model

TINY = {
    "episodes": 40, "n_cycles": 2, "n_batches": 4, "batch_size": 32, "n_test_rollouts": 1,
    "hidden_units": 32, "buffer_size": 60 * 8,
}


def train_command(tmp_path: Path, out: Path, cell: str = "50:-1:B") -> list[str]:
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY))
    return [
        sys.executable, "-m", "bonus_her.cli", "train", "--cell", cell, "--out", str(out),
        "--config", str(config), "--seed", "7", "--checkpoint-dir", str(tmp_path / "ckpt"),
    ]


def run(command) -> subprocess.CompletedProcess:
    return subprocess.run(command, capture_output=True, text=True, check=True, timeout=300)


def deterministic_outputs(out: Path) -> dict:
    summary = json.loads((out / "train.json").read_text())
    del summary["seconds"]  # wall time may differ
    # and so may the record of the run's parts: a resumed run has one per part.
    summary["code_parts"] = summary["provenance"].pop("code_parts")
    model = load_model(out / "model.safetensors")
    return {
        "model_bytes": (out / "model.safetensors").read_bytes(),
        "actor": model.actor,
        "critic": model.critic,
        "curve": (out / "curve.csv").read_text(),
        "summary": summary,
    }


def assert_identical(first: dict, second: dict) -> None:
    for name in ("actor", "critic"):
        for key in first[name]:
            assert torch.equal(first[name][key], second[name][key]), f"{name}.{key} differs"
    assert first["curve"] == second["curve"]
    strip = lambda summary: {key: value for key, value in summary.items() if key != "code_parts"}  # noqa: E731
    assert strip(first["summary"]) == strip(second["summary"])
    assert first["model_bytes"] == second["model_bytes"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> dict:
    tmp_path = tmp_path_factory.mktemp("reference")
    run(train_command(tmp_path, tmp_path / "out"))
    return deterministic_outputs(tmp_path / "out")


@pytest.mark.slow
def test_two_runs_are_bit_identical(tmp_path, uninterrupted):
    run(train_command(tmp_path, tmp_path / "out"))
    outputs = deterministic_outputs(tmp_path / "out")
    assert_identical(outputs, uninterrupted)
    assert len(outputs["curve"].splitlines()) == 1 + 5  # header + 40 episodes / 8 per epoch
    assert not list((tmp_path / "ckpt").glob("*.ckpt")), "the checkpoint must be deleted at the end"


def kill_after_first_checkpoint(tmp_path: Path, out: Path) -> Path:
    process = subprocess.Popen(train_command(tmp_path, out), stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    checkpoints: list[Path] = []
    while not checkpoints and time.monotonic() < deadline and process.poll() is None:
        checkpoints = list((tmp_path / "ckpt").glob("*.ckpt"))
        time.sleep(0.02)
    assert checkpoints and process.poll() is None, "the run ended before it could be killed"
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert not (out / "model.safetensors").exists()
    return checkpoints[0]


@pytest.mark.slow
def test_sigkill_then_rerun_resumes_bit_identical(tmp_path, uninterrupted):
    out = tmp_path / "out"
    kill_after_first_checkpoint(tmp_path, out)
    rerun = run(train_command(tmp_path, out))
    assert "resuming 50:-1:B seed 7" in rerun.stderr
    resumed = deterministic_outputs(out)
    assert_identical(resumed, uninterrupted)
    # The same code ran both parts; the second started from the first epoch's checkpoint.
    parts = resumed["summary"]["code_parts"]
    assert [part["from_episode"] for part in parts][0] == 0 and len(parts) == 2 and parts[1]["from_episode"] > 0
    assert parts[0]["git_commit"] == parts[1]["git_commit"] == uninterrupted["summary"]["code_parts"][0]["git_commit"]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("damage", "complaint"),
    [
        (lambda data: data[: len(data) // 2], "cut short"),
        (lambda data: data[:-100] + bytes([data[-100] ^ 1]) + data[-99:], "checksum mismatch"),
    ],
    ids=["truncated", "one-bit-flipped"],
)
def test_damaged_checkpoint_is_reported_and_training_starts_over(tmp_path, uninterrupted, damage, complaint):
    out = tmp_path / "out"
    checkpoint = kill_after_first_checkpoint(tmp_path, out)
    checkpoint.write_bytes(damage(checkpoint.read_bytes()))
    rerun = run(train_command(tmp_path, out))
    complaints = [line for line in rerun.stderr.splitlines() if "unusable" in line]
    assert len(complaints) == 1 and complaint in complaints[0], rerun.stderr
    assert "Traceback" not in rerun.stderr
    assert_identical(deterministic_outputs(out), uninterrupted)


def test_checkpoint_of_another_config_is_not_loaded(tmp_path):
    from bonus_her.files.checkpoint import CorruptCheckpoint
    from bonus_her.study.cells import Cell
    from bonus_her.study.config import TrainConfig
    from bonus_her.training.train import Trainer

    config = TrainConfig(**TINY)
    state = Trainer(Cell.parse("50:-1:B"), config, seed=7).state_dict()
    other = Trainer(Cell.parse("50:-1:B"), config.with_overrides(polyak=0.9), seed=7)
    with pytest.raises(CorruptCheckpoint, match="another cell, seed, configuration or device"):
        other.load_state_dict(state)
