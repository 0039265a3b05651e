"""A catalogue of bad inputs and faults: each gets a non-zero exit, one line that names the bad
value, no traceback, and leaves every finished file as it was.

The CLI cases run `bonus_her.cli.main` in-process (the same code path as the console
command, without the interpreter start-up); the study cases call `load_study`, which the
Snakefile calls before building any job. A few cases go through the real `snakemake -n`
and the real console command to show the line reaches the user unchanged.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from bonus_her import cli
from bonus_her.common.errors import UserError
from bonus_her.study.preset import load_study

REPO = Path(__file__).resolve().parents[1]
TINY = {"episodes": 4, "n_cycles": 1, "n_batches": 2, "batch_size": 16, "n_test_rollouts": 1,
        "hidden_units": 16, "buffer_size": 600, "env_id": "FetchReach-v4", "horizon": 10}


# Nine levels of nine aliases: 9**9 (387 million) strings once expanded, a few hundred bytes as YAML.
ALIAS_BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{name}: &{name} [{', '.join([f'*{previous}'] * 9)}]\n" for previous, name in zip("abcdefgh", "bcdefghi"))


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A finished training of 50:-1:B, seed 3: the files no bad input may touch."""
    root = tmp_path_factory.mktemp("finished")
    (root / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    assert cli.main(["train", "--cell", "50:-1:B", "--seed", "3", "--config", str(root / "tiny.yaml"),
                     "--out", str(root / "cell")]) == 0
    return root


def fingerprint(root: Path) -> dict[str, str]:
    return {str(path.relative_to(root)): hashlib.sha256(path.read_bytes()).hexdigest()
            for path in sorted(root.rglob("*")) if path.is_file()}


def assert_one_line(capsys, code: int, *fragments: str) -> str:
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code != 0, captured.err
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err + captured.out
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def write_config(root: Path, text: str) -> Path:
    path = root / "settings.yaml"
    path.write_text(text)
    return path


# ---- bonus-her train ---------------------------------------------------------------------

TRAIN_ARGUMENTS = [
    (["--cell", "150:-1:NG"], ("150", "0..100")),
    (["--cell", "50:-1:XY"], ("'XY'", "NG, G, B, REF")),
    (["--cell", "50:x:NG"], ("'x'", "not an integer")),
    (["--cell", "50:-1"], ("'50:-1'", "P:B:N")),
    (["--cell", "50:5000:NG"], ("5000", "-1000..1000")),
    (["--cell", "100:3:REF"], ("100:3:REF", "100:0:REF")),
    (["--cell", "50:-1:B", "--seed", "-1"], ("seed -1", "0..4294967295")),
    (["--cell", "50:-1:B", "--seed", str(2**40)], (str(2**40), "0..4294967295")),
    (["--cell", "50:-1:B", "--seed", "1e3"], ("'1e3'", "not an integer")),
    (["--cell", "50:-1:B", "--episodes", "0"], ("0 is not allowed", "positive")),
    (["--cell", "50:-1:B", "--episodes", str(10**12)], ("episodes = 1000000000000", "<= 1e+09")),
    (["--cell", "50:-1:B", "--threads", "0"], ("0 is not allowed",)),
    (["--cell", "50:-1:B", "--env", "CartPole-v1"], ("'CartPole-v1'", "is not a supported sparse-reward Fetch task", "FetchSlide-v4")),
    (["--cell", "50:-1:B", "--env", "FetchSlid-v4"], ("'FetchSlid-v4'", "is not a supported sparse-reward Fetch task", "FetchPush-v4")),
    (["--cell", "50:-1:B", "--env", "FetchReachDense-v4"], ("'FetchReachDense-v4'", "FetchReach-v4")),
    (["--cell", "50:-1:B", "--device", "tpu"], ("'tpu'", "auto, cpu, cuda")),
]


@pytest.mark.parametrize(("arguments", "fragments"), TRAIN_ARGUMENTS, ids=lambda value: " ".join(value)
                         if isinstance(value, list) else None)
def test_bad_train_arguments(tmp_path, capsys, finished, arguments, fragments):
    before = fingerprint(finished)
    code = cli.main(["train", *arguments, "--out", str(tmp_path / "out")])
    assert_one_line(capsys, code, *fragments)
    assert not (tmp_path / "out").exists()
    assert fingerprint(finished) == before


TRAIN_SETTINGS = [
    ("actor_lr: .nan\n", ("actor_lr = nan", "> 0")),
    ("critic_lr: .inf\n", ("critic_lr = inf", "<= 1")),
    ("actor_lr: -0.001\n", ("actor_lr = -0.001", "> 0")),
    ("norm_eps: .nan\n", ("norm_eps = nan",)),
    ("norm_eps: -1\n", ("norm_eps = -1.0", "> 0")),
    ("noise_eps: .inf\n", ("noise_eps = inf", "<= 1")),
    ("random_eps: 1.5\n", ("random_eps = 1.5", ">= 0 and <= 1")),
    ("polyak: 2\n", ("polyak = 2.0", "<= 1")),
    ("clip_obs: -.inf\n", ("clip_obs = -inf",)),
    ("batch_size: 0\n", ("batch_size = 0", ">= 1")),
    ("batch_size: 1.5\n", ("batch_size = 1.5", "integer")),
    ("hidden_units: 1000000000000\n", ("hidden_units = 1000000000000", "<= 65536")),
    ("buffer_size: 10\n", ("buffer_size = 10", "one episode of 60 steps")),
    ("buffer_size: 1000000000\nn_workers: 64\n", ("buffer_size = 1000000000", "GiB")),
    ("device: tpu\n", ("device = 'tpu'", "auto, cpu, cuda")),
    ("precision: fp8\n", ("precision = 'fp8'", "fp32, bf16")),
    ("clip_return: 'yes'\n", ("clip_return = 'yes'", "true or false")),
    ("clip_pos_returns: 1\n", ("clip_pos_returns = 1", "true or false")),
    ("clip_target: false\n", ("clip_target", "no longer a setting", "clip_return", "clip_pos_returns",
                              "was both set to False")),
    ("reward_scale: 0\n", ("reward_scale = 0.0", "> 0")),
    ("reward_scale: .nan\n", ("reward_scale = nan", "> 0")),
    ("env_id: CartPole-v1\n", ("'CartPole-v1'", "FetchSlide-v4")),
    ("batchsize: 12\n", ("'batchsize'", "batch_size")),
    ("- actor_lr\n", ("must hold a mapping",)),
    ("actor_lr: [0.1\n", ("not valid YAML",)),
    ("actor_lr:\t0.1\n  : x\n", ("not valid YAML",)),
    # A pipeline config with a training setting beside its training: block: which one was meant?
    ("run: mine\nepisodes: 12\ntraining:\n  episodes: 8\n",
     ("'episodes'", "beside its training: block", "settings.yaml", "put every training setting in the block")),
]


# Ids without tabs or newlines: pytest cannot select a test by an id holding their escapes,
# and mutmut selects every test by id.
@pytest.mark.parametrize(("text", "fragments"), TRAIN_SETTINGS,
                         ids=[" ".join(text.split()) for text, _ in TRAIN_SETTINGS])
def test_bad_training_settings(tmp_path, capsys, finished, text, fragments):
    before = fingerprint(finished)
    code = cli.main(["train", "--cell", "50:-1:B", "--config", str(write_config(tmp_path, text)),
                     "--out", str(tmp_path / "out")])
    assert_one_line(capsys, code, *fragments)
    assert not (tmp_path / "out").exists()
    assert fingerprint(finished) == before


def test_config_file_that_is_binary(tmp_path, capsys):
    config = tmp_path / "settings.yaml"
    config.write_bytes(bytes(range(256)))
    code = cli.main(["train", "--cell", "50:-1:B", "--config", str(config), "--out", str(tmp_path / "out")])
    assert_one_line(capsys, code, "settings.yaml")


@pytest.mark.parametrize("kind", ["missing", "directory"])
def test_config_path_that_is_not_a_file(tmp_path, capsys, kind):
    config = tmp_path / "settings.yaml"
    if kind == "directory":
        config.mkdir()
    code = cli.main(["train", "--cell", "50:-1:B", "--config", str(config), "--out", str(tmp_path / "out")])
    assert_one_line(capsys, code, "settings.yaml", "does not exist" if kind == "missing" else "is a directory")


def test_out_that_is_a_file(tmp_path, capsys):
    out = tmp_path / "out"
    out.write_text("precious")
    code = cli.main(["train", "--cell", "50:-1:B", "--out", str(out)])
    assert_one_line(capsys, code, "'" + str(out) + "'", "is a file")
    assert out.read_text() == "precious"


def test_out_holding_another_cells_training_is_refused(capsys, finished):
    before = fingerprint(finished)
    code = cli.main(["train", "--cell", "0:+1:B", "--seed", "3", "--config", str(finished / "tiny.yaml"),
                     "--out", str(finished / "cell")])
    assert_one_line(capsys, code, "holds the finished training of cell 50:-1:B", "; choose another --out, or pass --force to replace them")
    assert fingerprint(finished) == before


def test_out_holding_the_same_training_is_not_redone(capsys, finished):
    before = fingerprint(finished)
    code = cli.main(["train", "--cell", "50:-1:B", "--seed", "3", "--config", str(finished / "tiny.yaml"),
                     "--out", str(finished / "cell")])
    assert code == 0
    assert "already holds this finished training; nothing to do" in capsys.readouterr().err
    assert fingerprint(finished) == before


def test_out_with_unreadable_train_json_is_refused(tmp_path, capsys, finished):
    cell = tmp_path / "cell"
    shutil.copytree(finished / "cell", cell)
    (cell / "train.json").write_text("{garbage")
    before = fingerprint(tmp_path)
    code = cli.main(["train", "--cell", "50:-1:B", "--seed", "3", "--config", str(finished / "tiny.yaml"),
                     "--out", str(cell)])
    assert_one_line(capsys, code, "without a readable train.json; choose another --out, or pass --force to replace them")
    assert fingerprint(tmp_path) == before


def test_out_holding_an_incomplete_training_is_refused(tmp_path, capsys, finished):
    cell = tmp_path / "cell"
    shutil.copytree(finished / "cell", cell)
    (cell / "curve.csv").unlink()
    before = fingerprint(tmp_path)
    code = cli.main(["train", "--cell", "50:-1:B", "--seed", "3", "--config", str(finished / "tiny.yaml"),
                     "--out", str(cell)])
    assert_one_line(capsys, code, "holds an incomplete training (no curve.csv); pass --force to train it again")
    assert fingerprint(tmp_path) == before


def test_force_retrains_a_finished_directory(tmp_path, capsys, finished):
    cell = tmp_path / "cell"
    shutil.copytree(finished / "cell", cell)
    (cell / "curve.csv").write_text("edited\n")
    code = cli.main(["train", "--cell", "50:-1:B", "--seed", "3", "--config", str(finished / "tiny.yaml"),
                     "--out", str(cell), "--force"])
    assert code == 0
    assert (cell / "curve.csv").read_text() == (finished / "cell" / "curve.csv").read_text()


# ---- bonus-her evaluate ------------------------------------------------------------------


def damaged_models(finished: Path) -> dict[str, bytes]:
    good = (finished / "cell" / "model.safetensors").read_bytes()
    flipped = bytearray(good)
    flipped[-7] ^= 0x10
    return {
        "garbage": b"\x00garbage that is no model",
        "empty": b"",
        "truncated": good[: len(good) - 100],
        "one-bit-flipped": bytes(flipped),
        "header-too-long": (10**12).to_bytes(8, "little") + good[8:],
    }


@pytest.mark.parametrize("damage", ["garbage", "empty", "truncated", "one-bit-flipped", "header-too-long"])
def test_damaged_model(tmp_path, capsys, finished, damage):
    cell = tmp_path / "cell"
    shutil.copytree(finished / "cell", cell)
    (cell / "model.safetensors").write_bytes(damaged_models(finished)[damage])
    code = cli.main(["evaluate", "--model", str(cell / "model.safetensors"), "--seed", "5", "--episodes", "2",
                     "--out", str(tmp_path / "e.json")])
    line = assert_one_line(capsys, code, "model.safetensors", "retrain that cell: bonus-her train --cell 50:-1:B --seed 3")
    assert "--force" in line
    assert not (tmp_path / "e.json").exists()


def test_foreign_safetensors_file(tmp_path, capsys):
    import numpy as np

    safetensors_numpy = pytest.importorskip("safetensors.numpy")
    model = tmp_path / "model.safetensors"
    safetensors_numpy.save_file({"weight": np.zeros(3, np.float32)}, str(model))
    code = cli.main(["evaluate", "--model", str(model), "--seed", "5", "--episodes", "2", "--out", str(tmp_path / "e.json")])
    assert_one_line(capsys, code, "model.safetensors", "without a bonus-her document")


EVALUATE_ARGUMENTS = [
    (lambda cell, tmp: ["--model", str(tmp / "none.safetensors")], ("none.safetensors", "does not exist")),
    (lambda cell, tmp: ["--model", str(cell)], ("is a directory",)),
    (lambda cell, tmp: ["--out", str(cell / "model.safetensors")], ("is the model file itself",)),
    (lambda cell, tmp: ["--out", str(cell)], ("is a directory",)),
    (lambda cell, tmp: ["--out", str(cell / "train.json")], ("train.json", "not an evaluation result")),
    (lambda cell, tmp: ["--out", str(cell / "curve.csv")], ("curve.csv", "not an evaluation result")),
    (lambda cell, tmp: ["--episodes", "0"], ("0 is not allowed",)),
    (lambda cell, tmp: ["--seed", str(2**64)], (str(2**64), "0..4294967295")),
    (lambda cell, tmp: ["--env", "CartPole-v1"], ("'CartPole-v1'", "FetchSlide-v4")),
    (lambda cell, tmp: ["--env", "FetchSlide-v4"], ("'FetchSlide-v4'", "other observation/goal/action sizes")),
    (lambda cell, tmp: ["--threads", "-2"], ("-2 is not allowed",)),
]


@pytest.mark.parametrize(("change", "fragments"), EVALUATE_ARGUMENTS, ids=[f[0] for _, f in EVALUATE_ARGUMENTS])
def test_bad_evaluate_arguments(tmp_path, capsys, finished, change, fragments):
    before = fingerprint(finished)
    cell = finished / "cell"
    arguments = {"--model": str(cell / "model.safetensors"), "--seed": "5", "--episodes": "2",
                 "--out": str(tmp_path / "e.json")}
    changed = change(cell, tmp_path)
    arguments.update(dict(zip(changed[::2], changed[1::2])))
    code = cli.main(["evaluate", *(part for item in arguments.items() for part in item)])
    assert_one_line(capsys, code, *fragments)
    assert fingerprint(finished) == before


# ---- bonus-her status --------------------------------------------------------------------


STATUS_FILES = [
    (None, ("missing.yaml", "does not exist")),
    ("run: [unclosed\n", ("not valid YAML",)),
    ("- a list\n", ("must hold a mapping",)),
    ("training:\n  norm_clip: .nan\n", ("norm_clip = nan",)),
    ("run: ../elsewhere\n", ("config.run = '../elsewhere'",)),
    ("training:\n  horizon:\n" + "".join(f"    {line}\n" for line in ALIAS_BOMB.splitlines()),
     ("missing.yaml': config.training.horizon holds more than 100,000 values",)),
]


@pytest.mark.parametrize(("text", "fragments"), STATUS_FILES,
                         ids=["missing", "yaml", "list", "nan", "run-name", "yaml-alias-bomb"])
def test_bad_status_configfile(tmp_path, capsys, text, fragments):
    configfile = tmp_path / "missing.yaml"
    if text is not None:
        configfile.write_text(text)
    code = cli.main(["status", "--root", str(REPO), "--configfile", str(configfile)])
    assert_one_line(capsys, code, *fragments)


def test_status_of_another_run(capsys):
    code = cli.main(["status", "--root", str(REPO), "--run", "nosuchrun"])
    assert_one_line(capsys, code, "--run nosuchrun", "run 'paper'", "pass the --configfile files")


# ---- the study config, as the Snakefile reads it -----------------------------------------


def paper_config() -> dict:
    return yaml.safe_load((REPO / "config.yaml").read_text())


def changed(path: tuple, value) -> dict:
    config = paper_config()
    target = config
    for key in path[:-1]:
        target = target.setdefault(key, {}) if isinstance(key, str) else target[key]
    target[path[-1]] = value
    return config


STUDY_VALUES = [
    (("training", "actor_lr"), float("nan"), ("config.training: actor_lr = nan",)),
    (("training", "norm_eps"), float("inf"), ("norm_eps = inf",)),
    (("training", "noise_eps"), float("inf"), ("noise_eps = inf",)),
    (("training", "env_id"), "CartPole-v1", ("config.training: env id 'CartPole-v1'", "FetchSlide-v4")),
    (("training", "env_id"), "Pendulum-v1", ("'Pendulum-v1'",)),
    (("training", "env_id"), "FetchSlide-v9", ("'FetchSlide-v9'", "is not a supported sparse-reward Fetch task")),
    (("training",), [1, 2], ("config.training = [1, 2]",)),
    (("train_seeds",), [2**40], (f"config.train_seeds (entry 1) = {2**40}",)),
    (("test_seeds",), [-1], ("config.test_seeds (entry 1) = -1",)),
    (("test_episodes",), 10**9, ("config.test_episodes = 1000000000",)),
    (("threads",), 0, ("config.threads = 0",)),
    (("series", 0, "bonus"), 5000, ("config.series (entry 1): bonus 5000 is out of range",)),
    (("series",), [], ("config.series = []",)),
    (("run",), "../elsewhere", ("config.run = '../elsewhere'",)),
    (("run",), "r" * 300, (f"config.run = '{'r' * 17}...{'r' * 18}' is not allowed: it is longer than 100 characters",)),
    (("resources", "train_mem_mb"), 10**15, ("config.resources.train_mem_mb",)),
]


@pytest.mark.parametrize(("path", "value", "fragments"), STUDY_VALUES, ids=[".".join(map(str, p)) + "=" + str(v)
                                                                            for p, v, _ in STUDY_VALUES])
def test_bad_study_values(path, value, fragments):
    with pytest.raises(UserError) as raised:
        load_study(changed(path, value))
    message = str(raised.value)
    assert "\n" not in message and len(message) < 300
    for fragment in fragments:
        assert fragment in message, message


@pytest.mark.parametrize("path", [("training", "horizon"), ("series",), ("extra",)],
                         ids=["a-setting", "the-series", "an-unknown-key"])
def test_a_yaml_alias_bomb_in_a_study_config_is_refused_before_it_is_expanded(path):
    """Its values are counted in a bounded walk before the schema's validation, which walks
    (and prints) every expanded copy: 53 s and 3.2 GB, then a MemoryError."""
    started = time.perf_counter()
    with pytest.raises(UserError) as raised:
        load_study(changed(path, yaml.safe_load(ALIAS_BOMB)))
    assert str(raised.value) == (f"config.{'.'.join(path)} holds more than 100,000 values (a YAML alias repeated inside "
                                 "itself, or a list far longer than a study needs); the paper's grid holds 139")
    assert time.perf_counter() - started < 5


LONG_NUMBER = "1" + "0" * 5000  # beyond Python's 4,300 digits of int()


@pytest.mark.parametrize(("given", "fragment"), [
    ({"test_episodes": 2.0}, "config.test_episodes = 2.0 is not allowed: it is not of type 'integer'"),
    ({"train_seeds": [0, 1.0]}, "config.train_seeds (entry 2) = 1.0 is not allowed: it is not of type 'integer'"),
    ({"training": {"episodes": "2.0"}}, "config.training.episodes = '2.0' is not allowed: it is not of type 'integer'"),
    ({"threads": 2.0}, "config.threads = 2.0 is not allowed: it is not of type 'integer'"),
    ({"training": {"episodes": LONG_NUMBER}}, "config.training.episodes = '10000000000000000...000000000000000000' "
                                             "is not allowed: a number of 5,001 digits, more than any setting takes"),
    ({"test_episodes": LONG_NUMBER}, "config.test_episodes = '10000000000000000...000000000000000000' is not "
                                     "allowed: a number of 5,001 digits"),
], ids=["test_episodes", "a-seed", "a-setting", "threads", "long-setting", "long-count"])
def test_a_count_given_with_config_is_a_whole_number_of_few_digits(given, fragment):
    """Snakemake's --config gives 2.0 as a float and a long number as text: JSON Schema took
    2.0 for an integer (then range() refused it in every evaluate job), and int() of 5,000
    digits raised a ValueError of nine lines."""
    from bonus_her.study.preset import command_line_typed

    with pytest.raises(UserError) as raised:
        load_study(command_line_typed(paper_config(), given))
    assert fragment in str(raised.value) and len(str(raised.value)) < 200, str(raised.value)


@pytest.mark.parametrize(("text", "fragment"), [
    ("test_episodes: 2.0\n", "config.test_episodes = 2.0 is not allowed: it is not of type 'integer'"),
    (f"training:\n  episodes: {LONG_NUMBER}\n", "big.yaml' holds a number too long to read (Exceeds the limit "
                                                  "(4300 digits) for integer string conversion"),
], ids=["float-count", "long-number"])
def test_a_count_in_a_config_file_is_a_whole_number_of_few_digits(tmp_path, capsys, text, fragment):
    configfile = tmp_path / "big.yaml"
    configfile.write_text(text)
    code = cli.main(["status", "--root", str(REPO), "--configfile", str(configfile)])
    message = assert_one_line(capsys, code, fragment)
    assert len(message) < 300


def test_an_alias_bomb_is_named_by_the_file_or_the_config_option_holding_it(tmp_path):
    from bonus_her.study.preset import config_sources_line

    bomb = yaml.safe_load(ALIAS_BOMB)
    configfile = tmp_path / "bomb.yaml"
    configfile.write_text("run:\n" + "".join(f"  {line}\n" for line in ALIAS_BOMB.splitlines()))
    started = time.perf_counter()
    assert config_sources_line([str(REPO / "config.yaml"), str(configfile)], {}).startswith(
        f"config file {str(configfile)!r}: config.run holds more than 100,000 values")
    assert config_sources_line([str(REPO / "config.yaml")], {"training": {"horizon": bomb}}).startswith(
        "--config: config.training.horizon holds more than 100,000 values")
    assert config_sources_line([str(REPO / "config.yaml")], {"test_episodes": "3"}) is None
    assert time.perf_counter() - started < 5


def test_every_preset_is_far_below_the_bound_on_a_configs_values():
    from bonus_her.study.preset import config_values, merged

    presets = sorted((REPO / "config").glob("*.yaml"))
    assert len(presets) >= 3
    for preset in presets:
        assert config_values(merged(paper_config(), yaml.safe_load(preset.read_text())), limit=100_000) < 1_000, preset


# ---- through the real programs -----------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("training:\n  actor_lr: .inf\n", "config.training.actor_lr = inf is not allowed"),
        ("training:\n  env_id: CartPole-v1\n", "config.training: env id 'CartPole-v1' is not a supported sparse-reward"),
        ("train_seeds: [99999999999999999999]\n", "config.train_seeds (entry 1) = 99999999999999999999"),
        ("training:\n  horizon:\n" + "".join(f"    {line}\n" for line in ALIAS_BOMB.splitlines()),
         "bad.yaml': config.training.horizon holds more than 100,000 values"),
        ("run:\n" + "".join(f"  {line}\n" for line in ALIAS_BOMB.splitlines()),
         "bad.yaml': config.run holds more than 100,000 values"),
        (f"run: {'r' * 300}\n", "is not allowed: it is longer than 100 characters"),
        ("test_episodes: 2.0\n", "config.test_episodes = 2.0 is not allowed: it is not of type 'integer'"),
    ],
    ids=["inf", "not-a-goal-env", "huge-seed", "yaml-alias-bomb", "yaml-alias-bomb-run", "300-character-run-name",
         "float-count"],
)
def test_snakemake_dry_run_refuses_in_one_line(tmp_path, text, fragment):
    configfile = tmp_path / "bad.yaml"
    configfile.write_text(text)
    result = subprocess.run([sys.executable, "-m", "snakemake", "-n", "--cores", "1", "--configfile", str(configfile)],
                            cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode != 0
    lines = [line for line in result.stderr.splitlines() if "invalid configuration" in line]
    assert len(lines) == 1 and fragment in lines[0], result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.slow
@pytest.mark.parametrize(("given", "fragment"), [
    ("test_episodes=2.0", "config.test_episodes = 2.0 is not allowed: it is not of type 'integer'"),
    ('training={"episodes": ' + "1" + "0" * 5000 + "}", "a number of 5,001 digits, more than any setting takes"),
    ("training={horizon: {a: &a [x, x, x, x, x, x, x, x, x], " + ", ".join(
        f"{name}: &{name} [{', '.join([f'*{previous}'] * 9)}]" for previous, name in zip("abcdefgh", "bcdefghi"))
     + "}}", "--config: config.training.horizon holds more than 100,000 values"),
], ids=["float-count", "5001-digits", "yaml-alias-bomb"])
def test_snakemake_dry_run_refuses_a_bad_config_value_in_one_line(given, fragment):
    result = subprocess.run([sys.executable, "-m", "snakemake", "-n", "--cores", "1", "--config", given],
                            cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode != 0
    lines = [line for line in result.stderr.splitlines() if "invalid configuration" in line]
    assert len(lines) == 1 and fragment in lines[0] and len(lines[0]) < 300, result.stderr[-2000:]
    assert "Traceback" not in result.stderr


@pytest.mark.slow
def test_console_command_prints_one_line(tmp_path):
    result = subprocess.run([sys.executable, "-m", "bonus_her.cli", "evaluate", "--model", str(tmp_path / "x"),
                             "--seed", "1", "--episodes", "1", "--out", str(tmp_path / "e.json")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "does not exist" in result.stderr


# ---- full and read-only disks --------------------------------------------------------------


@contextlib.contextmanager
def mounted(path: Path, options: str):
    """A small tmpfs at `path` (root in a container may mount one); skips where it may not."""
    path.mkdir()
    result = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True)
    if result.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {result.stderr.decode().strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", str(path)], check=True)


def test_full_disk_gives_one_line_and_no_partial_file(tmp_path, capsys, finished):
    with mounted(tmp_path / "full", "size=12k") as full:
        code = cli.main(["train", "--cell", "50:-1:B", "--seed", "3", "--config", str(finished / "tiny.yaml"),
                         "--out", str(full / "cell"), "--checkpoint-dir", str(tmp_path / "ckpt")])
        captured = capsys.readouterr()
        errors = [line for line in captured.err.splitlines() if "error" in line]
        assert code != 0 and len(errors) == 1 and "No space left on device" in errors[0], captured.err
        assert "Traceback" not in captured.err
        assert not list(full.rglob("*.tmp")), "an interrupted write left a temp file"
        # Whatever was written before the disk filled up is complete; the run is not finished.
        assert not (full / "cell" / "train.json").exists()
        if (full / "cell" / "model.safetensors").exists():
            from bonus_her.files.model import load_model

            load_model(full / "cell" / "model.safetensors")


def test_read_only_output_gives_one_line(tmp_path, capsys, finished):
    with mounted(tmp_path / "ro", "size=1m,ro") as read_only:
        code = cli.main(["evaluate", "--model", str(finished / "cell" / "model.safetensors"), "--seed", "5",
                         "--episodes", "2", "--out", str(read_only / "e.json")])
        assert_one_line(capsys, code, "Read-only file system")


def test_stale_temp_files_are_removed_by_the_next_write(tmp_path):
    from bonus_her.common.atomic import write_text_atomic

    stale = tmp_path / ".result.json.abc123.tmp"
    stale.write_text("half of an interrupted write")
    other = tmp_path / ".other.json.abc123.tmp"
    other.write_text("someone else's")
    write_text_atomic(tmp_path / "result.json", json.dumps({"ok": True}))
    assert not stale.exists() and other.exists()
    assert json.loads((tmp_path / "result.json").read_text()) == {"ok": True}


@pytest.mark.slow
def test_a_read_only_results_folder_stops_the_pipeline_with_one_line(tmp_path):
    """Checked when jobs are about to start: nothing runs, and the line names the folder."""
    from pipeline_helpers import snakemake, workdir

    cwd = workdir(tmp_path / "work")
    with mounted(cwd / "results", "ro,size=1m") as results:
        result = snakemake(cwd, "--configfile", "config/tiny.yaml", timeout=300)
    ours = [line for line in result.stderr.splitlines() if line.startswith("bonus-her: cannot write")]
    assert result.returncode != 0 and ours == [
        f"bonus-her: cannot write the results: {str(results)!r} is read-only; run where it can be written, "
        "or set run: to a new name"], result.stderr[-2000:]
    assert "Traceback" not in result.stderr
