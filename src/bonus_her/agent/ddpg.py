"""DDPG with baselines' losses, target clipping and summed worker gradients.

Baselines runs one DDPG replica per MPI worker; each computes its gradients on its own
batch and MpiAdam applies their sum (scale_grad_by_procs=False). Here the workers'
batches are stacked into one tensor and each loss is the sum over workers of the
per-worker mean, which gives the same summed gradient in one pass.
"""

from __future__ import annotations

import copy
from contextlib import nullcontext

import numpy as np
import torch
from torch.func import functional_call
from torch.nn import functional

from bonus_her.agent.device import resolve_device
from bonus_her.agent.episodes import Transitions
from bonus_her.agent.networks import Actor, Critic, xavier_init_
from bonus_her.agent.normalizer import Normalizer
from bonus_her.study.config import TrainConfig


def clipped_target(reward: torch.Tensor, next_q: torch.Tensor, gamma: float, clip_return: bool,
                   clip_pos_returns: bool) -> torch.Tensor:
    """y = r + gamma * Q'(o', g, pi'(o', g)), clipped as baselines' two switches say: below at
    -1/(1-gamma) with clip_return, above at 0 with clip_pos_returns."""
    target = reward + gamma * next_q
    lowest = -1.0 / (1.0 - gamma) if clip_return else None
    highest = 0.0 if clip_pos_returns else None
    if lowest is None and highest is None:
        return target
    return torch.clamp(target, lowest, highest)


def actor_loss(q_of_pi: torch.Tensor, pi: torch.Tensor, max_u: float, action_l2: float) -> torch.Tensor:
    """-mean(Q(o, g, pi)) + action_l2 * mean((pi / max_u)^2), per worker's batch."""
    return -q_of_pi.mean() + action_l2 * torch.square(pi / max_u).mean()


class Policy:
    """The deterministic policy alone, on the CPU: the normalisers and the actor, which is all
    that testing a trained model needs. DDPG adds the critic, the targets and the optimisers;
    building an optimiser costs a second or more (torch imports its compiler on the first),
    several times an evaluation's own start-up."""

    def __init__(self, config: TrainConfig, obs_dim: int, goal_dim: int, action_dim: int):
        self.config = config
        self.device = torch.device("cpu")
        self.obs_normalizer = Normalizer(obs_dim, config.norm_eps, config.norm_clip)
        self.goal_normalizer = Normalizer(goal_dim, config.norm_eps, config.norm_clip)
        self.actor = Actor(obs_dim + goal_dim, action_dim, config.hidden_layers, config.hidden_units, config.max_u)
        self.rollout_actor = self.actor

    def normalized_obs(self, obs: np.ndarray) -> np.ndarray:
        clip = self.config.clip_obs
        return self.obs_normalizer.normalize(np.clip(obs, -clip, clip))

    def normalized_goal(self, goal: np.ndarray) -> np.ndarray:
        clip = self.config.clip_obs
        return self.goal_normalizer.normalize(np.clip(goal, -clip, clip))

    def normalized_inputs(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The networks' input [norm(clip(o)), norm(clip(g))] as float32."""
        return np.concatenate([self.normalized_obs(obs), self.normalized_goal(goal)], axis=-1).astype(np.float32)

    def load_saved(self, model) -> None:
        """A saved model's actor and normalisers (load_state_dict's errors if they do not fit).
        `model` is a files.model.SavedModel, unannotated: the agent layer imports nothing of
        the files layer above it."""
        self.actor.load_state_dict(model.actor)
        self.obs_normalizer.load_state_dict(model.obs_normalizer)
        self.goal_normalizer.load_state_dict(model.goal_normalizer)

    def act(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The deterministic policy's actions for a batch of (o, g)."""
        # A context manager, not a decorator: mutmut skips decorated functions.
        with torch.inference_mode():
            inputs = torch.from_numpy(self.normalized_inputs(obs, goal))
            return self.rollout_actor(inputs).numpy()


class DDPG(Policy):
    def __init__(self, config: TrainConfig, obs_dim: int, goal_dim: int, action_dim: int, generator: torch.Generator):
        super().__init__(config, obs_dim, goal_dim, action_dim)
        self.device = torch.device(resolve_device(config.device))
        self.critic = Critic(obs_dim + goal_dim, action_dim, config.hidden_layers, config.hidden_units, config.max_u)
        xavier_init_(self.actor, generator)
        xavier_init_(self.critic, generator)
        self.actor.to(self.device)
        self.critic.to(self.device)
        self.target_actor = copy.deepcopy(self.actor)
        self.target_critic = copy.deepcopy(self.critic)
        # The fused kernel runs the whole Adam step in one pass per parameter (same maths).
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr, fused=True)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr, fused=True)
        # Rollouts run on the CPU; when training on a GPU they use this copy, refreshed per cycle.
        self.rollout_actor = self.actor if self.device.type == "cpu" else copy.deepcopy(self.actor).cpu()

    def load_saved(self, model) -> None:
        """Also the saved critic; the target networks start as the critic and actor (a model
        keeps no trailing copies)."""
        super().load_saved(model)
        self.critic.load_state_dict(model.critic)
        self.target_actor.load_state_dict(model.actor)
        self.target_critic.load_state_dict(model.critic)
        self.sync_rollout_actor()

    def update_normalizers(self, transitions: Transitions) -> None:
        clip = self.config.clip_obs
        self.obs_normalizer.update(np.clip(transitions.obs, -clip, clip))
        self.goal_normalizer.update(np.clip(transitions.goal, -clip, clip))

    def explore(self, actions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Gaussian noise, clipping, then a uniform random action with probability random_eps."""
        max_u = self.config.max_u
        noisy = np.clip(actions + self.config.noise_eps * max_u * rng.standard_normal(actions.shape), -max_u, max_u)
        random_actions = rng.uniform(-max_u, max_u, actions.shape)
        replace = rng.binomial(1, self.config.random_eps, (actions.shape[0], 1))
        return (noisy + replace * (random_actions - noisy)).astype(np.float32)

    def _batch(self, worker_batches: list[Transitions]) -> dict[str, torch.Tensor]:
        def stacked(name: str) -> np.ndarray:
            return np.concatenate([getattr(batch, name) for batch in worker_batches])

        goal = self.normalized_goal(stacked("goal"))
        tensors = {
            "inputs": np.concatenate([self.normalized_obs(stacked("obs")), goal], axis=-1).astype(np.float32),
            "next_inputs": np.concatenate([self.normalized_obs(stacked("next_obs")), goal], axis=-1).astype(np.float32),
            "action": stacked("action").astype(np.float32),
            "reward": stacked("reward").astype(np.float32)[:, None],
        }
        return {name: torch.from_numpy(value).to(self.device) for name, value in tensors.items()}

    def update(self, worker_batches: list[Transitions]) -> torch.Tensor:
        """One gradient step of actor and critic on every worker's batch.

        Returns the critic loss, the actor loss (each the mean of the workers' losses) and the
        mean Q of the stacked batch, as one detached tensor of shape (3,) on the agent's
        device, for the run's monitoring; nothing of it feeds back into training.
        """
        batch = self._batch(worker_batches)
        n_workers = len(worker_batches)
        autocast = (
            torch.autocast(self.device.type, dtype=torch.bfloat16)
            if self.config.precision == "bf16"
            else nullcontext()
        )
        # Both gradients at the same parameters, as baselines computes them in one session run.
        # The actor's loss sees the critic through detached weights, so one backward pass
        # gives the critic its loss's gradient only and skips the critic weight gradients
        # of the actor's path.
        frozen_critic = {name: value.detach() for name, value in self.critic.named_parameters()}
        with autocast:
            with torch.no_grad():
                next_q = self.target_critic(batch["next_inputs"], self.target_actor(batch["next_inputs"]))
                config = self.config
                target = clipped_target(config.reward_scale * batch["reward"], next_q.float(), config.gamma,
                                        config.clip_return, config.clip_pos_returns)
            q = self.critic(batch["inputs"], batch["action"])
            critic_loss = n_workers * functional.mse_loss(q.float(), target)
            pi = self.actor(batch["inputs"])
            q_of_pi = functional_call(self.critic, frozen_critic, (batch["inputs"], pi))
            actor_objective = n_workers * actor_loss(q_of_pi.float(), pi.float(), self.config.max_u, self.config.action_l2)
        self.critic_optimizer.zero_grad(set_to_none=True)
        self.actor_optimizer.zero_grad(set_to_none=True)
        (critic_loss + actor_objective).backward()
        self.critic_optimizer.step()
        self.actor_optimizer.step()
        return torch.stack([critic_loss / n_workers, actor_objective / n_workers, q.float().mean()]).detach()

    def update_targets(self) -> None:
        polyak = self.config.polyak
        with torch.no_grad():
            for main, target in ((self.actor, self.target_actor), (self.critic, self.target_critic)):
                for p, tp in zip(main.parameters(), target.parameters()):
                    tp.mul_(polyak).add_(p, alpha=1.0 - polyak)

    def sync_rollout_actor(self) -> None:
        if self.rollout_actor is not self.actor:
            self.rollout_actor.load_state_dict({k: v.cpu() for k, v in self.actor.state_dict().items()})

    def state_dict(self) -> dict:
        """Tensors and plain data. Of each optimiser only its moments and step count are kept:
        its settings come from the config, never from a file."""
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "target_actor": self.target_actor.state_dict(),
            "target_critic": self.target_critic.state_dict(),
            "actor_optimizer": _optimizer_moments(self.actor_optimizer),
            "critic_optimizer": _optimizer_moments(self.critic_optimizer),
            "obs_normalizer": self.obs_normalizer.state_dict(),
            "goal_normalizer": self.goal_normalizer.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore a state_dict; ValueError if any weight is not finite (a NaN resumed would
        train on to a NaN model without a word)."""
        for name in ("actor", "critic", "target_actor", "target_critic"):
            if not all(bool(torch.isfinite(value).all()) for value in state[name].values()):
                raise ValueError(f"the {name} weights are not finite")
            getattr(self, name).load_state_dict(state[name])
        for name in ("actor_optimizer", "critic_optimizer"):
            _load_optimizer_moments(getattr(self, name), state[name])
        self.obs_normalizer.load_state_dict(state["obs_normalizer"])
        self.goal_normalizer.load_state_dict(state["goal_normalizer"])
        self.sync_rollout_actor()


def _optimizer_moments(optimizer: torch.optim.Optimizer) -> dict:
    """Per parameter (by its index, as a string key): Adam's step and moment tensors."""
    return {str(index): dict(values) for index, values in optimizer.state_dict()["state"].items()}


def _load_optimizer_moments(optimizer: torch.optim.Optimizer, moments: dict) -> None:
    current = optimizer.state_dict()
    expected = {str(index) for group in current["param_groups"] for index in group["params"]}
    if set(moments) - expected:
        raise ValueError(f"optimizer moments for unknown parameters {sorted(set(moments) - expected)}")
    optimizer.load_state_dict({"state": {int(index): values for index, values in moments.items()},
                               "param_groups": current["param_groups"]})

