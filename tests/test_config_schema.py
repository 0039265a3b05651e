"""The study config: every kind of bad value is rejected in one line that names it."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from bonus_her.common.errors import UserError
from bonus_her.study.config import FIELD_NAMES, TrainConfig
from bonus_her.study.preset import load_study, read_study

REPO = Path(__file__).resolve().parents[1]


def paper_config() -> dict:
    return yaml.safe_load((REPO / "config.yaml").read_text())


def test_paper_config_is_the_papers_grid():
    study = load_study(paper_config())
    assert len(study.cells) == 76 and len(study.series) == 11
    assert study.training.episodes == 96_000 and study.training.horizon == 60
    assert len(study.test_seeds) == 5 and study.test_episodes == 1000
    grid = (REPO / "src/bonus_her/data/paper_grid.csv").read_text().splitlines()[1:]
    for line, entry in zip(grid, study.series):
        bonus, stage, probabilities = line.split(",")
        assert (int(bonus), stage, list(map(int, probabilities.split()))) == (
            entry["bonus"], entry["stage"], entry["probabilities"],
        )


def test_presets_are_valid():
    for preset in sorted((REPO / "config").glob("*.yaml")):
        read_study(REPO, [preset])


def test_config_yaml_repeats_only_defaults_of_the_training_settings():
    """config.yaml states the paper's protocol; TrainConfig's defaults are that protocol, so
    every training value config.yaml repeats must equal its default (one source of truth)."""
    from dataclasses import fields

    from bonus_her.study.config import TrainConfig

    defaults = {spec.name: spec.default for spec in fields(TrainConfig)}
    assert paper_config()["training"] == {name: defaults[name] for name in paper_config()["training"]}


def test_snakemake_merges_configfiles_as_read_study_does():
    """bonus-her status reads a run's configs as Snakemake merges them (snakemake.utils.update_config)."""
    import copy

    from snakemake.utils import update_config

    from bonus_her.study.preset import merged

    base = {"training": {"episodes": 5, "horizon": 60}, "series": [1, 2], "run": "a"}
    override = {"training": {"episodes": 7}, "series": [3], "extra": {"x": 1}}
    expected = copy.deepcopy(base)
    update_config(expected, override)
    assert merged(base, override) == expected


def with_change(path: tuple, value) -> dict:
    config = paper_config()
    target = config
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return config


BAD = [
    (("series", 0, "probabilities"), [0, 150], ("config.series (entry 1): probability 150 is out of range", "0..100")),
    (("series", 0, "stage"), "XX", ("config.series (entry 1): stage 'XX' is unknown", "NG, G, B, REF")),
    (("series", 0, "bonus"), 1.5, ("config.series (entry 1).bonus = 1.5", "integer")),
    (("series", 1), {"bonus": -15, "stage": "NG", "probabilities": [10]}, ("cell 10:-15:NG is listed twice",)),
    (("colour",), "red", ("'colour' was unexpected", "allowed keys")),
    (("training", "learning_rate"), 0.1, ("'learning_rate' was unexpected",)),
    (("training", "episodes"), 0, ("config.training.episodes = 0", "minimum of 1")),
    (("test_episodes",), -5, ("config.test_episodes = -5",)),
    (("test_seeds",), [0, 1001], ("seed 0 is also a training seed",)),
]


@pytest.mark.parametrize(("path", "value", "fragments"), BAD)
def test_bad_config_values(path, value, fragments):
    with pytest.raises(UserError) as raised:
        load_study(with_change(path, value))
    message = str(raised.value)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, message


def test_integer_valued_floats_hash_like_floats():
    from bonus_her.study.config import TrainConfig

    assert TrainConfig(polyak=1, actor_lr=1).sha256() == TrainConfig(polyak=1.0, actor_lr=1.0).sha256()
    with pytest.raises(UserError, match="actor_lr = 'fast' is not allowed; it must be a number"):
        TrainConfig(actor_lr="fast")


@pytest.mark.parametrize("text, setting, value", [
    ("3e-4", "actor_lr", 0.0003), ("1E-3", "critic_lr", 0.001), ("+5e-1", "polyak", 0.5), (".5e0", "noise_eps", 0.5),
    ("1e6", "buffer_size", 1_000_000), ("2e3", "episodes", 2000),
])
def test_exponent_notation_that_yaml_leaves_a_string_is_read_as_the_number(tmp_path, text, setting, value):
    """YAML 1.1 reads 3e-4 as a string; the settings read it as the number it writes, in a
    flat file, a training: block for the CLI, and the pipeline's config."""
    from bonus_her.study.config import load_config

    assert yaml.safe_load(f"x: {text}")["x"] == text  # what PyYAML and Snakemake hand over
    flat, block = tmp_path / "flat.yaml", tmp_path / "block.yaml"
    flat.write_text(f"{setting}: {text}\n")
    block.write_text(f"run: x\ntraining:\n  {setting}: {text}\n")
    expected = TrainConfig(**{setting: value})
    assert load_config(flat) == load_config(block) == expected
    assert load_config(flat).sha256() == expected.sha256()
    study = {**yaml.safe_load(Path("config/tiny.yaml").read_text()), "training": {setting: text}}
    assert getattr(load_study(study).training, setting) == value


@pytest.mark.parametrize("text, complaint", [
    ("1.25e1", "buffer_size = 12.5 is not allowed; it must be an integer"),
    ("1e400", "buffer_size = inf is not allowed; it must be an integer"),
])
def test_an_exponent_that_is_no_integer_is_refused_for_an_integer_setting(text, complaint):
    with pytest.raises(UserError, match=re.escape(complaint)):
        TrainConfig(buffer_size=text)


def test_a_settings_file_names_its_two_forms_when_a_key_is_unknown(tmp_path):
    from bonus_her.study.config import load_config

    flat = tmp_path / "flat.yaml"
    flat.write_text("resources: {train_mem_mb: 10}\n")
    with pytest.raises(UserError, match=r"unknown training setting 'resources' in '.*flat.yaml' \(a flat file of "
                                        r"settings, or a pipeline config with a training: block\)"):
        load_config(flat)
    block = tmp_path / "block.yaml"
    block.write_text("training: {actor_rate: 0.1}\n")
    with pytest.raises(UserError, match=r"unknown training setting 'actor_rate' in the training: block of"):
        load_config(block)
    assert load_config(Path("config/quick.yaml")) == read_study(Path("."), [Path("config/quick.yaml")]).training


def on_the_command_line(*entries: str):
    """The study that `snakemake --config ENTRY...` over config.yaml loads: Snakemake's own
    parser, its merge of --config last, then the workflow's reading (workflow/rules/common.smk)."""
    from snakemake.cli import parse_config
    from snakemake.utils import update_config

    from bonus_her.study.preset import command_line_typed

    given = parse_config(list(entries))
    config = paper_config()
    update_config(config, given)
    return load_study(command_line_typed(config, given))


@pytest.mark.parametrize("text, value", [
    ("true", True), ("True", True), ("1", True), ("false", False), ("False", False), ("0", False),
])
def test_replace_finished_is_read_as_a_user_types_it(text, value):
    assert on_the_command_line(f"replace_finished={text}").replace_finished is value


def test_nested_and_list_values_on_the_command_line_are_read_as_their_types():
    study = on_the_command_line('training={"episodes": 60, "actor_lr": 3e-4, "polyak": 0.9, "clip_return": false}',
                                "train_seeds=[0, 1]", "tensorboard=false")
    expected = TrainConfig(episodes=60, actor_lr=0.0003, polyak=0.9, clip_return=False)
    assert study.training == expected and study.training.sha256() == expected.sha256()
    assert study.train_seeds == (0, 1) and study.tensorboard is False
    series = on_the_command_line('series=[{"bonus": -1, "stage": "B", "probabilities": [0, 50]}]').series
    assert series == ({"bonus": -1, "stage": "B", "probabilities": [0, 50]},)


@pytest.mark.parametrize("entry, fragments", [
    ("replace_finished=yes", ("config.replace_finished = 'yes' is not allowed", "true, True, 1, false, False, 0")),
    ("replace_finished=2", ("config.replace_finished = 2 is not allowed",)),
    ('training={"episodes": 0}', ("config.training.episodes = 0", "minimum of 1")),
    ('training={"episodes": 6.5}', ("config.training.episodes = '6.5'", "integer")),
    ('training={"actor_lr": nan}', ("config.training.actor_lr = 'nan'", "number")),
    ('training={"actor_lr": 1e999}', ("config.training.actor_lr = inf", "maximum of 1.0")),
    ('training={"clip_return": maybe}', ("config.training.clip_return = 'maybe'", "true or false")),
    ('training={"clip_target": false}', ("config.training: clip_target is no longer a setting", "clip_return",
                                         "clip_pos_returns")),
    ("test_episodes=[3]", ("config.test_episodes = ['3']", "integer")),
])
def test_bad_command_line_values_are_refused_in_one_line(entry, fragments):
    with pytest.raises(UserError) as raised:
        on_the_command_line(entry)
    message = str(raised.value)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, message


def test_cores_on_a_cluster_other_than_threads_is_named_with_its_effect():
    from bonus_her.study.preset import cluster_cores_line

    assert cluster_cores_line(2, 2) is None
    assert cluster_cores_line(1, 4) == (
        "--cores is 1 and on a cluster it is the CPUs of each job: it caps the config's threads: 4 at 1 per job; "
        "pass --cores 4 (docs/CLUSTER.md, 'What each SLURM job asks for')")
    assert cluster_cores_line(8, 1) == (
        "--cores is 8 and on a cluster it is the CPUs of each job: a cell's job asks for up to 8 CPUs for its "
        "evaluations side by side, while its training uses threads: 1; pass --cores 1 (docs/CLUSTER.md, 'What each "
        "SLURM job asks for')")
    assert cluster_cores_line(None, 1).startswith(
        "--cores is unset and on a cluster it is the CPUs of each job: a cell's job asks for the CPUs of all its "
        "evaluations")


@pytest.mark.slow
def test_snakemake_refuses_a_bad_config_in_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"series": [{"bonus": -1, "stage": "NG", "probabilities": [150]}]}))
    result = subprocess.run(
        [sys.executable, "-m", "snakemake", "-n", "--cores", "1", "--configfile", str(bad)],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )
    assert result.returncode != 0
    lines = [line for line in result.stderr.splitlines() if "invalid configuration" in line]
    assert lines == ["bonus-her: invalid configuration: config.series (entry 1): probability 150 is out of range; "
                     "allowed: 0..100"]


def test_derived_values_follow_baselines_definitions():
    """gamma = 1 - 1/T, an epoch of n_cycles x n_workers x rollouts episodes, budgets rounded up."""
    config = TrainConfig(horizon=50, n_workers=8, rollouts_per_worker=3, n_cycles=40, episodes=20_100)
    assert config.gamma == 1.0 - 1.0 / 50
    assert config.episodes_per_cycle == 24
    assert config.episodes_per_epoch == 960
    assert config.total_cycles == 838  # 20,100 / 24 = 837.5: the last cycle is partial
    assert config.total_epochs == 21  # 838 / 40 = 20.95: the last epoch is partial
    assert TrainConfig(horizon=60, episodes=960, n_cycles=10, n_workers=2, rollouts_per_worker=2).total_epochs == 24


def _generated_blocks(text: str) -> list[str]:
    return re.findall(r"<!-- generated by [^>]*-->\n(.*?)<!-- end of generated -->", text, flags=re.S)


def test_the_configuration_reference_is_the_one_the_code_makes():
    """docs/CONFIGURATION.md's tables come from the schema and TrainConfig; regenerate with
    study_reference() and configuration_reference() when a setting changes."""
    from bonus_her.study.config import configuration_reference
    from bonus_her.study.preset import study_reference

    text = (Path(__file__).resolve().parents[1] / "docs" / "CONFIGURATION.md").read_text()
    assert _generated_blocks(text) == [study_reference(), configuration_reference()]
    for name in FIELD_NAMES:
        assert f"| `{name}` |" in configuration_reference()
