"""What a run's trainings cost, measured from its own finished trainings, and how far a
sequential study's blocks are.

A finished training's core-seconds come from its train job's benchmark file (Snakemake's
cpu_time) when it ran in one job, and otherwise from its timing.csv (the wall seconds of its
epochs) times the torch threads it used: a resumed training's benchmark file holds its last
job alone. A training counts where the pipeline finds it (results/<run>/) or, failing that,
where it is archived (validation/study/<run>/, which keeps the benchmark file beside it).
Before any has finished, the cost rests on bench/throughput.py's figure, and the line says so.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

from bonus_her.study.archive import ARCHIVE, finished_trainings
from bonus_her.study.layout import CELL, EVALUATION, SUMMARY, TIMING, TRAIN_BENCHMARK, cell_path, results_dir
from bonus_her.study.preset import Study

# Whole-loop training throughput of one core, fp32, FetchSlide-v4 (bench/throughput.py on this
# project's 2-core Xeon VM): the basis of a run's cost until one of its own trainings has finished.
EPISODES_PER_CORE_SECOND = 4.1
BENCH_SOURCE = (f"{EPISODES_PER_CORE_SECOND} episodes per core-second: bench/throughput.py, FetchSlide-v4 fp32 on a "
                "2-core Xeon; none of this run's trainings has finished")


@dataclass(frozen=True)
class TrainingCost:
    core_seconds: float
    episodes: int
    source: str  # "benchmark" or "timing.csv": the file its core-seconds come from


def _finite_seconds(value: object) -> float | None:
    try:
        seconds = float(value)
    except (TypeError, ValueError):
        return None
    return seconds if 0 <= seconds < math.inf else None


def benchmark_cpu_seconds(path: Path) -> float | None:
    """The cpu_time of a Snakemake benchmark file's first row; None if missing or damaged."""
    try:
        with Path(path).open(newline="") as handle:
            rows = list(csv.DictReader(handle, delimiter="\t"))
    except (OSError, UnicodeDecodeError, csv.Error):
        return None
    return _finite_seconds(rows[0].get("cpu_time")) if rows else None


def timing_seconds(path: Path) -> float | None:
    """The summed seconds of a timing.csv's epochs; None if missing or damaged."""
    try:
        with Path(path).open(newline="") as handle:
            seconds = [_finite_seconds(row.get("seconds")) for row in csv.DictReader(handle)]
    except (OSError, UnicodeDecodeError, csv.Error):
        return None
    return sum(seconds) if seconds and None not in seconds else None


def training_cost(folder: Path, benchmark: Path) -> TrainingCost | None:
    """One finished training's cost (see the module docstring); None if its train.json or
    timing.csv cannot be read."""
    try:
        summary = json.loads((folder / Path(SUMMARY).name).read_text())
        episodes, threads = summary["episodes"], max(summary["threads"])
        parts = len(summary["provenance"]["code_parts"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes <= 0 or not isinstance(threads, int):
        return None
    cpu = benchmark_cpu_seconds(benchmark) if parts == 1 else None
    if cpu is not None:
        return TrainingCost(cpu, episodes, "benchmark")
    wall = timing_seconds(folder / Path(TIMING).name)
    return None if wall is None else TrainingCost(wall * threads, episodes, "timing.csv")


def _archived(root: Path, run: str) -> set[str]:
    archive = Path(root) / ARCHIVE / run
    return {str(folder) for folder in finished_trainings(archive)} if archive.is_dir() else set()


def training_costs(root: Path, study: Study) -> dict[tuple[str, int], TrainingCost]:
    """(cell label, seed) -> cost of each of the study's finished trainings, in the results
    where it is trained, else in the archive."""
    results, archive = Path(root) / results_dir(study.run), Path(root) / ARCHIVE / study.run
    archived = _archived(root, study.run)
    costs = {}
    for cell, seed in ((cell, seed) for seed in study.train_seeds for cell in study.cells):
        training = CELL.format(cell=cell.dirname, seed=seed)
        in_results = (results / training / Path(SUMMARY).name).exists()
        run_root = archive if not in_results and training in archived else results
        cost = training_cost(run_root / training, cell_path(run_root, TRAIN_BENCHMARK, cell, seed))
        if cost is not None:
            costs[cell.label, seed] = cost
    return costs


@dataclass(frozen=True)
class Speed:
    """Core-seconds a training episode costs, and where that figure comes from."""

    core_seconds_per_episode: float
    measured: int  # trainings it was measured on; 0 for bench/throughput.py's figure
    sources: tuple[str, ...]

    def core_hours(self, trainings: int, episodes: int) -> float:
        return trainings * episodes * self.core_seconds_per_episode / 3600

    def basis(self, episodes: int) -> str:
        if not self.measured:
            return BENCH_SOURCE
        return (f"{format_hours(self.core_hours(1, episodes))} a training, measured on {self.measured} of this run's "
                f"finished trainings: {', '.join(self.sources)}")


def speed_of(costs: list[TrainingCost]) -> Speed:
    if not costs:
        return Speed(1 / EPISODES_PER_CORE_SECOND, 0, ())
    counts = {source: sum(cost.source == source for cost in costs) for source in ("benchmark", "timing.csv")}
    sources = tuple(f"{count} {source} file{'s' if count != 1 else ''}" for source, count in counts.items() if count)
    return Speed(sum(cost.core_seconds for cost in costs) / sum(cost.episodes for cost in costs), len(costs), sources)


def measured_speed(root: Path, study: Study) -> Speed:
    return speed_of(list(training_costs(root, study).values()))


def format_hours(hours: float) -> str:
    """Core-hours as the cost lines print them: core-minutes below a tenth of an hour, two
    decimals below 10 hours, whole hours above."""
    if 0 < hours < 0.1:
        return f"{hours * 60:.1f} core-minutes"
    return f"{hours:,.2f} core-hours" if hours < 10 else f"{hours:,.0f} core-hours"


def cost_line(study: Study, pending: int, speed: Speed) -> str:
    """The line a run with trainings to do states before it starts."""
    episodes = study.training.episodes
    return (f"run {study.run}: {pending} training{'s' if pending != 1 else ''} to run, {episodes:,} episodes each: "
            f"about {format_hours(speed.core_hours(pending, episodes))} ({speed.basis(episodes)})")


def block_lines(root: Path, study: Study, states: dict[tuple[str, int], str]) -> list[str]:
    """Per block of a sequential study's training seeds: its trainings trained, evaluated
    and archived, the core-hours they used and those left. `states` is `bonus-her status`'s
    state of each (cell label, seed) in results/<run>/; an archived training counts as trained,
    and as evaluated with every test seed's evaluation archived. Empty without a design."""
    if study.design is None:
        return []
    archive, size = Path(root) / ARCHIVE / study.run, study.design.block_seeds
    archived = _archived(root, study.run)
    costs = training_costs(root, study)
    speed = speed_of(list(costs.values()))
    lines = []
    for first in range(0, len(study.train_seeds), size):
        seeds = study.train_seeds[first:first + size]
        trainings = [(cell, seed) for seed in seeds for cell in study.cells]
        stored = [CELL.format(cell=cell.dirname, seed=seed) in archived for cell, seed in trainings]
        trained = [states[cell.label, seed] in ("finished", "trained") or kept
                   for (cell, seed), kept in zip(trainings, stored)]
        evaluated = [states[cell.label, seed] == "finished" or (kept and all(
            cell_path(archive, EVALUATION, cell, seed, test_seed=test_seed).exists() for test_seed in study.test_seeds))
            for (cell, seed), kept in zip(trainings, stored)]
        used = sum(costs[cell.label, seed].core_seconds for cell, seed in trainings if (cell.label, seed) in costs)
        left = speed.core_hours(len(trainings) - sum(trained), study.training.episodes)
        lines.append(
            f"block {first // size + 1} (seeds {seeds[0]}-{seeds[-1]}, {len(trainings)} trainings): {sum(trained)} "
            f"trained, {sum(evaluated)} evaluated, {sum(stored)} archived under {ARCHIVE / study.run}; "
            f"{format_hours(used / 3600)} used, about {format_hours(left)} left ({speed.basis(study.training.episodes)})")
    return lines
