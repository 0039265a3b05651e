"""Train one cell (P, B, N): baselines' DDPG + HER loop with the bonus reward.

The loop, per cycle: every worker runs its parallel episodes with exploration, stores them
and updates the normalisers from HER samples of them; then n_batches gradient steps on
every worker's batch (gradients summed); then one target update. After each epoch's
cycles, deterministic test rollouts give the learning-curve point, and a checkpoint is
written. A run restarted with the same arguments resumes from its checkpoint and ends
bit-identical to an uninterrupted one.

Departures from baselines, each for a stated reason:
- The workers live in one process (their batches are stacked), so there is one set of
  weights by construction instead of MPI-synchronised copies.
- Each episode is reset with a seed of its own (envs.episode_seed) rather than one seeded
  stream per env, so resuming needs no simulator state.
- torch.optim.Adam adds epsilon to the bias-corrected sqrt(v); MpiAdam adds it before the
  bias correction. They differ only where sqrt(v) is of the order of 1e-8.
- Normaliser sums are float64.
"""

from __future__ import annotations

import csv
import io
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np
import torch

from bonus_her import versions
from bonus_her.atomic import write_bytes_atomic, write_json_atomic, write_text_atomic
from bonus_her.cells import Cell
from bonus_her.checkpoint import CorruptCheckpoint, load_checkpoint, save_checkpoint
from bonus_her.config import TrainConfig
from bonus_her.ddpg import DDPG
from bonus_her.envs import EPOCH_TEST_STREAM, TRAIN_STREAM, env_dimensions, episode_seed, make_env
from bonus_her.her import future_probability
from bonus_her.layout import checkpoint_name, progress_path
from bonus_her.replay import Episodes, ReplayBuffer, sample_episodes
from bonus_her.reward import bonus_reward, draw_bonus, stage_matches
from bonus_her.rollout import run_episodes, test_episodes

MODEL_FORMAT = "bonus-her-model/1"
CURVE_COLUMNS = (
    "epoch", "episodes", "updates", "train_reward", "train_success_rate", "test_reward", "test_success_rate",
)

# Independent numpy streams, one per purpose, so that no draw shifts another's sequence.
_RNG_PURPOSES = ("bonus", "exploration", "her", "storage")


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

    @property
    def mean_reward(self) -> float:
        return self.reward / self.episodes

    @property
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
class Progress:
    cycle: int = 0
    updates: int = 0
    epoch: EpochTotals = field(default_factory=EpochTotals)
    run: EpochTotals = field(default_factory=EpochTotals)
    stages: dict[str, StageTotals] = field(default_factory=lambda: {"NG": StageTotals(), "G": StageTotals()})
    curve: list[dict] = field(default_factory=list)
    timings: list[float] = field(default_factory=list)
    seconds: float = 0.0


def episode_statistics(episodes: Episodes, cell: Cell) -> tuple[np.ndarray, np.ndarray]:
    """Per episode: the return including bonuses, and success at the final step."""
    returns = bonus_reward(episodes.reward, episodes.bonus_drawn, cell).sum(axis=1, dtype=np.float64)
    return returns, episodes.success[:, -1]


def add_stage_totals(stages: dict[str, StageTotals], episodes: Episodes, cell: Cell) -> None:
    training_reward = bonus_reward(episodes.reward, episodes.bonus_drawn, cell)
    applied = episodes.bonus_drawn & stage_matches(episodes.reward, cell.stage)
    stages["NG"].add(episodes.reward < 0, training_reward, applied)
    stages["G"].add(episodes.reward >= 0, training_reward, applied)


def split_workers(episodes: Episodes, n_workers: int) -> list[Episodes]:
    per_worker = len(episodes) // n_workers
    names = Episodes.__dataclass_fields__
    return [
        Episodes(**{name: getattr(episodes, name)[w * per_worker : (w + 1) * per_worker] for name in names})
        for w in range(n_workers)
    ]


class Trainer:
    def __init__(self, cell: Cell, config: TrainConfig, seed: int, threads: int = 1):
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(True)
        self.cell, self.config, self.seed = cell, config, seed
        self.envs = [make_env(config.env_id, config.horizon) for _ in range(config.episodes_per_cycle)]
        self.reward_function = self.envs[0].compute_reward
        obs_dim, goal_dim, action_dim = env_dimensions(self.envs[0])
        generator = torch.Generator().manual_seed(seed)
        self.agent = DDPG(config, obs_dim, goal_dim, action_dim, generator)
        capacity = config.buffer_size // config.horizon
        self.buffers = [ReplayBuffer(capacity, config.horizon, obs_dim, goal_dim, action_dim) for _ in range(config.n_workers)]
        self.rngs = {name: np.random.default_rng([seed, index]) for index, name in enumerate(_RNG_PURPOSES)}
        self.future_p = future_probability(config.replay_k)
        self.progress = Progress()

    # --- checkpoint -------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "cell": self.cell.label,
            "config": self.config.to_dict(),
            "seed": self.seed,
            "device": str(self.agent.device),
            "agent": self.agent.state_dict(),
            "buffers": [buffer.state_dict() for buffer in self.buffers],
            "rngs": {name: rng.bit_generator.state for name, rng in self.rngs.items()},
            "progress": self.progress,
        }

    def load_state_dict(self, state: dict) -> None:
        identity = (state["cell"], state["config"], state["seed"], state["device"])
        if identity != (self.cell.label, self.config.to_dict(), self.seed, str(self.agent.device)):
            raise CorruptCheckpoint("it belongs to another cell, seed, configuration or device")
        self.agent.load_state_dict(state["agent"])
        for buffer, buffer_state in zip(self.buffers, state["buffers"]):
            buffer.load_state_dict(buffer_state)
        for name, rng_state in state["rngs"].items():
            self.rngs[name].bit_generator.state = rng_state
        self.progress = state["progress"]

    # --- the loop ---------------------------------------------------------------------
    def exploring_policy(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return self.agent.explore(self.agent.act(obs, goal), self.rngs["exploration"])

    def run_cycle(self) -> Episodes:
        """One cycle; returns its training episodes (with their bonus draws)."""
        config, progress = self.config, self.progress
        n_envs, horizon = config.episodes_per_cycle, config.horizon
        first_episode = progress.cycle * n_envs
        seeds = [episode_seed(self.seed, TRAIN_STREAM, first_episode + i) for i in range(n_envs)]
        draws = draw_bonus(self.rngs["bonus"].random((n_envs, horizon)), self.cell.probability)
        episodes = run_episodes(self.envs, seeds, horizon, self.exploring_policy, draws)
        returns, successes = episode_statistics(episodes, self.cell)
        progress.epoch.add(returns, successes)
        progress.run.add(returns, successes)
        add_stage_totals(progress.stages, episodes, self.cell)
        for buffer, worker_episodes in zip(self.buffers, split_workers(episodes, config.n_workers)):
            buffer.store(worker_episodes, self.rngs["storage"])
            normalizing = sample_episodes(
                worker_episodes, self.rngs["her"], len(worker_episodes) * horizon,
                self.future_p, self.reward_function, self.cell,
            )
            self.agent.update_normalizers(normalizing)
        for _ in range(config.n_batches):
            batches = [
                buffer.sample(self.rngs["her"], config.batch_size, self.future_p, self.reward_function, self.cell)
                for buffer in self.buffers
            ]
            self.agent.update(batches)
        progress.updates += config.n_batches
        self.agent.update_targets()
        self.agent.sync_rollout_actor()
        progress.cycle += 1
        return episodes

    def test_epoch(self) -> tuple[float, float]:
        """Deterministic test rollouts in the unmodified env: (mean return, success rate).

        Every epoch tests on the same fixed set of episodes (initial states and goals), so
        the points of a learning curve differ by the policy alone.
        """
        count = self.config.n_test_rollouts * len(self.envs)
        seeds = [episode_seed(self.seed, EPOCH_TEST_STREAM, index) for index in range(count)]
        returns, successes = test_episodes(self.envs, seeds, self.config.horizon, self.agent.act)
        return float(np.mean(returns)), float(np.mean(successes))

    def finish_epoch(self, log: TextIO) -> None:
        progress = self.progress
        epoch = len(progress.curve)
        test_reward, test_success = self.test_epoch()
        progress.curve.append(
            {
                "epoch": epoch,
                "episodes": progress.run.episodes,
                "updates": progress.updates,
                "train_reward": progress.epoch.mean_reward,
                "train_success_rate": progress.epoch.success_rate,
                "test_reward": test_reward,
                "test_success_rate": test_success,
            }
        )
        progress.epoch = EpochTotals()
        print(
            f"[{self.cell.label} seed {self.seed}] epoch {epoch + 1}/{self.config.total_epochs} "
            f"episodes {progress.run.episodes} train_reward {progress.curve[-1]['train_reward']:.3f} "
            f"test_success {test_success:.3f} test_reward {test_reward:.3f}",
            file=log,
            flush=True,
        )

    def run(self, checkpoint_path: Path | None, log: TextIO = sys.stderr) -> None:
        config, progress = self.config, self.progress
        segment_start = time.perf_counter()
        epoch_start = time.perf_counter()
        while progress.cycle < config.total_cycles:
            self.run_cycle()
            if progress.cycle % config.n_cycles == 0 or progress.cycle == config.total_cycles:
                self.finish_epoch(log)
                now = time.perf_counter()
                progress.timings.append(now - epoch_start)
                progress.seconds += now - segment_start
                segment_start = epoch_start = now
                if checkpoint_path is not None:
                    save_checkpoint(checkpoint_path, self.state_dict())
                    write_json_atomic(
                        progress_path(checkpoint_path),
                        {"epoch": len(progress.curve), "episodes": progress.run.episodes,
                         "seconds": round(progress.seconds, 3)},
                    )

    # --- outputs ----------------------------------------------------------------------
    def write_outputs(self, out_dir: Path) -> dict:
        out_dir.mkdir(parents=True, exist_ok=True)
        progress = self.progress
        model = {
            "format": MODEL_FORMAT,
            "cell": self.cell.label,
            "seed": self.seed,
            "config": self.config.to_dict(),
            "actor": self.agent.actor.state_dict(),
            "critic": self.agent.critic.state_dict(),
            "obs_normalizer": self.agent.obs_normalizer.state_dict(),
            "goal_normalizer": self.agent.goal_normalizer.state_dict(),
        }
        buffer = io.BytesIO()
        torch.save(model, buffer)
        write_bytes_atomic(out_dir / "model.pt", buffer.getvalue())
        write_text_atomic(out_dir / "curve.csv", curve_csv(progress.curve))
        write_text_atomic(
            out_dir / "timing.csv",
            "epoch,seconds\n" + "".join(f"{epoch},{seconds:.3f}\n" for epoch, seconds in enumerate(progress.timings)),
        )
        summary = {
            "cell": self.cell.label,
            "seed": self.seed,
            "env": self.config.env_id,
            "train_reward": progress.run.mean_reward,
            "train_success_rate": progress.run.success_rate,
            "episodes": progress.run.episodes,
            "updates": progress.updates,
            "epochs": len(progress.curve),
            "stage_rewards": {stage: asdict(totals) for stage, totals in progress.stages.items()},
            "seconds": round(progress.seconds, 3),
            "device": str(self.agent.device),
            "config": self.config.to_dict(),
            "config_sha256": self.config.sha256(),
            "versions": versions(),
        }
        write_json_atomic(out_dir / "train.json", summary)
        return summary


def curve_csv(rows: list[dict]) -> str:
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=CURVE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({key: repr(value) if isinstance(value, float) else value for key, value in row.items()})
    return text.getvalue()


def train_cell(
    cell: Cell,
    config: TrainConfig,
    seed: int,
    out_dir: Path,
    checkpoint_dir: Path | None,
    threads: int = 1,
    log: TextIO = sys.stderr,
) -> dict:
    """Train (or resume) one cell and write model.pt, curve.csv, timing.csv and train.json."""
    trainer = Trainer(cell, config, seed, threads)
    checkpoint_path = None if checkpoint_dir is None else Path(checkpoint_dir) / checkpoint_name(cell, seed, config)
    if checkpoint_path is not None and checkpoint_path.exists():
        try:
            trainer.load_state_dict(load_checkpoint(checkpoint_path))
            print(f"resuming {cell.label} seed {seed} from {checkpoint_path} at cycle {trainer.progress.cycle}", file=log)
        except Exception as error:  # noqa: BLE001 - a checkpoint that cannot be used means starting over
            print(f"checkpoint {checkpoint_path} is unusable ({error}); starting over", file=log)
            trainer = Trainer(cell, config, seed, threads)
    trainer.run(checkpoint_path, log)
    summary = trainer.write_outputs(Path(out_dir))
    if checkpoint_path is not None:
        checkpoint_path.unlink(missing_ok=True)
        progress_path(checkpoint_path).unlink(missing_ok=True)
    return summary
