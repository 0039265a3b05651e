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

from pathlib import Path


class EpochLog:
    """A SummaryWriter, or nothing at all when no directory is given."""

    def __init__(self, directory: Path | None, resumed_at_episode: int = 0) -> None:
        self.writer = None
        if directory is not None:
            from torch.utils.tensorboard import SummaryWriter

            Path(directory).mkdir(parents=True, exist_ok=True)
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
