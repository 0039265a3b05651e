"""Every hyperparameter of a training run, named, documented and range-checked in one place.

Defaults are OpenAI baselines' `her` defaults (baselines/her/experiment/config.py) with the
study's protocol of docs/SEMANTICS.md sections 2 and 4: FetchSlide-v4, T = 60, 2 workers x 2 parallel
episodes, 96,000 training episodes.

Each field carries its description and its allowed values; the JSON schema of the
pipeline's `training:` block is generated from them (`training_schema`), so names,
defaults, types and ranges have this one definition. Every number is checked finite and in
range when a TrainConfig is made, before any work starts.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import reprlib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from bonus_her.common.errors import UserError
from bonus_her.common.yamlfile import read_mapping
from bonus_her.study.tasks import SUPPORTED_ENV_IDS

DEVICES = ("auto", "cpu", "cuda")
PRECISIONS = ("fp32", "bf16")


# Not mutated: input validation, checked by the bad-input catalogue; of this file the science core is the derived values (gamma, episodes per cycle and epoch).
# pragma: no mutate start
@dataclass(frozen=True)
class Allowed:
    """The values a setting may take: a closed or half-open interval, or a list of choices."""

    low: float | None = None
    high: float | None = None
    low_excluded: bool = False
    choices: tuple[str, ...] | None = None

    def admits(self, value: Any) -> bool:
        if self.choices is not None:
            return value in self.choices
        try:
            if not math.isfinite(value):
                return False
        except OverflowError:  # an integer too large for a float is far out of every range
            return False
        above = self.low is None or (value > self.low if self.low_excluded else value >= self.low)
        return above and (self.high is None or value <= self.high)

    def describe(self) -> str:
        if self.choices is not None:
            return ", ".join(self.choices)
        low = "" if self.low is None else f"{'>' if self.low_excluded else '>='} {self.low:g}"
        high = "" if self.high is None else f"<= {self.high:g}"
        return " and ".join(part for part in (low, high) if part) or "any finite number"

    def schema(self) -> dict[str, Any]:
        if self.choices is not None:
            return {"enum": list(self.choices)}
        bounds: dict[str, Any] = {}
        if self.low is not None:
            bounds["exclusiveMinimum" if self.low_excluded else "minimum"] = self.low
        if self.high is not None:
            bounds["maximum"] = self.high
        return bounds


# Values in error messages are cut short: a setting may be a 400-digit number or a YAML alias
# bomb, whose full repr would be a line of megabytes, or never end.
def shown(value: Any) -> str:
    short = reprlib.Repr()  # Python 3.11's Repr takes its limits as attributes only
    short.maxlevel, short.maxlist, short.maxdict = 2, 4, 4
    short.maxstring = short.maxlong = short.maxother = 40
    return short.repr(value)


# YAML 1.1 (PyYAML, Snakemake) reads 3e-4 and 1e6 as strings: it wants a dot in the mantissa
# and a sign in the exponent. Such a string is read as the number it writes.
_EXPONENT_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def number_from_text(spec_type: str, value: Any) -> Any:
    """`value` as a number where it is exponent notation that YAML 1.1 left a string (an
    integral one for an integer setting); anything else unchanged, for the checks."""
    if spec_type not in ("int", "float") or not isinstance(value, str) or not _EXPONENT_NUMBER.fullmatch(value):
        return value
    number = float(value)
    if spec_type == "int" and math.isfinite(number) and number.is_integer():
        return int(number)
    return number


def setting(default: Any, doc: str, **allowed: Any) -> Any:
    return field(default=default, metadata={"doc": doc, "allowed": Allowed(**allowed)})
# pragma: no mutate end


def discount_factor(horizon: int) -> float:
    """baselines' gamma for episodes of T steps: 1 - 1/T (her/experiment/config.py)."""
    return 1.0 - 1.0 / horizon


def ceil_div(numerator: int, denominator: int) -> int:
    return -(-numerator // denominator)


# Upper bounds keep a typo (an extra zero, an exponent) from turning into an allocation of
# terabytes or a run of centuries; they are far above anything baselines or the paper use.
_MANY = 1_000_000_000


@dataclass(frozen=True)
class TrainConfig:
    # Task and budget.
    env_id: str = setting("FetchSlide-v4", "gymnasium-robotics id of a sparse-reward Fetch task, real MuJoCo physics")
    horizon: int = setting(60, "T: steps per episode (the env's default of 50 is overridden)", low=1, high=10_000)
    episodes: int = setting(96_000, "training episodes over all workers", low=1, high=_MANY)
    # Parallelism of baselines' MPI setup, emulated in one process.
    n_workers: int = setting(2, "MPI ranks: each has its own replay buffer; gradients are summed", low=1, high=1024)
    rollouts_per_worker: int = setting(2, "rollout_batch_size: parallel episodes per worker per cycle", low=1, high=1024)
    n_cycles: int = setting(50, "cycles per epoch", low=1, high=1_000_000)
    n_batches: int = setting(40, "gradient steps per cycle", low=1, high=1_000_000)
    batch_size: int = setting(256, "transitions per worker per gradient step", low=1, high=1_000_000)
    n_test_rollouts: int = setting(10, "deterministic test rollouts per worker after each epoch", low=1, high=1_000_000)
    # Networks and optimisation.
    hidden_layers: int = setting(3, "hidden layers of the actor and critic MLPs", low=1, high=64)
    hidden_units: int = setting(256, "units per hidden layer", low=1, high=65_536)
    actor_lr: float = setting(0.001, "Adam learning rate of the actor", low=0.0, low_excluded=True, high=1.0)
    critic_lr: float = setting(0.001, "Adam learning rate of the critic", low=0.0, low_excluded=True, high=1.0)
    polyak: float = setting(0.95, "target <- polyak * target + (1 - polyak) * main, once per cycle", low=0.0, high=1.0)
    action_l2: float = setting(1.0, "weight of mean((pi / max_u)^2) in the actor loss", low=0.0, high=1e6)
    max_u: float = setting(1.0, "largest action magnitude; the actor outputs max_u * tanh", low=0.0, low_excluded=True, high=1e6)
    clip_return: bool = setting(True, "clip y below at -1/(1-gamma), the lowest return of rewards in [-1, 0] "
                                      "(baselines' --clip_return)")
    clip_pos_returns: bool = setting(True, "clip y above at 0 (baselines' clip_pos_returns, always on there)")
    reward_scale: float = setting(1.0, "every training reward (bonus included, relabelled ones too) is multiplied by "
                                       "it before the critic's target; the clip bounds stay", low=0.0,
                                  low_excluded=True, high=1e6)
    # Replay and HER.
    buffer_size: int = setting(1_000_000, "transitions per worker's replay buffer", low=1, high=_MANY)
    replay_k: int = setting(4, "HER future strategy: future_p = 1 - 1/(1 + k); 4 gives 0.8", low=0, high=1000)
    # Normalisation.
    clip_obs: float = setting(200.0, "raw observations and goals are clipped to +-clip_obs", low=0.0, low_excluded=True, high=1e9)
    norm_eps: float = setting(0.01, "smallest std of the normalisers", low=0.0, low_excluded=True, high=1e9)
    norm_clip: float = setting(5.0, "normalised inputs are clipped to +-norm_clip", low=0.0, low_excluded=True, high=1e9)
    # Exploration.
    noise_eps: float = setting(0.2, "std of the Gaussian action noise, in units of max_u", low=0.0, high=1.0)
    random_eps: float = setting(0.3, "probability of replacing the action with a uniform random one", low=0.0, high=1.0)
    # Execution (results depend on device and precision, so both are part of the hash).
    device: str = setting("cpu", "where the networks train; rollouts stay on the CPU", choices=DEVICES)
    precision: str = setting("fp32", "fp32, or bf16 autocast for the update's matrix products", choices=PRECISIONS)

    # Not mutated: input validation, checked by the bad-input catalogue.
    # pragma: no mutate start
    def __post_init__(self) -> None:
        for spec in fields(self):
            value = number_from_text(spec.type, getattr(self, spec.name))
            object.__setattr__(self, spec.name, value)
            allowed: Allowed = spec.metadata["allowed"]
            if spec.type == "bool":
                if not isinstance(value, bool):
                    raise UserError(f"{spec.name} = {shown(value)} is not allowed; it must be true or false")
                continue
            if spec.type == "str":
                if not isinstance(value, str) or (allowed.choices is not None and not allowed.admits(value)):
                    detail = f"allowed: {allowed.describe()}" if allowed.choices else "it must be a string"
                    raise UserError(f"{spec.name} = {shown(value)} is not allowed; {detail}")
                continue
            if spec.type == "int" and (isinstance(value, bool) or not isinstance(value, int)):
                raise UserError(f"{spec.name} = {shown(value)} is not allowed; it must be an integer {allowed.describe()}")
            if spec.type == "float":
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise UserError(f"{spec.name} = {shown(value)} is not allowed; it must be a number {allowed.describe()}")
                # 1 and 1.0 are one setting: store floats, so the config hash cannot tell them apart.
                value = float(value)
                object.__setattr__(self, spec.name, value)
            if not allowed.admits(value):
                raise UserError(f"{spec.name} = {shown(value)} is not allowed; it must be {allowed.describe()}")
        if self.buffer_size < self.horizon:
            raise UserError(f"buffer_size = {self.buffer_size} is not allowed; it must hold one episode of {self.horizon} steps")
    # pragma: no mutate end

    # The divisions live in module functions because mutmut skips decorated functions,
    # properties included; test_config pins every derived value.
    @property
    def gamma(self) -> float:
        return discount_factor(self.horizon)

    @property
    def episodes_per_cycle(self) -> int:
        return self.n_workers * self.rollouts_per_worker

    @property
    def episodes_per_epoch(self) -> int:
        return self.n_cycles * self.episodes_per_cycle

    @property
    def total_cycles(self) -> int:
        """Cycles that cover the episode budget (the last epoch may be partial)."""
        return ceil_div(self.episodes, self.episodes_per_cycle)

    @property
    def total_epochs(self) -> int:
        return ceil_div(self.total_cycles, self.n_cycles)

    # Not mutated: settings I/O and the schema, checked by the config tests.
    # pragma: no mutate start
    def with_overrides(self, **overrides: Any) -> "TrainConfig":
        return dataclasses.replace(self, **{k: v for k, v in overrides.items() if v is not None})

    def to_dict(self) -> dict[str, Any]:
        """The settings in their record form (record_form): what train.json, the model file
        and the checkpoint hold, and what `sha256` hashes."""
        return record_form(dataclasses.asdict(self))

    def sha256(self) -> str:
        canonical = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()


FIELD_NAMES = tuple(f.name for f in fields(TrainConfig))

# The record form. Trainings were recorded (and hashed) while one setting, `clip_target`,
# switched both bounds of the target together; baselines' two switches replaced it. So that
# those records keep their meaning and their hash, a record holds `clip_target` where the two
# switches agree (true: both bounds, false: neither) and the two switches only where they
# differ, which no earlier training could. A setting added since is left out of the record
# at the value every earlier training had in effect.
JOINT_CLIP = "clip_target"
CLIP_SWITCHES = ("clip_return", "clip_pos_returns")
EARLIER_VALUES = {"reward_scale": 1.0}


def record_form(settings: dict[str, Any]) -> dict[str, Any]:
    """Every setting of `settings` (all of TrainConfig's fields) as a record holds it, in
    field order, `clip_target` in `clip_return`'s place."""
    joint = settings["clip_return"] == settings["clip_pos_returns"]
    record = {}
    for name, value in settings.items():
        if name in EARLIER_VALUES and value == EARLIER_VALUES[name]:
            continue
        if joint and name in CLIP_SWITCHES:
            if name == CLIP_SWITCHES[0]:
                record[JOINT_CLIP] = value
            continue
        record[name] = value
    return record


def settings_of_record(record: dict[str, Any]) -> dict[str, Any]:
    """A record's settings under TrainConfig's field names: `clip_target` as both switches,
    a setting it leaves out at its earlier value; anything else as it is (for the checks)."""
    settings = {name: value for name, value in EARLIER_VALUES.items() if name not in record}
    for name, value in record.items():
        if name == JOINT_CLIP and not set(CLIP_SWITCHES) & set(record):
            settings |= dict.fromkeys(CLIP_SWITCHES, value)
        else:
            settings[name] = value
    return settings


# The agent's settings that the report's text describes (bonus_her.report.pdf.run_macros).
REPORTED_AGENT_SETTINGS = ("hidden_layers", "hidden_units", "replay_k", "n_workers")
_JSON_TYPES = {"int": "integer", "float": "number", "bool": "boolean", "str": "string"}


def numbers_read(mapping: Any) -> Any:
    """A `training:` block with its exponent-notation strings read as numbers
    (number_from_text), so that the schema sees what TrainConfig will; anything but a
    mapping unchanged."""
    if not isinstance(mapping, dict):
        return mapping
    types = {spec.name: spec.type for spec in fields(TrainConfig)}
    return {name: number_from_text(types.get(name, ""), value) for name, value in mapping.items()}


def training_schema() -> dict[str, Any]:
    """The JSON schema of the `training:` block: one property per field, with its range."""
    properties = {}
    for spec in fields(TrainConfig):
        allowed: Allowed = spec.metadata["allowed"]
        entry = {"description": spec.metadata["doc"], "default": spec.default}
        entry |= allowed.schema() if allowed.choices else {"type": _JSON_TYPES[spec.type], **allowed.schema()}
        properties[spec.name] = entry
    return {"type": "object", "additionalProperties": False, "properties": properties}


def refuse_retired(mapping: Any, where: str = "") -> None:
    """One line for settings a person wrote that still name `clip_target`: what replaces it."""
    if isinstance(mapping, dict) and JOINT_CLIP in mapping:
        value = shown(mapping[JOINT_CLIP])
        raise UserError(f"{JOINT_CLIP}{where} is no longer a setting: baselines' two switches replace it, "
                        f"clip_return (y >= -1/(1-gamma)) and clip_pos_returns (y <= 0), both true by default; "
                        f"{JOINT_CLIP}: {value} was both set to {value}")


def config_from_mapping(mapping: dict[str, Any], where: str = "") -> TrainConfig:
    """Training settings a person wrote (a config file, the command line)."""
    if not isinstance(mapping, dict):
        raise UserError(f"training settings must be a mapping of setting: value, not {type(mapping).__name__}")
    refuse_retired(mapping, where)
    return _config(mapping, where)


def config_from_record(record: dict[str, Any]) -> TrainConfig:
    """Training settings in their record form (TrainConfig.to_dict: a training's files, the
    workflow's params)."""
    if not isinstance(record, dict):
        raise UserError(f"training settings must be a mapping of setting: value, not {type(record).__name__}")
    if JOINT_CLIP in record and set(CLIP_SWITCHES) & set(record):
        raise UserError(f"a record of training settings holds {JOINT_CLIP} beside {' or '.join(CLIP_SWITCHES)}; "
                        f"it holds one or the other")
    return _config(settings_of_record(record))


def _config(mapping: dict[str, Any], where: str = "") -> TrainConfig:
    unknown = sorted(set(mapping) - set(FIELD_NAMES))
    if unknown:
        raise UserError(f"unknown training setting {unknown[0]!r}{where}; allowed: {', '.join(FIELD_NAMES)}")
    return TrainConfig(**mapping)


def load_config(path: Path | None) -> TrainConfig:
    """Read a YAML file of training settings, flat (setting: value) or a pipeline config whose
    `training:` block holds them (its other keys are the study's); no file means the paper's
    defaults."""
    if path is None:
        return TrainConfig()
    mapping = read_mapping(path, "a YAML file of training settings, flat or under a training: block")
    if "training" in mapping:
        beside = sorted(set(mapping) & set(FIELD_NAMES))
        if beside:
            # Either could be meant (the pipeline itself refuses a setting outside the block).
            raise UserError(f"config file {str(path)!r} has the training setting {beside[0]!r} beside its training: "
                            "block; put every training setting in the block")
        return config_from_mapping(mapping["training"], where=f" in the training: block of {str(path)!r}")
    return config_from_mapping(mapping, where=f" in {str(path)!r} (a flat file of settings, or a pipeline config "
                                              "with a training: block)")


def configuration_reference() -> str:
    """Every training setting as a Markdown table: name, default, allowed values, meaning
    (docs/CONFIGURATION.md holds it; a test keeps the two the same)."""
    rows = ["| setting | default | allowed | meaning |", "|---|---|---|---|"]
    for spec in fields(TrainConfig):
        allowed: Allowed = spec.metadata["allowed"]
        values = "true, false" if spec.type == "bool" else (
            ", ".join(SUPPORTED_ENV_IDS) if spec.name == "env_id" else allowed.describe())
        default = json.dumps(spec.default) if spec.type in ("bool", "str") else f"{spec.default:,}".replace(",", "_")
        rows.append(f"| `{spec.name}` | `{default}` | {values} | {spec.metadata['doc']} |")
    return "\n".join(rows) + "\n"


def settings_help() -> str:
    """The training settings, one per line with default and meaning, for `bonus-her train --help`."""
    width = max(len(name) for name in FIELD_NAMES)
    lines = [f"  {spec.name:<{width}}  {spec.default!s:<10} {spec.metadata['doc']}" for spec in fields(TrainConfig)]
    return "training settings (a --config file sets them; default, meaning):\n" + "\n".join(lines)
# pragma: no mutate end
