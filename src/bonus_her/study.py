"""The study configuration of the pipeline: validation and expansion into cells.

A study is a run name, the series of the grid (P values per (B, N)), training and test
seeds, the test budget and the training settings. `load_study` checks it against the JSON
schema and the rules a schema cannot state, and reports the first problem in one line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from bonus_her.cells import Cell
from bonus_her.config import TrainConfig, config_from_mapping, training_schema
from bonus_her.envs import check_env_id
from bonus_her.errors import UserError


@dataclass(frozen=True)
class Study:
    run: str
    cells: tuple[Cell, ...]  # in table order: series order, then P ascending
    series: tuple[dict, ...]
    train_seeds: tuple[int, ...]
    test_seeds: tuple[int, ...]
    test_episodes: int
    training: TrainConfig
    threads: int

    def cell_id(self, cell: Cell) -> int:
        return self.cells.index(cell) + 1


def _location(path) -> str:
    location = "config"
    for part in path:
        location += f"[{part}]" if isinstance(part, int) else f".{part}"
    return location


def schema_error_line(error: jsonschema.ValidationError) -> str:
    """One line: where the bad value is, the value, and what the schema allows."""
    where = _location(error.absolute_path)
    if error.validator == "additionalProperties":
        allowed = ", ".join(sorted(error.schema.get("properties", {})))
        return f"{where}: {error.message}; allowed keys: {allowed}"
    if error.validator == "enum":
        allowed = ", ".join(map(str, error.validator_value))
        return f"{where} = {error.instance!r} is not allowed; allowed: {allowed}"
    return f"{where} = {error.instance!r} is not allowed: {error.message}"


def study_schema(schema_path: Path) -> dict[str, Any]:
    """The schema file, with its `training` block completed from TrainConfig's fields."""
    schema = yaml.safe_load(Path(schema_path).read_text())
    schema["properties"]["training"] |= training_schema()
    return schema


def validate_schema(config: dict[str, Any], schema_path: Path) -> None:
    schema = study_schema(schema_path)
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(config), key=lambda e: (list(map(str, e.absolute_path)), e.validator))
    if errors:
        raise UserError(schema_error_line(jsonschema.exceptions.best_match(errors)))


def expand_cells(series: list[dict]) -> tuple[Cell, ...]:
    cells: list[Cell] = []
    for index, entry in enumerate(series):
        for probability in sorted(entry["probabilities"]):
            try:
                cell = Cell(probability, entry["bonus"], entry["stage"])
            except UserError as error:
                raise UserError(f"config.series[{index}]: {error}") from None
            if cell in cells:
                raise UserError(f"config.series[{index}]: cell {cell.label} is listed twice; each cell may appear once")
            cells.append(cell)
    return tuple(cells)


def load_study(config: dict[str, Any], schema_path: Path) -> Study:
    validate_schema(config, schema_path)
    train_seeds, test_seeds = tuple(config["train_seeds"]), tuple(config["test_seeds"])
    shared = sorted(set(train_seeds) & set(test_seeds))
    if shared:
        raise UserError(f"config.test_seeds: seed {shared[0]} is also a training seed; test seeds must be ones training never used")
    try:
        training = config_from_mapping(config["training"])
        check_env_id(training.env_id)
    except UserError as error:
        raise UserError(f"config.training: {error}") from None
    return Study(
        run=config["run"],
        cells=expand_cells(config["series"]),
        series=tuple(config["series"]),
        train_seeds=train_seeds,
        test_seeds=test_seeds,
        test_episodes=config["test_episodes"],
        training=training,
        threads=config.get("threads", 1),
    )


def merged(base: dict, override: dict) -> dict:
    """Snakemake's --configfile semantics (snakemake.utils.update_config): nested mappings
    merge key by key, any other value replaces the earlier one."""
    result = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(result.get(key), dict):
            result[key] = merged(result[key], value)
        else:
            result[key] = value
    return result


def read_config_file(path: Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise UserError(f"config file {str(path)!r} does not exist")
    try:
        config = yaml.safe_load(path.read_text())
    except UnicodeDecodeError:
        raise UserError(f"config file {str(path)!r} is not text; expected YAML") from None
    except yaml.YAMLError as error:
        raise UserError(f"config file {str(path)!r} is not valid YAML: {' '.join(str(error).split())}") from None
    if config is None:
        return {}
    if not isinstance(config, dict):
        raise UserError(f"config file {str(path)!r} must hold a mapping of key: value")
    return config


def read_study(root: Path, configfiles: list[Path] | None = None) -> Study:
    """The study as `snakemake --configfile F...` run in `root` sees it: the workflow's
    config.yaml, then each file merged on top, validated against the workflow's schema."""
    root = Path(root)
    config: dict[str, Any] = {}
    for path in [root / "config.yaml", *(configfiles or [])]:
        config = merged(config, read_config_file(path))
    return load_study(config, root / "workflow" / "schemas" / "config.schema.yaml")
