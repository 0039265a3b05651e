"""Every hyperparameter of a training run, named and documented in one place.

Defaults are OpenAI baselines' `her` defaults (baselines/her/experiment/config.py) with the
study's protocol of SPEC sections 2 and 4: FetchSlide-v4, T = 60, 2 workers x 2 parallel
episodes, 96,000 training episodes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import yaml

from bonus_her.errors import UserError

DEVICES = ("auto", "cpu", "cuda")
PRECISIONS = ("fp32", "bf16")


@dataclass(frozen=True)
class TrainConfig:
    # Task and budget.
    env_id: str = "FetchSlide-v4"  # gymnasium-robotics id, real MuJoCo physics
    horizon: int = 60  # T: steps per episode (the env's default of 50 is overridden)
    episodes: int = 96_000  # training episodes over all workers
    # Parallelism of baselines' MPI setup, emulated in one process.
    n_workers: int = 2  # MPI ranks: each has its own replay buffer; gradients are summed
    rollouts_per_worker: int = 2  # rollout_batch_size: parallel episodes per worker per cycle
    n_cycles: int = 50  # cycles per epoch
    n_batches: int = 40  # gradient steps per cycle
    batch_size: int = 256  # transitions per worker per gradient step
    n_test_rollouts: int = 10  # deterministic test rollouts per worker after each epoch
    # Networks and optimisation.
    hidden_layers: int = 3
    hidden_units: int = 256
    actor_lr: float = 0.001
    critic_lr: float = 0.001
    polyak: float = 0.95  # target <- polyak * target + (1 - polyak) * main, once per cycle
    action_l2: float = 1.0  # weight of mean((pi / max_u)^2) in the actor loss
    max_u: float = 1.0
    clip_target: bool = True  # clip y to [-1/(1-gamma), 0] as baselines does (clip_pos_returns)
    # Replay and HER.
    buffer_size: int = 1_000_000  # transitions per worker's buffer
    replay_k: int = 4  # HER future strategy: future_p = 1 - 1/(1 + k) = 0.8
    # Normalisation.
    clip_obs: float = 200.0  # raw observations and goals are clipped to +-clip_obs
    norm_eps: float = 0.01
    norm_clip: float = 5.0
    # Exploration.
    noise_eps: float = 0.2  # std of Gaussian action noise, times max_u
    random_eps: float = 0.3  # probability of replacing the action with a uniform random one
    # Execution (results depend on device and precision, so both are part of the hash).
    device: str = "cpu"  # auto | cpu | cuda: where the networks train; rollouts stay on CPU
    precision: str = "fp32"  # fp32 | bf16 (autocast for the update's matrix products)

    def __post_init__(self) -> None:
        positive = (
            "horizon", "episodes", "n_workers", "rollouts_per_worker", "n_cycles", "n_batches",
            "batch_size", "n_test_rollouts", "hidden_layers", "hidden_units", "buffer_size",
        )
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise UserError(f"{name} = {value!r} is not allowed; it must be a positive integer")
        for spec in fields(self):
            if spec.type == "float":
                value = getattr(self, spec.name)
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise UserError(f"{spec.name} = {value!r} is not allowed; it must be a number")
                # 1 and 1.0 are one setting: store floats, so the config hash cannot tell them apart.
                object.__setattr__(self, spec.name, float(value))
        if self.replay_k < 0:
            raise UserError(f"replay_k = {self.replay_k!r} is not allowed; it must be >= 0")
        if not 0.0 <= self.polyak <= 1.0:
            raise UserError(f"polyak = {self.polyak!r} is not allowed; it must be in [0, 1]")
        if self.device not in DEVICES:
            raise UserError(f"device {self.device!r} is unknown; allowed: {', '.join(DEVICES)}")
        if self.precision not in PRECISIONS:
            raise UserError(f"precision {self.precision!r} is unknown; allowed: {', '.join(PRECISIONS)}")
        if self.buffer_size < self.horizon:
            raise UserError(f"buffer_size = {self.buffer_size} must hold at least one episode of {self.horizon} steps")

    @property
    def gamma(self) -> float:
        return 1.0 - 1.0 / self.horizon

    @property
    def episodes_per_cycle(self) -> int:
        return self.n_workers * self.rollouts_per_worker

    @property
    def episodes_per_epoch(self) -> int:
        return self.n_cycles * self.episodes_per_cycle

    @property
    def total_cycles(self) -> int:
        """Cycles that cover the episode budget (the last epoch may be partial)."""
        return -(-self.episodes // self.episodes_per_cycle)

    @property
    def total_epochs(self) -> int:
        return -(-self.total_cycles // self.n_cycles)

    def with_overrides(self, **overrides: Any) -> "TrainConfig":
        return dataclasses.replace(self, **{k: v for k, v in overrides.items() if v is not None})

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def sha256(self) -> str:
        canonical = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()


FIELD_NAMES = tuple(f.name for f in fields(TrainConfig))


def config_from_mapping(mapping: dict[str, Any]) -> TrainConfig:
    unknown = sorted(set(mapping) - set(FIELD_NAMES))
    if unknown:
        raise UserError(f"unknown training setting {unknown[0]!r}; allowed: {', '.join(FIELD_NAMES)}")
    return TrainConfig(**mapping)


def load_config(path: Path | None) -> TrainConfig:
    """Read a YAML file of TrainConfig fields; no file means the paper's defaults."""
    if path is None:
        return TrainConfig()
    try:
        mapping = yaml.safe_load(Path(path).read_text()) or {}
    except FileNotFoundError:
        raise UserError(f"config file {str(path)!r} does not exist") from None
    except yaml.YAMLError as error:
        raise UserError(f"config file {str(path)!r} is not valid YAML: {str(error).splitlines()[0]}") from None
    if not isinstance(mapping, dict):
        raise UserError(f"config file {str(path)!r} must hold a mapping of setting: value")
    return config_from_mapping(mapping)
