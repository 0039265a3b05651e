"""TensorBoard scalars of a training run, one point per epoch.

What baselines logs to debug a run that does not learn: test and train success and reward,
the critic and actor losses, the critic's mean Q, the normalisers' statistics, and the speed.
The x axis is the number of training episodes, so runs of different sizes line up. The
learning curve of record is curve.csv; these events are for watching a run.

A run writes into its directory from the episode it starts at: events of later episodes
(written before an interruption, after the checkpoint it resumes from, or by an earlier
run started over) are dropped through TensorBoard's purge_step, so every step appears once.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

EVENT_FILE_PREFIX = "events.out.tfevents."
# The longest wait for the clock to pass an earlier event file's second; a file stamped
# further ahead (written under a clock ahead of this one) is not waited for.
MAX_WAIT_SECONDS = 2.0


def wait_past_newest_event_file(directory: Path) -> None:
    """TensorBoard reads a run's event files in name order, and a name starts with the second
    its writer opened (then host, pid, counter). A writer opened in the same second as an
    earlier one can sort before it, and the earlier file's later steps would then replace the
    ones this writer purged: so wait until that second has passed."""
    stamps = [int(stamp) for name in os.listdir(directory) if name.startswith(EVENT_FILE_PREFIX)
              and (stamp := name[len(EVENT_FILE_PREFIX):].split(".")[0]).isdigit()]
    if stamps:
        delay = max(stamps) + 1 - time.time()
        if 0 < delay <= MAX_WAIT_SECONDS:
            time.sleep(delay)


class EpochLog:
    """A SummaryWriter, or nothing at all when no directory is given."""

    def __init__(self, directory: Path | None, resumed_at_episode: int = 0) -> None:
        self.writer = None
        if directory is not None:
            from torch.utils.tensorboard import SummaryWriter

            Path(directory).mkdir(parents=True, exist_ok=True)
            wait_past_newest_event_file(Path(directory))
            self.writer = SummaryWriter(str(directory), purge_step=resumed_at_episode + 1)

    def scalars(self, episodes: int, values: dict[str, float]) -> None:
        if self.writer is None:
            return
        for name, value in values.items():
            self.writer.add_scalar(name, value, global_step=episodes)
        self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def epoch_scalars(row: dict, losses: tuple[float, float, float], obs_normalizer: object, goal_normalizer: object,
                  seconds: float, episodes: int) -> dict[str, float]:
    """One epoch's scalars under baselines' logger keys (in TensorBoard groups): its curve
    point `row`, the mean (critic loss, actor loss, Q) of its updates, the normalisers'
    statistics, and training episodes per second."""
    critic_loss, actor_loss, mean_q = losses
    return {
        "test/success_rate": row["test_success_rate"], "test/reward": row["test_reward"],
        "train/success_rate": row["train_success_rate"], "train/reward": row["train_reward"],
        "loss/critic": critic_loss, "loss/actor": actor_loss, "train/mean_Q": mean_q,
        "stats_o/mean_norm": float(np.linalg.norm(obs_normalizer.mean)),
        "stats_o/std_norm": float(np.linalg.norm(obs_normalizer.std)),
        "stats_g/mean_norm": float(np.linalg.norm(goal_normalizer.mean)),
        "stats_g/std_norm": float(np.linalg.norm(goal_normalizer.std)),
        "speed/episodes_per_second": episodes / seconds if seconds > 0 else float("nan"),
    }
