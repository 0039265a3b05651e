"""What the study says every run's files hold, and the checks of each file against it.

A file can be intact and sensible on its own and still belong to another study: a training
of 16 episodes where the budget is 8, an evaluation of 200 episodes where the study gives 2,
another env or horizon, another test seed, a record of another cell. collect_run checks a
training seed's files and check_runs each run record against the study before any table is
built from them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from bonus_her.analysis.checker import Checker, short
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig, config_from_record

_STUDY = "the study's"


@dataclass(frozen=True)
class StudyPlan:
    """The study's training settings and test budget: what each run must have done."""

    training: TrainConfig
    test_seeds: tuple[int, ...]
    test_episodes: int

    @classmethod
    def of(cls, training: dict[str, Any], test_seeds, test_episodes: int) -> "StudyPlan":
        """From the plain values the workflow passes its jobs."""
        return cls(config_from_record(dict(training)), tuple(sorted(test_seeds)), test_episodes)

    @property
    def episodes(self) -> int:
        """Every cycle runs all its episodes, so a budget is spent in whole cycles."""
        return self.training.total_cycles * self.training.episodes_per_cycle

    @property
    def updates(self) -> int:
        return self.training.total_cycles * self.training.n_batches


def check_settings(check: Checker, summary: dict, plan: StudyPlan) -> None:
    """train.json's settings and totals are the study's: its config (setting by setting), its
    hash, its env, and the episodes, updates and epochs that the budget gives."""
    config, wanted = check.get(summary, "config"), plan.training.to_dict()
    for name in sorted(set(config) | set(wanted)):
        if config.get(name) != wanted.get(name) or type(config.get(name)) is not type(wanted.get(name)):
            raise check.fail(f"has config.{name} = {short(config.get(name))} where the study's training settings give "
                             f"{wanted.get(name)!r}")
    check.equal(summary, "config_sha256", plan.training.sha256(), f"{_STUDY} settings")
    check.equal(summary, "env", plan.training.env_id, f"{_STUDY} env")
    check.equal(summary, "episodes", plan.episodes, f"{_STUDY} budget")
    check.equal(summary, "updates", plan.updates, f"{_STUDY} budget")
    check.equal(summary, "epochs", plan.training.total_epochs, f"{_STUDY} budget")


def check_curve(check: Checker, points: list[dict], plan: StudyPlan, horizon: int, where: str) -> None:
    """One point per epoch of the study's budget, ending at its updates, and every test reward
    within an unmodified episode's [-T, 0]; `where` names a point ("epoch row", "curve point")."""
    if len(points) != plan.training.total_epochs or points[-1]["updates"] != plan.updates:
        raise check.fail(f"has {len(points)} epochs ending at {points[-1]['updates']} updates where {_STUDY} budget "
                         f"gives {plan.training.total_epochs} ending at {plan.updates}")
    for index, point in enumerate(points):
        if not -horizon <= point["test_reward"] <= 0:
            raise check.fail(f"has a test_reward of {short(point['test_reward'])} in {where} {index}, outside "
                             f"[-{horizon}, 0] (an unmodified episode's range)")


def check_record(check: Checker, record: dict, plan: StudyPlan, cell: Cell, seed: int) -> None:
    """A run record is the one of its folder's cell and seed, of the study's env, horizon and
    budget, evaluated on the study's test seeds with its episodes per test seed."""
    check.equal(record, "cell", cell.label, "the cell of its folder")
    check.equal(record, "seed", seed, "the training seed of its folder")
    check.equal(record, "env", plan.training.env_id, f"{_STUDY} env")
    check.equal(record, "horizon", plan.training.horizon, f"{_STUDY} horizon")
    check.equal(record, "episodes", plan.episodes, f"{_STUDY} budget")
    check_curve(check, record["curve"], plan, plan.training.horizon, "curve point")
    test_seeds = [result["test_seed"] for result in record["evaluations"]]
    if test_seeds != list(plan.test_seeds):
        raise check.fail(f"has evaluations of the test seeds {short(test_seeds)} where {_STUDY} are "
                         f"{list(plan.test_seeds)!r}")
    for index, result in enumerate(record["evaluations"]):
        if result["episodes"] != plan.test_episodes:
            raise check.fail(f"has evaluations[{index}].'episodes' = {short(result['episodes'])} where {_STUDY} "
                             f"test_episodes give {plan.test_episodes}")
