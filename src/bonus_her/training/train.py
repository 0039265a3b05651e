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

import os
import sys
import time
from pathlib import Path
from typing import TextIO

import numpy as np
import torch

from bonus_her.agent.ddpg import DDPG
from bonus_her.agent.device import cpu_bf16_flags, describe_bf16, torch_cuda
from bonus_her.agent.episodes import Episodes
from bonus_her.agent.her import future_probability
from bonus_her.agent.replay import HerSampler, ReplayBuffer, episode_bytes
from bonus_her.agent.reward import draw_bonus
from bonus_her.common.atomic import locked_directory, write_json_atomic
from bonus_her.common.errors import UserError
from bonus_her.files.checkpoint import CorruptCheckpoint, load_checkpoint, save_checkpoint
from bonus_her.files.run_files import TrainOutputs
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.study.layout import progress_path
from bonus_her.training.display import EpochDisplay
from bonus_her.training.envs import EPOCH_TEST_STREAM, TRAIN_STREAM, env_dimensions, episode_seed, make_env
from bonus_her.training.outputs import finished_training, write_outputs
from bonus_her.training.progress import (
    EpochTotals,
    Progress,
    add_replay_totals,
    add_stage_totals,
    episode_statistics,
)
from bonus_her.training.provenance import code_version
from bonus_her.training.rollout import run_episodes, test_episodes
from bonus_her.training.tensorboard_log import EpochLog, epoch_scalars

# Independent numpy streams, one per purpose, so that no draw shifts another's sequence.
_RNG_PURPOSES = ("bonus", "exploration", "her", "storage")


def split_workers(episodes: Episodes, n_workers: int) -> list[Episodes]:
    per_worker = len(episodes) // n_workers
    names = Episodes.__dataclass_fields__
    return [
        Episodes(**{name: getattr(episodes, name)[w * per_worker : (w + 1) * per_worker] for name in names})
        for w in range(n_workers)
    ]


class Trainer:
    """One cell's training: the agent, one replay buffer per worker, the random streams and
    the progress, driven cycle by cycle by `run`; its whole state is a checkpoint."""

    def __init__(self, cell: Cell, config: TrainConfig, seed: int, threads: int = 1, lean_step: bool = True):
        """`lean_step`: step the envs with lean_fetch (the default) or with gymnasium-robotics'
        own step, which gives the same bits more slowly (bench/throughput.py times both)."""
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(True)
        self.cell, self.config, self.seed, self.threads = cell, config, seed, threads
        self.envs = [make_env(config.env_id, lean_step) for _ in range(config.episodes_per_cycle)]
        self.reward_function = self.envs[0].compute_reward
        obs_dim, goal_dim, action_dim = env_dimensions(self.envs[0])
        check_replay_fits(config, obs_dim, goal_dim, action_dim)
        generator = torch.Generator().manual_seed(seed)
        self.agent = DDPG(config, obs_dim, goal_dim, action_dim, generator)
        capacity = config.buffer_size // config.horizon
        self.buffers = [ReplayBuffer(capacity, config.horizon, obs_dim, goal_dim, action_dim) for _ in range(config.n_workers)]
        self.rngs = {name: np.random.default_rng([seed, index]) for index, name in enumerate(_RNG_PURPOSES)}
        self.sampler = HerSampler(self.reward_function, cell, future_probability(config.replay_k))
        # Taken now: the outputs are written hours later, when the checkout may have moved on.
        self.code = code_version()
        self.progress = Progress(threads=[threads], code_parts=[{"from_episode": 0, **self.code}])
        # Sums of (critic loss, actor loss, mean Q) over the updates since the last epoch's
        # scalars, for monitoring only; on the agent's device, where the update returns them.
        self.update_sums = torch.zeros(3, device=self.agent.device)
        self.updates_summed = 0

    # --- the loop ---------------------------------------------------------------------
    def exploring_policy(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return self.agent.explore(self.agent.act(obs, goal), self.rngs["exploration"])

    def store(self, episodes: Episodes) -> None:
        """Each worker stores its share of the new episodes, then the normalisers take in a
        HER sample (relabelled goals included) of those episodes only: baselines'
        store_episode with update_stats, T transitions per episode."""
        horizon = self.config.horizon
        for buffer, worker_episodes in zip(self.buffers, split_workers(episodes, self.config.n_workers)):
            buffer.store(worker_episodes, self.rngs["storage"])
            count = len(worker_episodes)
            self.agent.update_normalizers(self.sampler.sample(worker_episodes, count, self.rngs["her"], count * horizon))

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
        self.store(episodes)
        for _ in range(config.n_batches):
            batches = [buffer.sample(self.rngs["her"], config.batch_size, self.sampler) for buffer in self.buffers]
            self.update_sums += self.agent.update(batches)
            self.updates_summed += 1
            for buffer, batch in zip(self.buffers, batches):
                add_replay_totals(progress.replay, batch, buffer.storage.bonus_drawn[batch.episode, batch.t])
        progress.updates += config.n_batches
        self.agent.update_targets()
        self.agent.sync_rollout_actor()
        progress.cycle += 1
        return episodes

    def test_epoch(self, epoch: int) -> tuple[float, float]:
        """Deterministic test rollouts in the unmodified env: (mean return, success rate).

        Each epoch tests on fresh episodes (initial states and goals), as baselines' evaluator
        draws new ones every epoch, so the test error of one epoch does not persist into the
        next. The episodes depend on the training seed and the epoch only, so every cell of
        one training seed is tested on the same goals (a paired comparison).
        """
        count = self.config.n_test_rollouts * len(self.envs)
        first = epoch * count
        seeds = [episode_seed(self.seed, EPOCH_TEST_STREAM, first + index) for index in range(count)]
        returns, successes = test_episodes(self.envs, seeds, self.config.horizon, self.agent.act)
        return float(np.mean(returns)), float(np.mean(successes))

    def finish_epoch(self) -> dict:
        """Test, append the learning-curve point and return it."""
        progress = self.progress
        epoch = len(progress.curve)
        test_reward, test_success = self.test_epoch(epoch)
        row = {
            "epoch": epoch,
            "episodes": progress.run.episodes,
            "updates": progress.updates,
            "train_reward": progress.epoch.mean_reward(),
            "train_success_rate": progress.epoch.success_rate(),
            "test_reward": test_reward,
            "test_success_rate": test_success,
        }
        progress.curve.append(row)
        progress.epoch = EpochTotals()
        return row

    def mean_update_losses(self) -> tuple[float, float, float]:
        """(critic loss, actor loss, mean Q) averaged over the updates since the last call."""
        # A partial last epoch, or one resumed part-way, has summed fewer updates than n_cycles x n_batches.
        losses = (self.update_sums / max(1, self.updates_summed)).tolist()
        self.update_sums.zero_()
        self.updates_summed = 0
        return losses[0], losses[1], losses[2]

    def scalars(self, row: dict, seconds: float, episodes: int) -> dict[str, float]:
        """The epoch's TensorBoard scalars."""
        agent = self.agent
        return epoch_scalars(row, self.mean_update_losses(), agent.obs_normalizer, agent.goal_normalizer, seconds,
                             episodes)

    def run(self, checkpoint_path: Path | None, log: TextIO | None = None, tensorboard: Path | None = None) -> None:
        log = log or sys.stderr
        config, progress = self.config, self.progress
        if config.device == "auto" and self.agent.device.type == "cpu":
            print(f"device auto: training on the CPU: {torch_cuda().describe()}", file=log)
        if config.precision == "bf16" and self.agent.device.type == "cpu" and not cpu_bf16_flags():
            print(f"precision bf16 on the CPU: {describe_bf16([])}", file=log)
        display = EpochDisplay(log, f"{self.cell.label} seed {self.seed}", config.total_cycles, progress.cycle)
        events = EpochLog(tensorboard, resumed_at_episode=progress.run.episodes)
        segment_start = epoch_start = time.perf_counter()
        epoch_first_episode = progress.run.episodes
        try:
            while progress.cycle < config.total_cycles:
                self.run_cycle()
                display.cycle_done()
                if progress.cycle % config.n_cycles == 0 or progress.cycle == config.total_cycles:
                    row = self.finish_epoch()
                    now = time.perf_counter()
                    progress.timings.append(now - epoch_start)
                    progress.seconds += now - segment_start
                    events.scalars(row["episodes"], self.scalars(row, now - epoch_start,
                                                                    row["episodes"] - epoch_first_episode))
                    display.epoch_done(len(progress.curve), config.total_epochs, progress.cycle, row)
                    segment_start = epoch_start = now
                    epoch_first_episode = row["episodes"]
                    if checkpoint_path is not None:
                        self.save(checkpoint_path)
        finally:
            display.close()
            events.close()

    # --- checkpoint -------------------------------------------------------------------
    # Not mutated: checkpoint state, pinned bit for bit by the slow resume tests.
    # pragma: no mutate start
    def identity(self) -> dict:
        """What a checkpoint must match to be resumed: a run is a function of these alone."""
        return {"cell": self.cell.label, "config": self.config.to_dict(), "seed": self.seed,
                "device": str(self.agent.device)}

    def state_dict(self) -> dict:
        """Plain data and arrays only, so the checkpoint file can never carry code."""
        return {
            "identity": self.identity(),
            "threads": self.threads,
            "agent": self.agent.state_dict(),
            "buffers": [buffer.state_dict() for buffer in self.buffers],
            "rngs": {name: rng.bit_generator.state for name, rng in self.rngs.items()},
            "progress": self.progress.to_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore a checkpoint; CorruptCheckpoint if it is another run's or malformed."""
        if state.get("identity") != self.identity():
            raise CorruptCheckpoint("it belongs to another cell, seed, configuration or device")
        try:
            self.agent.load_state_dict(state["agent"])
            if len(state["buffers"]) != len(self.buffers):
                raise ValueError(f"{len(state['buffers'])} replay buffers for {len(self.buffers)} workers")
            for buffer, buffer_state in zip(self.buffers, state["buffers"]):
                buffer.load_state_dict(buffer_state)
            if set(state["rngs"]) != set(self.rngs):
                raise ValueError("the random streams differ")
            for name, rng_state in state["rngs"].items():
                self.rngs[name].bit_generator.state = rng_state
            self.progress = Progress.from_dict(state["progress"])
        except (KeyError, TypeError, ValueError, RuntimeError) as error:
            raise CorruptCheckpoint(f"its contents are malformed ({type(error).__name__}: {error})") from None
        if self.threads not in self.progress.threads:
            self.progress.threads.append(self.threads)
        self.progress.code_parts.append({"from_episode": self.progress.run.episodes, **self.code})

    def save(self, checkpoint_path: Path) -> None:
        """The checkpoint, then the progress file that `bonus-her status` reads."""
        progress = self.progress
        save_checkpoint(checkpoint_path, self.state_dict())
        write_json_atomic(progress_path(checkpoint_path), {
            "epoch": len(progress.curve), "episodes": progress.run.episodes, "seconds": round(progress.seconds, 3),
        })
    # pragma: no mutate end


def check_replay_fits(config: TrainConfig, obs_dim: int, goal_dim: int, action_dim: int) -> None:
    """Refuse, before allocating, replay buffers that could never fit in this machine's memory."""
    per_episode = episode_bytes(config.horizon, obs_dim, goal_dim, action_dim)
    needed = config.n_workers * (config.buffer_size // config.horizon) * per_episode
    available = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if needed > available:
        raise UserError(
            f"buffer_size = {config.buffer_size} is not allowed here: {config.n_workers} replay buffers of it need "
            f"{needed / 2**30:.1f} GiB, more than this machine's {available / 2**30:.1f} GiB of memory"
        )


# Not mutated: checkpoint handling, checked by the slow resume and damage tests.
# pragma: no mutate start
def _resume(trainer: Trainer, checkpoint_path: Path, log: TextIO) -> bool:
    """Load the checkpoint into the trainer; False if it is proven unusable (start over).

    A file that cannot be read for a passing reason (I/O, memory) is no proof that it is bad:
    the job stops with one line and the checkpoint stays for the next try.
    """
    try:
        state = load_checkpoint(checkpoint_path)
        trainer.load_state_dict(state)
    except CorruptCheckpoint as error:
        print(f"checkpoint {checkpoint_path} is unusable ({error}); starting over", file=log)
        return False
    except (OSError, MemoryError) as error:
        raise UserError(f"checkpoint {str(checkpoint_path)!r} could not be read ({type(error).__name__}: {error}); it "
                        "is kept: fix the cause and rerun to resume") from None
    print(f"resuming {trainer.cell.label} seed {trainer.seed} from {checkpoint_path} at cycle "
          f"{trainer.progress.cycle}", file=log)
    if state.get("threads") != trainer.threads:
        # Results are bit-identical at one thread count only; train.json lists every count used.
        print(f"warning: resuming with {trainer.threads} torch threads where the checkpoint used "
              f"{state.get('threads')}: the result will not be bit-identical to an uninterrupted run", file=log)
    return True
# pragma: no mutate end


def train_cell(
    cell: Cell,
    config: TrainConfig,
    seed: int,
    outputs: TrainOutputs,
    checkpoint: Path | None = None,
    threads: int = 1,
    log: TextIO | None = None,
    tensorboard: Path | None = None,
    keep_finished: bool = False,
) -> dict | None:
    """Train (or resume from `checkpoint`) one cell and write its four outputs; returns the
    summary, or None when `keep_finished` and the outputs already hold this very training.

    The outputs' folder is locked for the whole training, whoever trains (the pipeline's train
    job or the CLI), so that two trainings never write one folder's files. The checkpoint is
    written after every epoch and deleted once the outputs are complete; `tensorboard`, when
    given, is the directory of the run's TensorBoard events.
    """
    log = log or sys.stderr  # looked up now: the caller may have redirected sys.stderr
    with locked_directory(outputs.summary.parent):
        if keep_finished and finished_training(outputs, cell, seed, config):
            return None
        trainer = Trainer(cell, config, seed, threads)
        if checkpoint is not None and checkpoint.exists() and not _resume(trainer, checkpoint, log):
            trainer = Trainer(cell, config, seed, threads)
        trainer.run(checkpoint, log, tensorboard)
        summary = write_outputs(outputs, trainer.cell, trainer.seed, trainer.config, trainer.agent, trainer.progress)
    if checkpoint is not None:
        checkpoint.unlink(missing_ok=True)
        progress_path(checkpoint).unlink(missing_ok=True)
    return summary
