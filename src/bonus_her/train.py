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
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import TextIO

import numpy as np
import torch

from bonus_her.atomic import write_json_atomic, write_text_atomic
from bonus_her.cells import Cell
from bonus_her.checkpoint import CorruptCheckpoint, load_checkpoint, save_checkpoint
from bonus_her.config import TrainConfig
from bonus_her.ddpg import DDPG
from bonus_her.display import EpochDisplay
from bonus_her.envs import EPOCH_TEST_STREAM, TRAIN_STREAM, env_dimensions, episode_seed, make_env
from bonus_her.episodes import Episodes, Transitions
from bonus_her.errors import UserError
from bonus_her.her import future_probability
from bonus_her.layout import progress_path
from bonus_her.model import SavedModel, save_model
from bonus_her.provenance import code_version, provenance
from bonus_her.replay import HerSampler, ReplayBuffer
from bonus_her.reward import bonus_reward, draw_bonus, stage_matches
from bonus_her.rollout import run_episodes, test_episodes
from bonus_her.run_files import CURVE_COLUMNS, REPLAY_KEYS, REWARD_STAGES, TrainOutputs
from bonus_her.tensorboard_log import EpochLog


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
    # episode it started from (bonus_her.provenance.code_version's fields).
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
        self.cell, self.config, self.seed, self.threads = cell, config, seed, threads
        self.envs = [make_env(config.env_id) for _ in range(config.episodes_per_cycle)]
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

    # Not mutated: TensorBoard scalars only: nothing of them feeds back into training.
    # pragma: no mutate start
    def monitoring(self, row: dict, seconds: float, episodes: int) -> dict[str, float]:
        """The epoch's TensorBoard scalars (baselines' logger keys, in TensorBoard groups)."""
        # A partial last epoch, or one resumed part-way, has summed fewer updates than n_cycles x n_batches.
        critic_loss, actor_loss, mean_q = (self.update_sums / max(1, self.updates_summed)).tolist()
        self.update_sums.zero_()
        self.updates_summed = 0
        agent = self.agent
        return {
            "test/success_rate": row["test_success_rate"], "test/reward": row["test_reward"],
            "train/success_rate": row["train_success_rate"], "train/reward": row["train_reward"],
            "loss/critic": critic_loss, "loss/actor": actor_loss, "train/mean_Q": mean_q,
            "stats_o/mean_norm": float(np.linalg.norm(agent.obs_normalizer.mean)),
            "stats_o/std_norm": float(np.linalg.norm(agent.obs_normalizer.std)),
            "stats_g/mean_norm": float(np.linalg.norm(agent.goal_normalizer.mean)),
            "stats_g/std_norm": float(np.linalg.norm(agent.goal_normalizer.std)),
            "speed/episodes_per_second": episodes / seconds if seconds > 0 else float("nan"),
        }
    # pragma: no mutate end

    def run(self, checkpoint_path: Path | None, log: TextIO | None = None, tensorboard: Path | None = None) -> None:
        log = log or sys.stderr
        config, progress = self.config, self.progress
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
                    events.scalars(row["episodes"], self.monitoring(row, now - epoch_start,
                                                                    row["episodes"] - epoch_first_episode))
                    display.epoch_done(len(progress.curve), config.total_epochs, progress.cycle, row)
                    segment_start = epoch_start = now
                    epoch_first_episode = row["episodes"]
                    if checkpoint_path is not None:
                        self.save(checkpoint_path)
        finally:
            display.close()
            events.close()

    # --- outputs ----------------------------------------------------------------------
    def write_outputs(self, outputs: TrainOutputs) -> dict:
        progress = self.progress
        save_model(outputs.model, SavedModel(
            cell=self.cell, seed=self.seed, config=self.config,
            actor=self.agent.actor.state_dict(), critic=self.agent.critic.state_dict(),
            obs_normalizer=self.agent.obs_normalizer.state_dict(),
            goal_normalizer=self.agent.goal_normalizer.state_dict(),
        ))
        write_text_atomic(outputs.curve, curve_csv(progress.curve))
        write_text_atomic(
            outputs.timing,
            "epoch,seconds\n" + "".join(f"{epoch},{seconds:.3f}\n" for epoch, seconds in enumerate(progress.timings)),
        )
        summary = {
            "cell": self.cell.label,
            "seed": self.seed,
            "env": self.config.env_id,
            "train_reward": progress.run.mean_reward(),
            "train_success_rate": progress.run.success_rate(),
            "episodes": progress.run.episodes,
            "updates": progress.updates,
            "epochs": len(progress.curve),
            "stage_rewards": {stage: asdict(totals) for stage, totals in progress.stages.items()},
            "replay_rewards": {key: asdict(totals) for key, totals in progress.replay.items()},
            "seconds": round(progress.seconds, 3),
            "device": str(self.agent.device),
            "threads": progress.threads,
            "config": self.config.to_dict(),
            "config_sha256": self.config.sha256(),
            "provenance": {**provenance(str(self.agent.device), code=first_code_version(progress.code_parts)),
                           "code_parts": progress.code_parts},
        }
        write_json_atomic(outputs.summary, summary)
        return summary


def first_code_version(code_parts: list[dict]) -> dict:
    """The code version the run started with; unknown for a run resumed from a checkpoint
    that predates the record of code parts."""
    if not code_parts or code_parts[0]["from_episode"] != 0:
        return {"git_commit": None, "git_dirty": None, "package": None}
    return {name: value for name, value in code_parts[0].items() if name != "from_episode"}


def curve_csv(rows: list[dict]) -> str:
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=CURVE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    # csv writes each (Python) float with str(): the shortest text that reads back as the same float.
    writer.writerows(rows)
    return text.getvalue()


def check_replay_fits(config: TrainConfig, obs_dim: int, goal_dim: int, action_dim: int) -> None:
    """Refuse, before allocating, replay buffers that could never fit in this machine's memory."""
    horizon = config.horizon
    # ReplayBuffer's arrays: T + 1 observations and achieved goals, T goals, actions, success
    # and reward (float32), T bonus draws (bool).
    per_episode = 4 * ((horizon + 1) * (obs_dim + goal_dim) + horizon * (goal_dim + action_dim + 2)) + horizon
    needed = config.n_workers * (config.buffer_size // horizon) * per_episode
    available = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if needed > available:
        raise UserError(
            f"buffer_size = {config.buffer_size} is not allowed here: {config.n_workers} replay buffers of it need "
            f"{needed / 2**30:.1f} GiB, more than this machine's {available / 2**30:.1f} GiB of memory"
        )


def finished_training(outputs: TrainOutputs, cell: Cell, seed: int, config: TrainConfig) -> bool:
    """True if the outputs are those of this very training, finished; UserError if another's.

    Outputs are never silently overwritten: a finished run of the same cell, seed and
    settings means there is nothing to do, and anything else there must be replaced on
    purpose (the CLI's --force).
    """
    directory = outputs.summary.parent
    if directory.exists() and not directory.is_dir():
        raise UserError(f"output directory {str(directory)!r} is a file; pass a directory for the training's outputs")
    present = [path.name for path in outputs.paths() if path.exists()]
    if not present:
        return False
    remedy = "choose another --out, or pass --force to replace them"
    try:
        summary = json.loads(outputs.summary.read_text())
        found = (summary["cell"], summary["seed"], summary["config_sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        raise UserError(f"output directory {str(directory)!r} holds training outputs ({', '.join(present)}) without a "
                        f"readable train.json; {remedy}") from None
    if found != (cell.label, seed, config.sha256()):
        raise UserError(f"output directory {str(directory)!r} holds the finished training of cell {found[0]}, seed "
                        f"{found[1]}, settings {str(found[2])[:12]}, not of {cell.label} seed {seed} settings "
                        f"{config.sha256()[:12]}; {remedy}")
    missing = [path.name for path in outputs.paths() if not path.exists()]
    if missing:
        raise UserError(f"output directory {str(directory)!r} holds an incomplete training (no {', '.join(missing)}); "
                        "pass --force to train it again")
    return True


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
) -> dict:
    """Train (or resume from `checkpoint`) one cell and write its four outputs.

    The checkpoint is written after every epoch and deleted once the outputs are complete;
    `tensorboard`, when given, is the directory of the run's TensorBoard events.
    """
    log = log or sys.stderr  # looked up now: the caller may have redirected sys.stderr
    trainer = Trainer(cell, config, seed, threads)
    if checkpoint is not None and checkpoint.exists() and not _resume(trainer, checkpoint, log):
        trainer = Trainer(cell, config, seed, threads)
    trainer.run(checkpoint, log, tensorboard)
    summary = trainer.write_outputs(outputs)
    if checkpoint is not None:
        checkpoint.unlink(missing_ok=True)
        progress_path(checkpoint).unlink(missing_ok=True)
    return summary
