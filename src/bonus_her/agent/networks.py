"""Actor and critic MLPs of baselines her/actor_critic.py: ReLU hidden layers, Xavier init."""

from __future__ import annotations

import torch
from torch import nn


def mlp(n_inputs: int, n_outputs: int, hidden_layers: int, hidden_units: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    width = n_inputs
    for _ in range(hidden_layers):
        layers += [nn.Linear(width, hidden_units), nn.ReLU()]
        width = hidden_units
    layers.append(nn.Linear(width, n_outputs))
    return nn.Sequential(*layers)


def xavier_init_(module: nn.Module, generator: torch.Generator) -> None:
    """Glorot-uniform weights and zero biases, as tf.contrib.layers.xavier_initializer."""
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            bound = (6.0 / (layer.in_features + layer.out_features)) ** 0.5
            with torch.no_grad():
                layer.weight.uniform_(-bound, bound, generator=generator)
                layer.bias.zero_()


class Actor(nn.Module):
    """pi(o, g) = max_u * tanh(mlp([norm(o), norm(g)]))."""

    def __init__(self, n_inputs: int, n_actions: int, hidden_layers: int, hidden_units: int, max_u: float):
        super().__init__()
        self.body = mlp(n_inputs, n_actions, hidden_layers, hidden_units)
        self.max_u = max_u

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        return self.max_u * torch.tanh(self.body(inputs))


class Critic(nn.Module):
    """Q(o, g, u) = mlp([norm(o), norm(g), u / max_u])."""

    def __init__(self, n_inputs: int, n_actions: int, hidden_layers: int, hidden_units: int, max_u: float):
        super().__init__()
        self.body = mlp(n_inputs + n_actions, 1, hidden_layers, hidden_units)
        self.max_u = max_u

    def forward(self, inputs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return self.body(torch.cat([inputs, actions / self.max_u], dim=-1))
