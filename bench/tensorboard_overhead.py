"""What TensorBoard events cost a training: the time spent writing them against the run's time.

Trains the same short run (FetchReach-v4, 2 workers, 3 epochs of 10 cycles by default)
with and without events, alternating, and also times the event writer's own calls inside
the runs that write events. Prints a table and writes JSON under bench/out/. The writer's
share is the number to read: whole-run times on a shared machine differ by more than it.

    .venv/bin/python bench/tensorboard_overhead.py [--repeats 2] [--epochs 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from bonus_her.common.atomic import write_json_atomic
from bonus_her.files.run_files import TrainOutputs
from bonus_her.study.cells import REFERENCE
from bonus_her.study.config import TrainConfig
from bonus_her.training import tensorboard_log
from bonus_her.training.train import train_cell

OUT = Path(__file__).resolve().parent / "out"


class TimedEpochLog(tensorboard_log.EpochLog):
    seconds = 0.0

    def __init__(self, *args, **kwargs) -> None:
        start = time.perf_counter()
        super().__init__(*args, **kwargs)
        TimedEpochLog.seconds += time.perf_counter() - start

    def scalars(self, *args, **kwargs) -> None:
        start = time.perf_counter()
        super().scalars(*args, **kwargs)
        TimedEpochLog.seconds += time.perf_counter() - start

    def close(self) -> None:
        start = time.perf_counter()
        super().close()
        TimedEpochLog.seconds += time.perf_counter() - start


def one_run(config: TrainConfig, events: bool, root: Path) -> tuple[float, float]:
    """(whole run's seconds, seconds inside the event writer)."""
    TimedEpochLog.seconds = 0.0
    directory = Path(tempfile.mkdtemp(dir=root))
    start = time.perf_counter()
    with open(os.devnull, "w") as log:
        train_cell(REFERENCE, config, 0, TrainOutputs.in_directory(directory / "out"), log=log,
                   tensorboard=directory / "events" if events else None)
    return time.perf_counter() - start, TimedEpochLog.seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--epochs", type=int, default=3)
    args = parser.parse_args()
    config = TrainConfig(env_id="FetchReach-v4", horizon=50, n_cycles=10, episodes=40 * args.epochs)
    import bonus_her.training.train

    bonus_her.training.train.EpochLog = TimedEpochLog
    rows = {"with events": [], "without": []}
    with tempfile.TemporaryDirectory() as root:
        for _ in range(args.repeats):
            for name, events in (("with events", True), ("without", False)):
                rows[name].append(one_run(config, events, Path(root)))
    with_events = [total for total, _ in rows["with events"]]
    without = [total for total, _ in rows["without"]]
    writer = [inside for _, inside in rows["with events"]]
    result = {
        "config": {"env_id": config.env_id, "epochs": args.epochs, "episodes": config.episodes},
        "run_seconds_with_events": with_events, "run_seconds_without": without,
        "writer_seconds": writer,
        "writer_share": sum(writer) / sum(with_events),
        "run_time_ratio": sum(with_events) / sum(without),
    }
    print(f"{'':>20s} {'run (s)':>10s} {'writer (s)':>11s}")
    for name, values in rows.items():
        for total, inside in values:
            print(f"{name:>20s} {total:10.2f} {inside:11.4f}")
    print(f"writer's share of a run with events: {100 * result['writer_share']:.3f}%; "
          f"runs with / without events: {result['run_time_ratio']:.3f}")
    OUT.mkdir(exist_ok=True)
    write_json_atomic(OUT / "tensorboard_overhead.json", result)


if __name__ == "__main__":
    main()
