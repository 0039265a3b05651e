"""The study config: every kind of bad value is rejected in one line that names it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from bonus_her.errors import UserError
from bonus_her.study import load_study

REPO = Path(__file__).resolve().parents[1]
SCHEMA = REPO / "workflow" / "schemas" / "config.schema.yaml"


def paper_config() -> dict:
    return yaml.safe_load((REPO / "config.yaml").read_text())


def test_paper_config_is_the_papers_grid():
    study = load_study(paper_config(), SCHEMA)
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
    for preset in ("quick", "tiny"):
        config = paper_config()
        override = yaml.safe_load((REPO / "config" / f"{preset}.yaml").read_text())
        for key, value in override.items():
            config[key] = {**config[key], **value} if isinstance(value, dict) else value
        load_study(config, SCHEMA)


def with_change(path: tuple, value) -> dict:
    config = paper_config()
    target = config
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return config


BAD = [
    (("series", 0, "probabilities"), [0, 150], ("config.series[0].probabilities[1] = 150", "maximum of 100")),
    (("series", 0, "stage"), "XX", ("config.series[0].stage = 'XX'", "NG, G, B, REF")),
    (("series", 0, "bonus"), 1.5, ("config.series[0].bonus = 1.5", "integer")),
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
        load_study(with_change(path, value), SCHEMA)
    message = str(raised.value)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, message


def test_integer_valued_floats_hash_like_floats():
    from bonus_her.config import TrainConfig

    assert TrainConfig(polyak=1, actor_lr=1).sha256() == TrainConfig(polyak=1.0, actor_lr=1.0).sha256()
    with pytest.raises(UserError, match="actor_lr = '1e-3' is not allowed; it must be a number"):
        TrainConfig(actor_lr="1e-3")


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
    assert lines == ["bonus-her: invalid configuration: config.series[0].probabilities[0] = 150 is not allowed: "
                     "150 is greater than the maximum of 100"]
