"""DDPG.update + update_targets against an obvious, slow, two-pass baselines-style update.

The reference below is written from baselines' her/ddpg.py, not from bonus_her.agent.ddpg: every
worker computes, on its own batch, the critic's gradient of its MSE to the clipped target
and, separately, the actor's gradient of -mean Q(o, g, pi) + action_l2 * mean((pi/max_u)^2)
with the critic held fixed; the workers' gradients are summed (MpiAdam,
scale_grad_by_procs=False) and applied by Adam; after the cycle's batches both target
networks move by polyak averaging. The settings are chosen so that every part matters:
observation and goal clipping, normaliser clipping, max_u != 1, rewards that push the
target past both clip bounds, unequal worker batches' contents.
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from bonus_her.agent.ddpg import DDPG
from bonus_her.agent.episodes import Transitions
from bonus_her.study.config import TrainConfig

OBS, GOAL, ACTION = 5, 3, 2
CONFIG = TrainConfig(
    hidden_layers=2, hidden_units=12, horizon=10, max_u=2.0, action_l2=0.5, polyak=0.9,
    actor_lr=0.003, critic_lr=0.002, clip_obs=3.0, norm_clip=1.5, norm_eps=0.01,
)


def worker_batch(rng: np.random.Generator, n: int, reward_scale: float) -> Transitions:
    return Transitions(
        obs=(rng.standard_normal((n, OBS)) * 4).astype(np.float32),
        next_obs=(rng.standard_normal((n, OBS)) * 4).astype(np.float32),
        goal=(rng.standard_normal((n, GOAL)) * 4).astype(np.float32),
        action=rng.uniform(-CONFIG.max_u, CONFIG.max_u, (n, ACTION)).astype(np.float32),
        # Rewards from -100 to +5: targets fall below -1/(1-gamma) = -10 and above 0.
        reward=(rng.choice([-100.0, -1.0, 0.0, 5.0], n) * reward_scale).astype(np.float32),
        relabelled=np.zeros(n, bool),
        original_reward=np.zeros(n, np.float32),
        episode=np.zeros(n, np.int64),
        t=np.zeros(n, np.int64),
    )


class ReferenceDDPG:
    """Parameters as plain tensors, forward passes written out, one worker at a time."""

    def __init__(self, agent: DDPG) -> None:
        def params(module):
            return [p.detach().clone().double() for p in module.parameters()]

        self.actor, self.critic = params(agent.actor), params(agent.critic)
        self.target_actor, self.target_critic = params(agent.target_actor), params(agent.target_critic)
        self.adam = {"actor": self._adam_state(self.actor), "critic": self._adam_state(self.critic)}
        self.obs_stats = (agent.obs_normalizer.mean.copy(), agent.obs_normalizer.std.copy())
        self.goal_stats = (agent.goal_normalizer.mean.copy(), agent.goal_normalizer.std.copy())

    @staticmethod
    def _adam_state(params):
        return {"step": 0, "m": [torch.zeros_like(p) for p in params], "v": [torch.zeros_like(p) for p in params]}

    @staticmethod
    def mlp(params, x):
        *hidden, last_weight, last_bias = params
        for weight, bias in zip(hidden[::2], hidden[1::2]):
            x = torch.relu(x @ weight.T + bias)
        return x @ last_weight.T + last_bias

    def pi(self, params, inputs):
        return CONFIG.max_u * torch.tanh(self.mlp(params, inputs))

    def q(self, params, inputs, actions):
        return self.mlp(params, torch.cat([inputs, actions / CONFIG.max_u], dim=1))

    def preprocess(self, values, stats):
        mean, std = stats
        clipped = np.clip(values.astype(np.float64), -CONFIG.clip_obs, CONFIG.clip_obs)
        return torch.from_numpy(np.clip((clipped - mean) / std, -CONFIG.norm_clip, CONFIG.norm_clip))

    def gradients(self, batch: Transitions):
        inputs = torch.cat([self.preprocess(batch.obs, self.obs_stats), self.preprocess(batch.goal, self.goal_stats)], 1)
        next_inputs = torch.cat(
            [self.preprocess(batch.next_obs, self.obs_stats), self.preprocess(batch.goal, self.goal_stats)], 1)
        actions = torch.from_numpy(batch.action.astype(np.float64))
        reward = torch.from_numpy(batch.reward.astype(np.float64))[:, None]
        gamma = 1 - 1 / CONFIG.horizon
        with torch.no_grad():
            next_q = self.q(self.target_critic, next_inputs, self.pi(self.target_actor, next_inputs))
            target = torch.clamp(reward + gamma * next_q, -1 / (1 - gamma), 0.0)
        critic = [p.clone().requires_grad_() for p in self.critic]
        critic_loss = torch.mean((target - self.q(critic, inputs, actions)) ** 2)
        critic_grads = torch.autograd.grad(critic_loss, critic)
        actor = [p.clone().requires_grad_() for p in self.actor]
        pi = self.pi(actor, inputs)
        actor_loss = -torch.mean(self.q(self.critic, inputs, pi)) + CONFIG.action_l2 * torch.mean((pi / CONFIG.max_u) ** 2)
        actor_grads = torch.autograd.grad(actor_loss, actor)
        return actor_grads, critic_grads

    def adam_step(self, name, params, grads, lr, beta1=0.9, beta2=0.999, eps=1e-8):
        state = self.adam[name]
        state["step"] += 1
        step = state["step"]
        for index, (param, grad) in enumerate(zip(params, grads)):
            state["m"][index] = beta1 * state["m"][index] + (1 - beta1) * grad
            state["v"][index] = beta2 * state["v"][index] + (1 - beta2) * grad**2
            m_hat = state["m"][index] / (1 - beta1**step)
            v_hat = state["v"][index] / (1 - beta2**step)
            params[index] = param - lr * m_hat / (torch.sqrt(v_hat) + eps)

    def update(self, worker_batches):
        per_worker = [self.gradients(batch) for batch in worker_batches]
        actor_sum = [sum(grads) for grads in zip(*(actor for actor, _ in per_worker))]
        critic_sum = [sum(grads) for grads in zip(*(critic for _, critic in per_worker))]
        self.adam_step("actor", self.actor, actor_sum, CONFIG.actor_lr)
        self.adam_step("critic", self.critic, critic_sum, CONFIG.critic_lr)

    def update_targets(self):
        self.target_actor = [CONFIG.polyak * t + (1 - CONFIG.polyak) * p for t, p in zip(self.target_actor, self.actor)]
        self.target_critic = [CONFIG.polyak * t + (1 - CONFIG.polyak) * p for t, p in zip(self.target_critic, self.critic)]


def assert_parameters_close(module: torch.nn.Module, reference: list[torch.Tensor], what: str) -> None:
    for index, (ours, theirs) in enumerate(zip(module.parameters(), reference)):
        torch.testing.assert_close(ours.detach().double(), theirs, rtol=2e-4, atol=2e-5, msg=f"{what} parameter {index}")


def trained_pair(seed: int = 0, cycles: int = 3, batches: int = 4):
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    agent = DDPG(CONFIG, OBS, GOAL, ACTION, torch.Generator().manual_seed(seed))
    # Non-trivial normaliser statistics, so that normalising and its clipping both matter.
    agent.obs_normalizer.update(np.clip(rng.normal(1.0, 1.5, (200, OBS)), -CONFIG.clip_obs, CONFIG.clip_obs))
    agent.goal_normalizer.update(np.clip(rng.normal(-0.5, 0.7, (200, GOAL)), -CONFIG.clip_obs, CONFIG.clip_obs))
    reference = ReferenceDDPG(agent)
    for _ in range(cycles):
        for _ in range(batches):
            worker_batches = [worker_batch(rng, 16, 1.0), worker_batch(rng, 16, 0.5), worker_batch(rng, 16, 2.0)]
            agent.update(copy.deepcopy(worker_batches))
            reference.update(worker_batches)
        agent.update_targets()
        reference.update_targets()
    return agent, reference


def test_update_matches_the_two_pass_reference():
    agent, reference = trained_pair()
    assert_parameters_close(agent.actor, reference.actor, "actor")
    assert_parameters_close(agent.critic, reference.critic, "critic")
    assert_parameters_close(agent.target_actor, reference.target_actor, "target actor")
    assert_parameters_close(agent.target_critic, reference.target_critic, "target critic")


def test_the_reference_is_sensitive_to_what_it_checks():
    """The comparison can fail: one step more of the reference is far outside the tolerance."""
    agent, reference = trained_pair(cycles=1, batches=2)
    rng = np.random.default_rng(99)
    reference.update([worker_batch(rng, 16, 1.0)])
    moved = max(float((ours.detach().double() - theirs).abs().max())
                for ours, theirs in zip(agent.critic.parameters(), reference.critic))
    assert moved > 1e-3
