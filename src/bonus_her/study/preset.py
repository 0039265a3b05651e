"""The study configuration of the pipeline: validation and expansion into cells.

A study is a run name, the series of the grid (P values per (B, N)), training and test
seeds, the test budget, the training settings and the scheduler resources. `load_study`
checks it against the JSON schema (package data, its `training` block generated from
TrainConfig) and the rules a schema cannot state, and reports the first problem in one
line. The Snakefile, `bonus-her status` and the tests all load a study through it.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from bonus_her.common.errors import MAX_SEED, UserError
from bonus_her.common.yamlfile import read_mapping
from bonus_her.study.cells import Cell
from bonus_her.study.config import (
    TrainConfig,
    config_from_mapping,
    numbers_read,
    refuse_retired,
    shown,
    training_schema,
)
from bonus_her.study.design import Design, design_from_config
from bonus_her.study.tasks import check_env_id


@dataclass(frozen=True)
class Resources:
    """What the scheduler is asked for per job of the heavy rules (MB, minutes); the
    defaults fit a paper cell, measured in docs/CLUSTER.md's cost table (an evaluation
    there takes ~75 s)."""

    train_mem_mb: int = 3000
    train_runtime: int = 600
    evaluate_mem_mb: int = 1000
    evaluate_runtime: int = 10


@dataclass(frozen=True)
class Study:
    run: str
    cells: tuple[Cell, ...]  # in table order: series order, then P ascending
    series: tuple[dict, ...]
    train_seeds: tuple[int, ...]
    test_seeds: tuple[int, ...]
    test_episodes: int
    training: TrainConfig
    threads: int = 1
    resources: Resources = field(default_factory=Resources)
    tensorboard: bool = True  # TensorBoard events per training (bonus_her.training.tensorboard_log)
    published_curve: str | None = None  # a learning benchmark's published curve (bonus_her.analysis.benchmark)
    replace_finished: bool = False  # retrain finished trainings made with other settings (config replace_finished)
    design: Design | None = None  # a sequential design (bonus_her.study.design); None: one look at all seeds

    @property
    def look(self) -> int:
        """The look the study's training seeds complete (1 without a design)."""
        return 1 if self.design is None else self.design.look_of(len(self.train_seeds))


def cluster_cores_line(cores: int | None, threads: int) -> str | None:
    """What is wrong with --cores on a cluster, where it is the CPUs of each job and the
    width Snakemake fits a cell's jobs into; None when it equals `threads`."""
    if cores == threads:
        return None
    if cores is not None and cores < threads:
        effect = f"it caps the config's threads: {threads} at {cores} per job"
    else:
        width = "the CPUs of all its evaluations side by side" if cores is None else \
            f"up to {cores} CPUs for its evaluations side by side"
        effect = f"a cell's job asks for {width}, while its training uses threads: {threads}"
    shown_cores = "unset" if cores is None else str(cores)
    return (f"--cores is {shown_cores} and on a cluster it is the CPUs of each job: {effect}; pass --cores {threads} "
            "(docs/CLUSTER.md, 'What each SLURM job asks for')")


def list_entry(location: str, index: int) -> str:
    """A list item in a message, counted from 1 as a reader of the YAML counts."""
    return f"{location} (entry {index + 1})"


def _location(path) -> str:
    location = "config"
    for part in path:
        location = list_entry(location, part) if isinstance(part, int) else f"{location}.{part}"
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
    if error.validator == "type" and error.validator_value == "boolean":
        spellings = ", ".join(COMMAND_LINE_BOOLEANS)
        return f"{where} = {error.instance!r} is not allowed; allowed: true or false (on the command line {spellings})"
    if error.validator == "maxLength":
        # jsonschema's own message repeats the whole value.
        return f"{where} = {shown(error.instance)} is not allowed: it is longer than {error.validator_value} characters"
    if error.validator == "type":
        # jsonschema's own message repeats the whole value, which may be thousands of digits.
        if isinstance(error.instance, str) and _INTEGER_TEXT.fullmatch(error.instance):  # too long for int()
            return (f"{where} = {shown(error.instance)} is not allowed: a number of {len(error.instance):,} digits, "
                    "more than any setting takes")
        return f"{where} = {shown(error.instance)} is not allowed: it is not of type {error.validator_value!r}"
    return f"{where} = {error.instance!r} is not allowed: {error.message}"


@functools.cache
def study_schema() -> dict[str, Any]:
    """The schema of a study config, its parts owned elsewhere filled in from their owner:
    the `training` block from TrainConfig, the seed range from MAX_SEED, the resources'
    names and defaults from Resources."""
    schema = yaml.safe_load(resources.files("bonus_her").joinpath("data/config.schema.yaml").read_text())
    properties = schema["properties"]
    properties["training"] |= training_schema()
    for name in ("train_seeds", "test_seeds"):
        properties[name]["items"]["maximum"] = MAX_SEED
    each = properties["resources"].pop("x-each-key")
    properties["resources"]["properties"] = {spec.name: {**each, "default": spec.default} for spec in fields(Resources)}
    return schema


def study_reference() -> str:
    """The keys of a study config as a Markdown table: key, whether required, meaning
    (docs/CONFIGURATION.md holds it; a test keeps the two the same)."""
    schema = study_schema()
    rows = ["| key | required | meaning |", "|---|---|---|"]
    for key, entry in schema["properties"].items():
        meaning = " ".join(entry["description"].split())
        if key == "resources":
            meaning += "; keys " + ", ".join(f"`{name}` (default {spec['default']})"
                                              for name, spec in entry["properties"].items())
        if key == "training":
            meaning += "; the settings are in the table below"
        rows.append(f"| `{key}` | {'yes' if key in schema['required'] else 'no'} | {meaning} |")
    return "\n".join(rows) + "\n"


# JSON Schema counts 2.0 as an integer; a count of episodes, seeds or cores is an int, as the
# code that uses it needs (range() refuses a float), so a float is refused where one is wanted.
_StudyValidator = jsonschema.validators.extend(
    jsonschema.Draft202012Validator,
    type_checker=jsonschema.Draft202012Validator.TYPE_CHECKER.redefine(
        "integer", lambda _, value: isinstance(value, int) and not isinstance(value, bool)),
)


def validate_schema(config: dict[str, Any]) -> None:
    validator = _StudyValidator(study_schema())
    errors = sorted(validator.iter_errors(config), key=lambda e: (list(map(str, e.absolute_path)), e.validator))
    if errors:
        raise UserError(schema_error_line(jsonschema.exceptions.best_match(errors)))


# Snakemake reads `--config KEY=VALUE` as an int, a float, True/False (those two spellings
# only) or else as YAML with its BaseLoader, which keeps every scalar a string:
# `replace_finished=true` arrives as 'true', `training={"episodes": 60}` as {'episodes': '60'}.
COMMAND_LINE_BOOLEANS = {"true": True, "True": True, "1": True, "false": False, "False": False, "0": False}
_INTEGER_TEXT = re.compile(r"[-+]?[0-9]+")
_NUMBER_TEXT = re.compile(r"[-+]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?")


def typed_text(value: Any, schema: Mapping[str, Any]) -> Any:
    """A value given with `--config`, in the type the schema wants at its place where it is
    text Snakemake left a string (or a 0 or 1 where a boolean is wanted); anything else
    unchanged, for the schema's and TrainConfig's checks to judge."""
    kind = schema.get("type")
    if kind == "object" and isinstance(value, dict):
        properties = schema.get("properties", {})
        return {key: typed_text(item, properties.get(key, {})) for key, item in value.items()}
    if kind == "array" and isinstance(value, list):
        return [typed_text(item, schema.get("items", {})) for item in value]
    if kind == "boolean" and isinstance(value, (str, int)) and not isinstance(value, bool):
        return COMMAND_LINE_BOOLEANS.get(str(value), value)
    if not isinstance(value, str):
        return value
    if kind == "integer" and _INTEGER_TEXT.fullmatch(value):
        try:
            return int(value)
        except ValueError:  # beyond Python's 4,300 digits: no count is, so the schema refuses the text
            return value
    if kind == "number" and _NUMBER_TEXT.fullmatch(value) and math.isfinite(float(value)):
        return float(value)
    return value


def command_line_typed(config: dict[str, Any], given: Mapping[str, Any]) -> dict[str, Any]:
    """`config` (Snakemake's, the `--config` values `given` merged last) with each of those
    values read as its key's type (typed_text)."""
    return merged(config, typed_text(dict(given), study_schema()))


def expand_cells(series: list[dict]) -> tuple[Cell, ...]:
    cells: list[Cell] = []
    for index, entry in enumerate(series):
        for probability in sorted(entry["probabilities"]):
            try:
                cell = Cell(probability, entry["bonus"], entry["stage"])
            except UserError as error:
                raise UserError(f"{list_entry('config.series', index)}: {error}") from None
            if cell in cells:
                raise UserError(f"{list_entry('config.series', index)}: cell {cell.label} is listed twice; each cell "
                                "may appear once")
            cells.append(cell)
    return tuple(cells)


def _training_settings(config: dict[str, Any]) -> TrainConfig:
    try:
        training = config_from_mapping(config.get("training", {}))
        check_env_id(training.env_id)
    except UserError as error:
        raise UserError(f"config.training: {error}") from None
    return training


def _published_curve_name(config: dict[str, Any]) -> str | None:
    published = config.get("published_curve")
    if published is not None:
        # Imported here: the published curves need pandas, which a plain study need not load.
        from bonus_her.study.published import published_curve

        try:
            published_curve(published)
        except UserError as error:
            raise UserError(f"config.published_curve: {error}") from None
    return published


# A study config holds a few hundred values at most (the paper's grid 139). The bound is counted
# before anything else walks the config: a YAML alias repeated inside itself is a few hundred
# bytes that expand to billions of values, which the schema's validation would walk and print.
MAX_CONFIG_VALUES = 100_000


def config_values(config: Any, limit: int) -> int:
    """How many values (mappings, lists and scalars, each alias counted at every place it
    appears) `config` holds, counted up to one past `limit` and no further."""
    count, pending = 0, [config]
    while pending and count <= limit:
        value = pending.pop()
        count += 1
        if isinstance(value, dict):
            pending.extend(value.values())
        elif isinstance(value, list):
            pending.extend(value)
    return count


def _bloated_setting(config: Any, schema: Mapping[str, Any], where: str = "config") -> str:
    """Where in `config` the values beyond the bound are: the deepest setting the schema
    names (a study key, a training setting) whose value alone holds more than the bound."""
    properties = schema.get("properties", {})
    if properties and isinstance(config, dict):
        for key, value in config.items():
            if config_values(value, MAX_CONFIG_VALUES) > MAX_CONFIG_VALUES:
                if key in properties:
                    return _bloated_setting(value, properties[key], f"{where}.{key}")
                return f"{where}.{key if isinstance(key, str) and key.isprintable() and len(key) <= 40 else shown(key)}"
    return where


def too_many_values_line(config: Any, source: str | None = None) -> str | None:
    """The one line refusing a config (from `source`, a file or --config, where named) that
    holds more values than MAX_CONFIG_VALUES, naming the setting that holds them; None if it
    holds fewer. Counted in a bounded walk, never expanded."""
    if config_values(config, MAX_CONFIG_VALUES) <= MAX_CONFIG_VALUES:
        return None
    return (f"{f'{source}: ' if source else ''}{_bloated_setting(config, study_schema())} holds more than "
            f"{MAX_CONFIG_VALUES:,} values (a YAML alias repeated inside itself, or a list far longer than a study "
            "needs); the paper's grid holds 139")


def config_sources_line(configfiles: list[str], given: Mapping[str, Any]) -> str | None:
    """too_many_values_line of each config file Snakemake read and of its --config values,
    so that the line names where the values are; None if none holds too many."""
    for path in configfiles:
        if (line := too_many_values_line(read_mapping(Path(path), "a YAML file of study settings"),
                                         f"config file {str(path)!r}")) is not None:
            return line
    return too_many_values_line(dict(given), "--config")


def _design(config: dict[str, Any], train_seeds: tuple[int, ...]) -> Design | None:
    if "design" not in config:
        return None
    try:
        design = design_from_config(config["design"], len(train_seeds))
    except UserError as error:
        raise UserError(f"config.{error}") from None
    if list(train_seeds) != sorted(train_seeds):
        raise UserError(f"config.train_seeds = {list(train_seeds)} is not allowed with a design: its blocks are "
                        "taken in increasing seed order, so list the seeds in increasing order")
    try:
        design.look_of(len(train_seeds))
    except UserError as error:
        raise UserError(f"config.train_seeds: {error}") from None
    return design


def load_study(config: dict[str, Any]) -> Study:
    if (line := too_many_values_line(config)) is not None:
        raise UserError(line)
    if "training" in config:
        config = {**config, "training": numbers_read(config["training"])}
        try:  # before the schema, whose line would only call it unknown
            refuse_retired(config["training"])
        except UserError as error:
            raise UserError(f"config.training: {error}") from None
    validate_schema(config)
    train_seeds, test_seeds = tuple(config["train_seeds"]), tuple(config["test_seeds"])
    shared = sorted(set(train_seeds) & set(test_seeds))
    if shared:
        raise UserError(f"config.test_seeds: seed {shared[0]} is also a training seed; test seeds must be ones training never used")
    training = _training_settings(config)
    published = _published_curve_name(config)
    return Study(
        run=config["run"],
        cells=expand_cells(config["series"]),
        series=tuple(config["series"]),
        train_seeds=train_seeds,
        test_seeds=test_seeds,
        test_episodes=config["test_episodes"],
        training=training,
        threads=config.get("threads", 1),
        resources=Resources(**config.get("resources", {})),
        tensorboard=config.get("tensorboard", True),
        published_curve=published,
        replace_finished=config.get("replace_finished", False),
        design=_design(config, train_seeds),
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


def read_study(root: Path, configfiles: list[Path] | None = None) -> Study:
    """The study as `snakemake --configfile F...` run in `root` sees it: the workflow's
    config.yaml, then each file merged on top."""
    root = Path(root)
    config: dict[str, Any] = {}
    for path in [root / "config.yaml", *(configfiles or [])]:
        mapping = read_mapping(path, "a YAML file of study settings")
        if (line := too_many_values_line(mapping, f"config file {str(path)!r}")) is not None:
            raise UserError(line)
        config = merged(config, mapping)
    return load_study(config)
