"""What a trained critic says about the targets it was trained on: a probe of a finished run.

A run's model holds its actor, its critic and its normalisers (not the target networks,
which trail the critic by the Polyak average, nor the replay buffer). The probe rolls out
fresh training episodes with the model's exploring policy and its cell's bonus draws,
samples HER transitions from them as training does, and computes, with the critic standing
in for its target network, each transition's target y = r + gamma * Q(o', g, pi(o', g)),
clipped as training clips it. Per kind of transition (replayed with its original goal, or
relabelled) it reports how many targets sit at the lower clip (and how many unclipped ones
lie above the upper, 0), how far the critic is from its targets, and how strongly the
critic's value moves with the action at the policy's action, |dQ/du|: the only signal the
actor learns from.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from bonus_her.agent.ddpg import DDPG, clipped_target
from bonus_her.agent.episodes import Transitions
from bonus_her.agent.her import future_probability
from bonus_her.agent.replay import HerSampler
from bonus_her.agent.reward import draw_bonus
from bonus_her.files.model import SavedModel
from bonus_her.training.envs import PROBE_STREAM, episode_seed, make_env
from bonus_her.training.evaluate import load_trained
from bonus_her.training.rollout import run_episodes

# A target this close to -1/(1 - gamma) counts as sitting at the clip.
CLIP_TOLERANCE = 1e-3


def load_agent(model_path: Path) -> tuple[DDPG, SavedModel]:
    """The model's actor, critic and normalisers in a DDPG on the CPU (evaluate.load_trained)."""
    return load_trained(model_path,
                        lambda config, *dimensions: DDPG(config, *dimensions, torch.Generator().manual_seed(0)))


def probe_transitions(agent: DDPG, model: SavedModel, episodes: int, transitions: int,
                      seed: int) -> Transitions:
    """HER transitions, with their training rewards, from `episodes` fresh exploring episodes."""
    config, cell = agent.config, model.cell
    rng = np.random.default_rng([seed, PROBE_STREAM])
    envs = [make_env(config.env_id) for _ in range(episodes)]
    seeds = [episode_seed(seed, PROBE_STREAM, index) for index in range(episodes)]
    draws = draw_bonus(rng.random((episodes, config.horizon)), cell.probability)
    rollouts = run_episodes(envs, seeds, config.horizon,
                            lambda obs, goal: agent.explore(agent.act(obs, goal), rng), draws)
    sampler = HerSampler(envs[0].compute_reward, cell, future_probability(config.replay_k))
    return sampler.sample(rollouts, episodes, rng, transitions)


def critic_summary(q: np.ndarray, target: np.ndarray, unclipped: np.ndarray, action_gradient: np.ndarray,
                   reward: np.ndarray, relabelled: np.ndarray, floor: float) -> dict[str, dict[str, float]]:
    """Per kind of transition (original goal, relabelled): the share of targets at the lower
    clip `floor`, the share whose unclipped target lies below it, the share whose unclipped
    target lies above the upper clip, 0 (a positive bonus can lift it there), the mean reward,
    target and critic value, the mean |Q - y|, and the mean norm of dQ/du at the policy's
    action."""
    summary = {}
    for kind, chosen in (("original goal", ~relabelled), ("relabelled", relabelled)):
        if not chosen.any():
            continue
        summary[kind] = {
            "transitions": int(chosen.sum()),
            "at_clip": float(np.mean(target[chosen] <= floor + CLIP_TOLERANCE)),
            "cut_by_clip": float(np.mean(unclipped[chosen] < floor)),
            "above_zero": float(np.mean(unclipped[chosen] > 0.0)),
            "reward": float(np.mean(reward[chosen])),
            "target": float(np.mean(target[chosen])),
            "q": float(np.mean(q[chosen])),
            "critic_error": float(np.mean(np.abs(q[chosen] - target[chosen]))),
            "action_gradient": float(np.mean(action_gradient[chosen])),
        }
    return summary


def probe_model(model_path: Path, episodes: int = 100, transitions: int = 20_000, seed: int = 0) -> dict:
    """The critic's summary (critic_summary) on fresh transitions of a trained model's cell."""
    agent, model = load_agent(model_path)
    batch = probe_transitions(agent, model, episodes, transitions, seed)
    inputs = torch.from_numpy(agent.normalized_inputs(batch.obs, batch.goal))
    next_inputs = torch.from_numpy(agent.normalized_inputs(batch.next_obs, batch.goal))
    config = agent.config
    # The reward the critic learnt from: the training reward times reward_scale.
    scaled_reward = (config.reward_scale * batch.reward).astype(np.float32)
    reward = torch.from_numpy(scaled_reward)[:, None]
    gamma = config.gamma
    with torch.no_grad():
        next_q = agent.critic(next_inputs, agent.actor(next_inputs))
        unclipped = reward + gamma * next_q
        target = clipped_target(reward, next_q, gamma, config.clip_return, config.clip_pos_returns)
        q = agent.critic(inputs, torch.from_numpy(batch.action.astype(np.float32)))
    policy_action = agent.actor(inputs).detach().requires_grad_(True)
    agent.critic(inputs, policy_action).sum().backward()
    gradient = policy_action.grad.norm(dim=-1)
    return {
        "cell": model.cell.label, "seed": model.seed, "episodes": episodes,
        **critic_summary(q.squeeze(-1).numpy(), target.squeeze(-1).numpy(), unclipped.squeeze(-1).numpy(),
                         gradient.numpy(), scaled_reward, batch.relabelled, -1.0 / (1.0 - gamma)),
    }
