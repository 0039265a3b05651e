"""Model and checkpoint files from someone else can never run code, and damage is reported.

A pickle whose __reduce__ runs a shell command is the classic payload: torch.load with
weights_only=False or pickle.load would create the marker file. The tests plant such
payloads where bonus-her reads models and checkpoints and check that the marker never
appears and the user gets one line.
"""

from __future__ import annotations

import hashlib
import io
import os
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from bonus_her import cli
from bonus_her.files.checkpoint import CorruptCheckpoint, load_checkpoint, save_checkpoint
from bonus_her.files.model import load_model
from bonus_her.files.tensorfile import TensorFileError, load_tree, save_tree
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.study.layout import checkpoint_name

TINY = {"episodes": 4, "n_cycles": 1, "n_batches": 2, "batch_size": 16, "n_test_rollouts": 1,
        "hidden_units": 16, "buffer_size": 600, "env_id": "FetchReach-v4", "horizon": 10}


class Payload:
    """Unpickling this runs `touch marker`."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def payload_bytes(marker: Path, container: str) -> bytes:
    content = {"format": "bonus-her-model/1", "cell": "100:0:REF", "actor": Payload(marker)}
    if container == "torch":
        buffer = io.BytesIO()
        torch.save(content, buffer)
        return buffer.getvalue()
    return pickle.dumps(content)


def test_the_payload_really_runs_code_when_unpickled(tmp_path):
    """The control: without this, a test that finds no marker would prove nothing."""
    marker = tmp_path / "marker"
    pickle.loads(payload_bytes(marker, "pickle"))
    assert marker.exists()


@pytest.mark.parametrize("container", ["torch", "pickle"])
def test_evaluate_never_unpickles_a_model(tmp_path, capsys, container):
    marker = tmp_path / "marker"
    model = tmp_path / "model.safetensors"
    model.write_bytes(payload_bytes(marker, container))
    code = cli.main(["evaluate", "--model", str(model), "--seed", "1", "--episodes", "1", "--out", str(tmp_path / "e.json")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "pickle-based format" in lines[0], lines
    assert not marker.exists()


def old_format_checkpoint(marker: Path) -> bytes:
    """A checkpoint of bonus-her 0.1's layout, valid magic and sha256 included: the hash had
    no key, so anyone could make one that passed its check."""
    payload = payload_bytes(marker, "torch")
    return b"BONUSHER-CKPT-2\n" + hashlib.sha256(payload).digest() + payload


def test_resume_never_unpickles_a_checkpoint(tmp_path, capsys):
    marker = tmp_path / "marker"
    config_path = tmp_path / "tiny.yaml"
    config_path.write_text(yaml.safe_dump(TINY))
    config = TrainConfig(**TINY)
    checkpoints = tmp_path / "ckpt"
    checkpoints.mkdir()
    planted = checkpoints / checkpoint_name(Cell.parse("100:0:REF"), 0, config)
    planted.write_bytes(old_format_checkpoint(marker))
    code = cli.main(["train", "--cell", "100:0:REF", "--config", str(config_path), "--out", str(tmp_path / "out"),
                     "--checkpoint-dir", str(checkpoints)])
    stderr = capsys.readouterr().err
    complaints = [line for line in stderr.splitlines() if "unusable" in line]
    assert code == 0 and len(complaints) == 1 and "pickle-based format" in complaints[0], stderr
    assert not marker.exists()
    assert (tmp_path / "out" / "train.json").exists()


def test_tensor_file_round_trip_keeps_types_and_values(tmp_path):
    tree = {
        "weights": {"w": torch.arange(6, dtype=torch.float32).reshape(2, 3), "b": torch.zeros(0)},
        "stats": {"sum": np.array([1.5, -2.0]), "count": 7},
        "flags": np.array([True, False]),
        "rng": np.random.default_rng(3).bit_generator.state,
        "nested": [{"x": 1.25, "y": None, "z": "text"}, [1, 2]],
        "scalar": torch.tensor(3.0),
    }
    save_tree(tmp_path / "f.safetensors", tree)
    back = load_tree(tmp_path / "f.safetensors")
    assert isinstance(back["weights"]["w"], torch.Tensor) and torch.equal(back["weights"]["w"], tree["weights"]["w"])
    assert back["weights"]["b"].shape == (0,)
    assert isinstance(back["stats"]["sum"], np.ndarray) and back["stats"]["sum"].dtype == np.float64
    np.testing.assert_array_equal(back["flags"], tree["flags"])
    assert back["rng"] == tree["rng"]  # 128-bit integers survive JSON
    assert back["nested"] == [{"x": 1.25, "y": None, "z": "text"}, [1, 2]]
    assert back["scalar"].item() == 3.0


def test_model_files_are_valid_safetensors(tmp_path):
    """The reference parser reads the same arrays: the files open with standard tools."""
    safetensors_numpy = pytest.importorskip("safetensors.numpy")
    arrays = {"a": np.arange(5, dtype=np.float32), "b": np.ones((2, 2), np.float64), "c": np.array([True])}
    save_tree(tmp_path / "f.safetensors", arrays)
    loaded = safetensors_numpy.load_file(str(tmp_path / "f.safetensors"))
    assert set(loaded) == set(arrays)
    for name, array in arrays.items():
        np.testing.assert_array_equal(loaded[name], array)


def test_objects_that_are_not_plain_data_are_refused(tmp_path):
    with pytest.raises(TypeError, match="cannot store"):
        save_tree(tmp_path / "f.safetensors", {"payload": Payload(tmp_path / "m")})
    with pytest.raises(TypeError, match="not a string"):
        save_tree(tmp_path / "f.safetensors", {1: "int key"})
    assert not (tmp_path / "f.safetensors").exists()


def test_a_document_that_names_a_missing_array_is_refused(tmp_path):
    save_tree(tmp_path / "f.safetensors", {"a": np.zeros(2, np.float32)})
    data = bytearray((tmp_path / "f.safetensors").read_bytes())
    # Rename the array in the header only: the document's reference then points at nothing.
    position = data.index(b'"a":{"dtype"')
    data[position + 1:position + 2] = b"q"
    (tmp_path / "f.safetensors").write_bytes(bytes(data))
    with pytest.raises(TensorFileError, match="checksum mismatch|lacks"):
        load_tree(tmp_path / "f.safetensors")


def test_checkpoint_of_another_format_is_corrupt(tmp_path):
    save_tree(tmp_path / "c.ckpt", {"format": "something-else"})
    with pytest.raises(CorruptCheckpoint, match="not a bonus-her checkpoint"):
        load_checkpoint(tmp_path / "c.ckpt")
    save_checkpoint(tmp_path / "d.ckpt", {"x": 1})
    assert load_checkpoint(tmp_path / "d.ckpt") == {"x": 1}


def test_loading_the_model_never_imports_pickle_machinery(tmp_path, monkeypatch):
    """Belt and braces: model loading must not reach pickle or torch.load at all."""
    cli.main(["train", "--cell", "100:0:REF", "--episodes", "1", "--env", "FetchReach-v4",
              "--out", str(tmp_path / "cell")])

    def refuse(*args, **kwargs):
        raise AssertionError("unpickling was attempted")

    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)
    monkeypatch.setattr(torch, "load", refuse)
    model = load_model(tmp_path / "cell" / "model.safetensors")
    assert model.cell.label == "100:0:REF"


@pytest.mark.parametrize("header_bytes", [0x80, 0x280, 0x4B50])
def test_a_tensor_file_is_never_mistaken_for_a_pickle(tmp_path, header_bytes):
    """A header length whose first byte is a pickle or zip signature byte (0x80, 'P') must not
    make a valid model look like the old format."""
    from bonus_her.files.tensorfile import save_tree

    for padding in range(0, 200):
        tree = {"format": "x", "pad": "p" * padding, "a": np.zeros(1, np.float32)}
        save_tree(tmp_path / "m.safetensors", tree)
        data = (tmp_path / "m.safetensors").read_bytes()
        if int.from_bytes(data[:8], "little") & 0xFF == header_bytes & 0xFF:
            break
    else:
        pytest.skip("no padding gave that header length byte")
    from bonus_her.files.model import ModelFileError

    with pytest.raises(ModelFileError, match="not a bonus-her model \\(format 'x'"):
        load_model(tmp_path / "m.safetensors")
