"""The files one training writes, and their columns and keys: defined here, once, for the
trainer that writes them and for everything that reads them (without importing torch)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from bonus_her.study.integrity import file_sha256  # noqa: F401 - named here for the readers of these files

MODEL_FILENAME = "model.safetensors"
CURVE_COLUMNS = (
    "epoch", "episodes", "updates", "train_reward", "train_success_rate", "test_reward", "test_success_rate",
)
# Stages of the original reward: NG where the goal is not reached (r = -1), G where it is.
REWARD_STAGES = ("NG", "G")
# Replayed transitions keep their original goal or get one relabelled by HER.
REPLAY_GOALS = ("original", "relabelled")
# train.json's replay totals: by goal, and by stage of the original reward.
REPLAY_KEYS = tuple(f"{goal}/{stage}" for goal in REPLAY_GOALS for stage in REWARD_STAGES)


@dataclass(frozen=True)
class TrainOutputs:
    """Where a training writes its four files: the pipeline's rule names them, the CLI puts
    them in its --out directory."""

    model: Path
    curve: Path
    summary: Path
    timing: Path

    @classmethod
    def in_directory(cls, directory: Path) -> "TrainOutputs":
        directory = Path(directory)
        return cls(model=directory / MODEL_FILENAME, curve=directory / "curve.csv",
                   summary=directory / "train.json", timing=directory / "timing.csv")

    def paths(self) -> tuple[Path, ...]:
        return (self.model, self.curve, self.summary, self.timing)
