"""Network building blocks shared by the agents (spec 9, paper appendices A-B)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int) -> nn.Sequential:
    """Fully connected ReLU layers ending in a linear layer."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), nn.ReLU()]
        last = width
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


def _centre(obs: torch.Tensor) -> torch.Tensor:
    """Observations in [0, 1] -> [-1, 1], a better-conditioned input for ReLU layers."""
    return 2.0 * obs - 1.0


class QNetwork(nn.Module):
    """Q(s, .) for every action: Q_C and Q_D of the robust agent (64-64-32 -> A)."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int]):
        super().__init__()
        self.net = mlp(obs_dim, hidden, n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(_centre(obs))


class DuelingQNetwork(nn.Module):
    """Q = V + A - mean_a A, the mean taken per sample over actions (not over the batch)."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int]):
        super().__init__()
        self.trunk = mlp(obs_dim, hidden[:-1], hidden[-1])
        self.value = nn.Linear(hidden[-1], 1)
        self.advantage = nn.Linear(hidden[-1], n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.trunk(_centre(obs)))
        adv = self.advantage(h)
        return self.value(h) + adv - adv.mean(dim=1, keepdim=True)


class PolicyNetwork(nn.Module):
    """pi(.|s) as logits (softmax outside): 512-256-128-128-64-64-32 -> A."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int]):
        super().__init__()
        self.net = mlp(obs_dim, hidden, n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(_centre(obs))

    def probs(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.forward(obs), dim=-1)


def linear_schedule(start: float, end: float, fraction: float, progress: float) -> float:
    """``start`` -> ``end`` linearly over the first ``fraction`` of training, then ``end``."""
    if fraction <= 0:
        return end
    t = min(max(progress / fraction, 0.0), 1.0)
    return start + t * (end - start)


def perturbed_copy(net: nn.Module, std: float, generator: torch.Generator) -> nn.Module:
    """A copy of ``net`` with N(0, std^2) added to every weight (parameter-space noise)."""
    import copy

    noisy = copy.deepcopy(net)
    with torch.no_grad():
        for p in noisy.parameters():
            p.add_(torch.randn(p.shape, generator=generator, dtype=p.dtype) * std)
    return noisy
