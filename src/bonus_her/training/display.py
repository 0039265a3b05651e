"""How a training run reports its progress: a live bar at a terminal, plain lines in a log.

A person at a terminal gets a tqdm bar over the run's cycles with the episodes, the last
test success and the time left. A job log or a SLURM output file (not a terminal) gets one
timestamped line per epoch through the logging module, which stays readable in a file.
"""

from __future__ import annotations

import logging
import time
from typing import TextIO


class EpochDisplay:
    def __init__(self, stream: TextIO, label: str, total_cycles: int, done_cycles: int) -> None:
        self.label, self.total_cycles, self.stream = label, total_cycles, stream
        self.started, self.done_at_start = time.perf_counter(), done_cycles
        self.bar = None
        # Not registered with logging (getLogger would keep one per run for ever), and so
        # without a parent: nothing propagates to the root logger.
        self.logger = logging.Logger("bonus_her.training.train", logging.INFO)
        self.handler = logging.StreamHandler(stream)
        self.handler.setFormatter(logging.Formatter("%(asctime)s %(message)s", "%Y-%m-%d %H:%M:%S"))
        self.logger.addHandler(self.handler)
        if _is_terminal(stream):
            from tqdm import tqdm

            self.bar = tqdm(total=total_cycles, initial=done_cycles, desc=label, unit="cycle", file=stream,
                            dynamic_ncols=True)

    def cycle_done(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def epoch_done(self, epoch: int, total_epochs: int, cycle: int, row: dict) -> None:
        summary = (f"[{self.label}] epoch {epoch}/{total_epochs} episodes {row['episodes']} "
                   f"train_reward {row['train_reward']:.3f} test_success {row['test_success_rate']:.3f} "
                   f"test_reward {row['test_reward']:.3f}")
        if self.bar is not None:
            self.bar.set_postfix(episodes=row["episodes"], test_success=f"{row['test_success_rate']:.3f}")
            self.bar.write(summary, file=self.stream)
            return
        self.logger.info(f"{summary} ({self.time_left(cycle)} left)")

    def time_left(self, cycle: int) -> str:
        done = cycle - self.done_at_start
        if done <= 0:
            return "unknown"
        seconds = (time.perf_counter() - self.started) / done * (self.total_cycles - cycle)
        hours, rest = divmod(int(seconds), 3600)
        return f"{hours}:{rest // 60:02d}:{rest % 60:02d}"

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        self.logger.removeHandler(self.handler)


def _is_terminal(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False
