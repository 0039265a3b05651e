"""What a training counts as it runs: episodes, rewards and successes per epoch and for the
whole run, the rewards per stage and per replay source, the learning curve and the timings.
All of it is plain data, saved in the checkpoint and written to train.json at the end."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, is_dataclass

import numpy as np

from bonus_her.agent.episodes import Episodes, Transitions
from bonus_her.agent.reward import bonus_reward, stage_matches
from bonus_her.files.run_files import REPLAY_KEYS, REWARD_STAGES
from bonus_her.study.cells import Cell


@dataclass
class EpochTotals:
    """Sums over training episodes, for the epoch in progress and for the whole run."""

    episodes: int = 0
    reward: float = 0.0
    successes: float = 0.0

    def add(self, returns: np.ndarray, successes: np.ndarray) -> None:
        self.episodes += len(returns)
        self.reward += float(np.sum(returns, dtype=np.float64))
        self.successes += float(np.sum(successes, dtype=np.float64))

    # Methods, not properties: mutmut skips decorated functions.
    def mean_reward(self) -> float:
        return self.reward / self.episodes

    def success_rate(self) -> float:
        return self.successes / self.episodes


@dataclass
class StageTotals:
    """Training steps per stage of the original reward, for the analytic check of the bonus rule."""

    steps: int = 0
    reward_sum: float = 0.0  # training reward, bonuses included
    bonus_steps: int = 0  # steps where the bonus was applied

    def add(self, in_stage: np.ndarray, training_reward: np.ndarray, applied: np.ndarray) -> None:
        self.steps += int(in_stage.sum())
        self.reward_sum += float(training_reward[in_stage].sum(dtype=np.float64))
        self.bonus_steps += int((applied & in_stage).sum())


@dataclass
class ReplayTotals:
    """Replayed transitions the critic learned from, for the check of the bonus rule on them."""

    transitions: int = 0
    reward_sum: float = 0.0  # training reward, bonuses included
    bonus_transitions: int = 0  # training reward differs from the original reward
    drawn_transitions: int = 0  # the stored draw of the transition's own step is set


@dataclass
class Progress:
    cycle: int = 0
    updates: int = 0
    epoch: EpochTotals = field(default_factory=EpochTotals)
    run: EpochTotals = field(default_factory=EpochTotals)
    stages: dict[str, StageTotals] = field(default_factory=lambda: {stage: StageTotals() for stage in REWARD_STAGES})
    replay: dict[str, ReplayTotals] = field(default_factory=lambda: {key: ReplayTotals() for key in REPLAY_KEYS})
    curve: list[dict] = field(default_factory=list)
    timings: list[float] = field(default_factory=list)
    seconds: float = 0.0
    threads: list[int] = field(default_factory=list)  # torch thread counts used, in order of use
    # The code version of each part of the run, taken when it started or resumed, with the
    # episode it started from (bonus_her.training.provenance.code_version's fields).
    code_parts: list[dict] = field(default_factory=list)

    # Not mutated: the checkpoint's plain-data form, pinned bit for bit by the slow resume tests.
    # pragma: no mutate start
    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "Progress":
        """The inverse of to_dict: nested totals come back as their dataclasses."""
        defaults = cls()
        values = {}
        for spec in fields(cls):
            # A checkpoint written before code parts were recorded resumes with none for its first part.
            missing = spec.name == "code_parts" and spec.name not in data
            default, value = getattr(defaults, spec.name), [] if missing else data[spec.name]
            if is_dataclass(default):
                value = type(default)(**value)
            elif isinstance(default, dict) and all(is_dataclass(item) for item in default.values()):
                value = {key: type(default[key])(**item) for key, item in value.items()}
            values[spec.name] = value
        return cls(**values)
    # pragma: no mutate end


def episode_statistics(episodes: Episodes, cell: Cell) -> tuple[np.ndarray, np.ndarray]:
    """Per episode: the return including bonuses, and success at the final step."""
    returns = bonus_reward(episodes.reward, episodes.bonus_drawn, cell).sum(axis=1, dtype=np.float64)
    return returns, episodes.success[:, -1]


def add_stage_totals(stages: dict[str, StageTotals], episodes: Episodes, cell: Cell) -> None:
    training_reward = bonus_reward(episodes.reward, episodes.bonus_drawn, cell)
    applied = episodes.bonus_drawn & stage_matches(episodes.reward, cell.stage)
    stages["NG"].add(episodes.reward < 0, training_reward, applied)
    stages["G"].add(episodes.reward >= 0, training_reward, applied)


def add_replay_totals(replay: dict[str, ReplayTotals], batch: Transitions, drawn: np.ndarray) -> None:
    """Add one batch to the totals; `drawn` is the stored draw of each transition's own step,
    looked up by the caller from the buffer, not taken from the gathering under check."""
    with_bonus = batch.reward != batch.original_reward
    for goal, kept in (("original", ~batch.relabelled), ("relabelled", batch.relabelled)):
        for stage, in_stage in (("NG", batch.original_reward < 0), ("G", batch.original_reward >= 0)):
            chosen = kept & in_stage
            totals = replay[f"{goal}/{stage}"]
            totals.transitions += int(chosen.sum())
            totals.reward_sum += float(batch.reward[chosen].sum(dtype=np.float64))
            totals.bonus_transitions += int((with_bonus & chosen).sum())
            totals.drawn_transitions += int((drawn & chosen).sum())
