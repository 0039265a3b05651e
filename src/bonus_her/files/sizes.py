"""How large the files of a training get, known before it runs: the train rule requests its
disk from this bound. Needs neither torch nor the simulator (the workflow parses with it)."""

from __future__ import annotations

from bonus_her.agent.replay import episode_bytes
from bonus_her.study.config import TrainConfig

# What a checkpoint holds beyond its arrays: a JSON header with the RNG states and totals
# (well under a MiB), and a learning-curve row and a timing per epoch (about 200 bytes).
_HEADER_BYTES = 2**20
_BYTES_PER_EPOCH = 1024


def header_bytes_bound(config: TrainConfig) -> int:
    return _HEADER_BYTES + _BYTES_PER_EPOCH * config.total_epochs


def mlp_parameters(n_inputs: int, n_outputs: int, hidden_layers: int, hidden_units: int) -> int:
    return (n_inputs + 1) * hidden_units + (hidden_layers - 1) * (hidden_units + 1) * hidden_units \
        + (hidden_units + 1) * n_outputs


def checkpoint_bytes_bound(config: TrainConfig, obs_dim: int, goal_dim: int, action_dim: int) -> int:
    """The largest checkpoint a training with these settings writes: every worker's replay
    buffer full, the actor and critic with their targets and Adam's two moments (float32),
    and the header. Sizes a job's disk request before anything runs."""
    buffers = config.n_workers * (config.buffer_size // config.horizon) * episode_bytes(
        config.horizon, obs_dim, goal_dim, action_dim)
    inputs = obs_dim + goal_dim
    weights = mlp_parameters(inputs, action_dim, config.hidden_layers, config.hidden_units) \
        + mlp_parameters(inputs + action_dim, 1, config.hidden_layers, config.hidden_units)
    return buffers + 4 * 4 * weights + header_bytes_bound(config)

