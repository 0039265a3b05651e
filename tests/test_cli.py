"""User errors exit non-zero with one line naming the bad value, never a traceback."""

import json
import subprocess
import sys

import pytest
import torch


def bonus_her(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bonus_her.cli", *args], capture_output=True, text=True, timeout=120, cwd=cwd)


def assert_one_line_error(result: subprocess.CompletedProcess, *fragments: str) -> None:
    assert result.returncode != 0
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


@pytest.mark.parametrize(
    ("cell", "fragments"),
    [
        ("150:-1:NG", ("150", "0..100")),
        ("50:-1:XY", ("'XY'", "NG, G, B, REF")),
        ("50:x:NG", ("'x'", "not an integer")),
    ],
)
def test_bad_cell(tmp_path, cell, fragments):
    assert_one_line_error(bonus_her("train", "--cell", cell, "--out", str(tmp_path / "o"), "--episodes", "1"), *fragments)
    assert not (tmp_path / "o").exists()


def test_unknown_env(tmp_path):
    result = bonus_her("train", "--cell", "100:0:REF", "--out", str(tmp_path / "o"), "--env", "FetchSlid-v4", "--episodes", "1")
    assert_one_line_error(result, "'FetchSlid-v4'", "FetchSlide-v4")


def test_unknown_config_key(tmp_path):
    config = tmp_path / "c.yaml"
    config.write_text("batchsize: 12\n")
    result = bonus_her("train", "--cell", "100:0:REF", "--out", str(tmp_path / "o"), "--config", str(config))
    assert_one_line_error(result, "'batchsize'", "batch_size")


def test_missing_model(tmp_path):
    result = bonus_her("evaluate", "--model", str(tmp_path / "none.pt"), "--seed", "1", "--episodes", "2", "--out", str(tmp_path / "e.json"))
    assert_one_line_error(result, "none.pt", "does not exist")


@pytest.mark.parametrize(
    ("content", "complaint"),
    [(b"not a model at all", "not a usable bonus-her model"), (None, "pickle-based format")],
    ids=["garbage", "torch-pickle"],
)
def test_foreign_model(tmp_path, content, complaint):
    model = tmp_path / "model.safetensors"
    if content is None:
        torch.save({"weights": torch.zeros(3)}, model)
    else:
        model.write_bytes(content)
    result = bonus_her("evaluate", "--model", str(model), "--seed", "1", "--episodes", "2", "--out", str(tmp_path / "e.json"))
    assert_one_line_error(result, "model.safetensors", complaint)
    assert not (tmp_path / "e.json").exists()


def test_negative_episodes_rejected_by_argparse(tmp_path):
    result = bonus_her("train", "--cell", "100:0:REF", "--out", str(tmp_path / "o"), "--episodes", "-3")
    assert result.returncode == 2 and "-3 is not allowed" in result.stderr


def test_train_then_evaluate_smoke(tmp_path):
    """A run shorter than one cycle still trains, tests, and yields an evaluable model."""
    out = tmp_path / "cell"
    train = bonus_her("train", "--cell", "0:+1:B", "--out", str(out), "--episodes", "3")
    assert train.returncode == 0, train.stderr
    summary = json.loads((out / "train.json").read_text())
    assert summary["episodes"] == 4 and summary["updates"] == 40  # one cycle covers 3 episodes
    for key in ("cell", "train_reward", "train_success_rate", "episodes", "updates", "seconds", "config_sha256", "provenance"):
        assert key in summary
    assert "epoch 1/1" in train.stderr
    result = bonus_her("evaluate", "--model", str(out / "model.safetensors"), "--seed", "11", "--episodes", "3", "--out", str(tmp_path / "e.json"))
    assert result.returncode == 0, result.stderr
    evaluation = json.loads((tmp_path / "e.json").read_text())
    assert evaluation["episodes"] == 3 and len(evaluation["returns"]) == 3 and evaluation["seed"] == 11
    assert -60 <= evaluation["test_reward"] <= 0 and evaluation["env"] == "FetchSlide-v4"


def test_cuda_where_it_is_not_usable_is_refused_in_one_line_before_anything_is_written(tmp_path):
    if torch.cuda.is_available():
        pytest.skip("CUDA is usable here")
    config = tmp_path / "gpu.yaml"
    config.write_text("training:\n  device: cuda\n")  # a pipeline config's training block
    for asked in (["--device", "cuda"], ["--config", str(config)]):
        result = bonus_her("train", "--cell", "100:0:REF", "--out", str(tmp_path / "o"), "--episodes", "1", *asked)
        assert_one_line_error(result, "device 'cuda' was asked for but torch ", "CUDA not usable", "allowed here: auto, cpu")
        assert not (tmp_path / "o").exists()


def test_auto_device_trains_on_cuda_where_usable_else_on_the_cpu_saying_why(tmp_path):
    from bonus_her.agent.device import torch_cuda

    cuda = torch_cuda()
    out = tmp_path / "cell"
    result = bonus_her("train", "--cell", "100:0:REF", "--out", str(out), "--episodes", "1", "--device", "auto")
    assert result.returncode == 0, result.stderr
    fell_back = f"device auto: training on the CPU: {cuda.describe()}" in result.stderr.splitlines()
    assert fell_back == (not cuda.usable)
    summary = json.loads((out / "train.json").read_text())
    assert summary["config"]["device"] == "auto"
    assert summary["device"] == summary["provenance"]["device"] == ("cuda" if cuda.usable else "cpu")
    assert summary["provenance"]["cuda"] == cuda.describe()


def test_version_names_torchs_build_whether_cuda_is_usable_and_whether_the_cpu_has_bf16_units():
    from bonus_her import __version__
    from bonus_her.agent.device import cpu_bf16_flags, describe_bf16, torch_cuda

    result = bonus_her("--version")
    assert result.returncode == 0 and result.stdout.splitlines() == [
        f"bonus-her {__version__}", torch_cuda().describe(), describe_bf16(cpu_bf16_flags())]
    assert result.stdout.splitlines()[1].startswith(f"torch {torch.__version__} (")


def test_version_without_torch_says_so(monkeypatch, capsys):
    """A driver environment (Snakemake and the pure-Python packages) has no torch to ask."""
    import importlib.util

    from bonus_her import __version__, cli

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *rest: None if name == "torch" else find_spec(name, *rest))
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.splitlines() == [f"bonus-her {__version__}", "torch: not installed"]


def test_train_help_lists_every_setting_with_its_default():
    from dataclasses import fields

    from bonus_her.study.config import TrainConfig

    result = bonus_her("train", "--help")
    assert result.returncode == 0
    lines = {line.split()[0]: line.split()[1] for line in result.stdout.splitlines()
             if line.startswith("  ") and len(line.split()) > 2}
    for spec in fields(TrainConfig):
        assert lines.get(spec.name) == str(spec.default), spec.name


def test_a_cell_directory_name_means_its_cell():
    from bonus_her.study.cells import Cell

    assert Cell.parse("P50_B-5_NG") == Cell.parse("50:-5:NG")
    assert Cell.parse("P0_B1_B") == Cell.parse("0:+1:B")
    assert Cell.parse(" P100_B0_REF ") == Cell.parse("100:0:REF")
