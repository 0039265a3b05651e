"""Forged model and checkpoint files: valid in form, checksum recomputed, hostile in content.

A checksum proves a file intact, not sensible, and anyone can recompute it. Each case here
is a file an attacker or a careless tool could write: nesting deep enough to exhaust the
parser, a shape whose size overflows, weights or statistics that are NaN, a seed beyond 32
bits, settings that would allocate far more than the file holds. Each gets one line (a
model) or a fresh start (a checkpoint), never a traceback or a silently wrong number.
"""

from __future__ import annotations

import io
import json
import struct
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from bonus_her import cli
from bonus_her.files.checkpoint import CorruptCheckpoint, load_checkpoint
from bonus_her.files.model import load_model
from bonus_her.files.run_files import TrainOutputs
from bonus_her.files.tensorfile import DIGEST_KEY, DOCUMENT_KEY, TensorFileError, _digest, load_tree, save_tree
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.study.layout import checkpoint_name
from bonus_her.training.train import Trainer, train_cell

TINY = {"episodes": 4, "n_cycles": 1, "n_batches": 2, "batch_size": 16, "n_test_rollouts": 1,
        "hidden_units": 16, "buffer_size": 600, "env_id": "FetchReach-v4", "horizon": 10}
CELL = Cell.parse("100:0:REF")
DEEP = 100_000


def raw_tensor_file(path: Path, header: bytes, data: bytes = b"") -> Path:
    path.write_bytes(struct.pack("<Q", len(header)) + header + data)
    return path


def forged_document_file(path: Path, document: str) -> Path:
    """A tensor file without arrays whose document is `document`, its checksum recomputed."""
    header = json.dumps({"__metadata__": {DOCUMENT_KEY: document, DIGEST_KEY: _digest(document, {})}}).encode()
    return raw_tensor_file(path, header)


def test_a_header_nested_too_deeply_is_refused(tmp_path):
    path = raw_tensor_file(tmp_path / "deep.safetensors", b'{"a":' + b"[" * DEEP + b"]" * DEEP + b"}")
    with pytest.raises(TensorFileError, match="nested too deeply"):
        load_tree(path)


def test_a_document_nested_too_deeply_is_refused_though_its_checksum_is_right(tmp_path):
    path = forged_document_file(tmp_path / "deep.safetensors", "[" * DEEP + "]" * DEEP)
    with pytest.raises(TensorFileError, match="nested too deeply"):
        load_tree(path)


@pytest.mark.parametrize("shape", [[2**62, 4], [2**40, 2**40], [-1, -16], [True, 4], [4.0, 1], [1] * 9])
def test_a_forged_shape_is_refused_before_anything_is_allocated(tmp_path, shape):
    document = "{}"
    header = json.dumps({"__metadata__": {DOCUMENT_KEY: document, DIGEST_KEY: "0" * 64},
                         "w": {"dtype": "F32", "shape": shape, "data_offsets": [0, 16]}}).encode()
    path = raw_tensor_file(tmp_path / "shape.safetensors", header, b"\0" * 16)
    with pytest.raises(TensorFileError, match="array 'w'"):
        load_tree(path)


def tiny_model(tmp_path: Path) -> Path:
    out = tmp_path / "trained"
    train_cell(CELL, TrainConfig(**TINY), seed=0, outputs=TrainOutputs.in_directory(out), log=io.StringIO())
    return out / "model.safetensors"


def forge_model(model: Path, change) -> Path:
    tree = load_tree(model)
    change(tree)
    forged = model.with_name("forged.safetensors")
    save_tree(forged, tree)
    return forged


def evaluate_one_line(model: Path, tmp_path: Path, capsys) -> str:
    out = tmp_path / "eval.json"
    code = cli.main(["evaluate", "--model", str(model), "--seed", "1", "--episodes", "1", "--out", str(out)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1, lines
    assert not out.exists()
    return lines[0]


def set_first_actor_weight(value: float):
    def change(tree):
        name = next(iter(tree["actor"]))
        tree["actor"][name] = torch.full_like(tree["actor"][name], value)
    return change


def set_normaliser_sum(value: float):
    def change(tree):
        tree["obs_normalizer"]["sum"] = np.full_like(tree["obs_normalizer"]["sum"], value)
    return change


def set_normaliser_sumsq(value: float):
    def change(tree):
        tree["goal_normalizer"]["sumsq"] = np.full_like(tree["goal_normalizer"]["sumsq"], value)
    return change


def zero_normaliser_count(tree):
    tree["obs_normalizer"]["count"] = 0  # beside the sums of a trained run's thousands of rows


def set_seed(value):
    def change(tree):
        tree["seed"] = value
    return change


def oversize_network(tree):
    tree["config"]["hidden_units"] = 65_536
    tree["config"]["hidden_layers"] = 64


@pytest.mark.parametrize(("change", "message"), [
    (set_first_actor_weight(float("nan")), "actor weights that are not finite"),
    (set_first_actor_weight(float("inf")), "actor weights that are not finite"),
    (set_normaliser_sum(float("nan")), "normaliser statistics that are not finite"),
    (set_normaliser_sumsq(-1.0), "goal normaliser statistics with a negative sum of squares"),
    (zero_normaliser_count, "observation normaliser statistics with a count of 0 beside non-zero sums"),
    (set_seed(2**70), "training seed"),
    (set_seed(-1), "training seed"),
    (oversize_network, "do not fit its own settings"),
], ids=["nan-actor", "inf-actor", "nan-normaliser", "negative-sumsq", "count-0-with-sums", "70-bit-seed",
        "negative-seed", "65536x64-network"])
def test_a_forged_model_is_refused_in_one_line(tmp_path, capsys, change, message):
    forged = forge_model(tiny_model(tmp_path), change)
    started = time.perf_counter()
    line = evaluate_one_line(forged, tmp_path, capsys)
    assert message in line and str(forged) in line
    # Refused before building anything: a 65,536 x 64 network would take minutes and a terabyte.
    assert time.perf_counter() - started < 30


def test_the_pipelines_evaluation_refuses_the_model_of_another_training(tmp_path):
    """Another cell's model dropped into a cell folder, another seed's, or one of other
    settings: the evaluate job names the model, and retraining the cell mends it."""
    from bonus_her.files.model import ModelFileError, ModelIdentity
    from bonus_her.training.evaluate import evaluate_to_file

    model, out = tiny_model(tmp_path), tmp_path / "eval.json"
    settings = TrainConfig(**TINY).sha256()
    for belongs, where in [(ModelIdentity(Cell.parse("0:+1:B"), 0, settings), f"cell 0:+1:B seed 0, settings {settings[:12]}"),
                           (ModelIdentity(CELL, 1, settings), f"cell 100:0:REF seed 1, settings {settings[:12]}"),
                           (ModelIdentity(CELL, 0, "0" * 64), "cell 100:0:REF seed 0, settings 000000000000")]:
        with pytest.raises(ModelFileError) as error:
            evaluate_to_file(model, seed=1001, episodes=1, out=out, trained_as=belongs)
        assert str(error.value) == (f"model file '{model}' is the model of cell 100:0:REF seed 0, settings "
                                    f"{settings[:12]}, where {where} belongs (another training's model); retrain its cell")
        assert not out.exists()
    result = evaluate_to_file(model, seed=1001, episodes=1, out=out, trained_as=ModelIdentity(CELL, 0, settings))
    assert (result["cell"], result["train_seed"], result["config_sha256"]) == (CELL.label, 0, settings)


def test_weights_of_the_wrong_shape_for_the_env_are_refused(tmp_path, capsys):
    def other_env(tree):
        tree["config"]["env_id"] = "FetchPush-v4"  # 25 observations where the weights take FetchReach's 10
    line = evaluate_one_line(forge_model(tiny_model(tmp_path), other_env), tmp_path, capsys)
    assert "do not fit its own settings" in line and "FetchPush-v4" in line


def plant_checkpoint(tmp_path: Path, write) -> tuple[Path, Path]:
    config_path = tmp_path / "tiny.yaml"
    config_path.write_text(yaml.safe_dump(TINY))
    checkpoints = tmp_path / "ckpt"
    checkpoints.mkdir()
    planted = checkpoints / checkpoint_name(CELL, 0, TrainConfig(**TINY))
    write(planted)
    return config_path, checkpoints


def train_over_planted(tmp_path: Path, capsys, write) -> str:
    config_path, checkpoints = plant_checkpoint(tmp_path, write)
    code = cli.main(["train", "--cell", CELL.label, "--config", str(config_path), "--out", str(tmp_path / "out"),
                     "--checkpoint-dir", str(checkpoints)])
    stderr = capsys.readouterr().err
    assert code == 0, stderr
    assert (tmp_path / "out" / "train.json").exists()
    complaints = [line for line in stderr.splitlines() if "unusable" in line and "starting over" in line]
    assert len(complaints) == 1, stderr
    return complaints[0]


def test_a_checkpoint_nested_too_deeply_starts_the_run_over(tmp_path, capsys):
    complaint = train_over_planted(tmp_path, capsys,
                                   lambda path: forged_document_file(path, "[" * DEEP + "]" * DEEP))
    assert "nested too deeply" in complaint


def test_a_checkpoint_with_a_forged_shape_starts_the_run_over(tmp_path, capsys):
    def write(path):
        header = json.dumps({"__metadata__": {DOCUMENT_KEY: "{}", DIGEST_KEY: "0" * 64},
                             "w": {"dtype": "F32", "shape": [2**62, 4], "data_offsets": [0, 16]}}).encode()
        raw_tensor_file(path, header, b"\0" * 16)
    assert "array 'w'" in train_over_planted(tmp_path, capsys, write)


def test_a_checkpoint_with_a_nan_actor_is_not_resumed(tmp_path, capsys):
    """The checkpoint of a real run of these very settings, its actor set to NaN: resuming it
    would finish with a NaN model and exit 0."""
    def write(path):
        trainer = Trainer(CELL, TrainConfig(**TINY), seed=0)
        state = trainer.state_dict()
        name = next(iter(state["agent"]["actor"]))
        state["agent"]["actor"][name] = torch.full_like(state["agent"]["actor"][name], float("nan"))
        from bonus_her.files.checkpoint import save_checkpoint
        save_checkpoint(path, state)
    complaint = train_over_planted(tmp_path, capsys, write)
    assert "not finite" in complaint
    model = load_model(tmp_path / "out" / "model.safetensors")
    assert all(bool(torch.isfinite(value).all()) for value in model.actor.values())


def test_a_checkpoint_nested_too_deeply_is_corrupt_not_a_crash(tmp_path):
    path = forged_document_file(tmp_path / "deep.ckpt", "[" * DEEP + "]" * DEEP)
    with pytest.raises(CorruptCheckpoint, match="nested too deeply"):
        load_checkpoint(path)


def test_a_second_training_on_the_same_out_stops_in_one_line(tmp_path, capsys):
    """flock conflicts between two open file descriptions, in one process as in two."""
    import fcntl

    config_path = tmp_path / "tiny.yaml"
    config_path.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".lock", "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        code = cli.main(["train", "--cell", CELL.label, "--config", str(config_path), "--out", str(out)])
        lines = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and "is in use by another training" in lines[0], lines
        assert not (out / "train.json").exists()
    assert cli.main(["train", "--cell", CELL.label, "--config", str(config_path), "--out", str(out)]) == 0
    assert (out / "train.json").exists()


class CliTrainingOnEpoch(io.StringIO):
    """The log of a pipeline job's training that, when the training reports its first epoch,
    starts a CLI training of the same cell on the job's output folder (the two writers)."""

    def __init__(self, argv: list[str]) -> None:
        super().__init__()
        self.argv, self.code = argv, None

    def write(self, text: str) -> int:
        if self.code is None and "epoch 1/" in text:
            self.code = cli.main(self.argv)
        return super().write(text)


def test_a_cli_training_into_a_folder_the_pipeline_is_training_stops_in_one_line(tmp_path, capsys):
    """The pipeline's train job (train_cell as workflow/scripts/train.py calls it) holds the
    same lock on its cell folder as the CLI: the CLI is refused, the job's files are its own."""
    config = TrainConfig(**TINY)
    config_path = tmp_path / "tiny.yaml"
    config_path.write_text(yaml.safe_dump(TINY))
    folder = tmp_path / "results" / "cells" / CELL.dirname / "seed0"
    log = CliTrainingOnEpoch(["train", "--cell", CELL.label, "--seed", "1", "--config", str(config_path),
                              "--out", str(folder), "--force"])
    summary = train_cell(CELL, config, seed=0, outputs=TrainOutputs.in_directory(folder),
                         checkpoint=tmp_path / "results" / "checkpoints" / "run.ckpt", log=log)
    lines = capsys.readouterr().err.strip().splitlines()
    assert log.code == 2 and len(lines) == 1 and "is in use by another training" in lines[0], lines
    assert json.loads((folder / "train.json").read_text()) == json.loads(json.dumps(summary))
    assert summary["seed"] == 0


# Nine levels of nine aliases: 9**9 (387 million) strings once expanded, a few hundred bytes as YAML.
ALIAS_BOMB = "horizon:\n  a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"  {name}: &{name} [{', '.join([f'*{previous}'] * 9)}]\n"
    for previous, name in zip("abcdefgh", "bcdefghi"))


@pytest.mark.parametrize(("text", "fragment"), [
    ("horizon: " + "9" * 400 + "\n", "horizon = 9999"),
    ("n_batches: " + "1" * 400 + "\n", "n_batches = 1111"),
    (ALIAS_BOMB, "horizon = {'a': ["),
], ids=["400-digit-horizon", "400-digit-n_batches", "yaml-alias-bomb"])
def test_a_hostile_setting_gets_one_short_line(tmp_path, capsys, text, fragment):
    config_path = tmp_path / "hostile.yaml"
    config_path.write_text(text)
    code = cli.main(["train", "--cell", CELL.label, "--config", str(config_path), "--out", str(tmp_path / "out")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and fragment in lines[0] and len(lines[0]) < 300, lines
    assert not (tmp_path / "out").exists()


def test_evaluation_episodes_have_an_upper_bound(tmp_path, capsys):
    model = tiny_model(tmp_path)
    code = cli.main(["evaluate", "--model", str(model), "--seed", "1", "--episodes", str(10**15),
                     "--out", str(tmp_path / "e.json")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "1..10000000" in lines[0], lines
