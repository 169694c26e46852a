"""Network building blocks shared by the agents (docs/model.md, section 9; paper appendices A-B)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn


class MLP(nn.Sequential):
    """Linear-ReLU-...-Linear with the layout (and state_dict keys) of ``nn.Sequential``, whose
    forward calls the functional ops directly: the networks are small, so the per-module call
    overhead of ``Sequential`` was a visible share of an update (same numbers)."""

    def __init__(self, *layers: nn.Module):
        super().__init__(*layers)
        # a plain tuple (not registered again): the same module objects, so deepcopy, .to() and
        # load_state_dict keep it in step
        self._linears = tuple(m for m in layers if isinstance(m, nn.Linear))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for layer in self._linears[:-1]:
            x = torch.relu(F.linear(x, layer.weight, layer.bias))
        last = self._linears[-1]
        return F.linear(x, last.weight, last.bias)


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int) -> MLP:
    """Fully connected ReLU layers ending in a linear layer."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), nn.ReLU()]
        last = width
    layers.append(nn.Linear(last, out_dim))
    return MLP(*layers)


class PositionEncoding(nn.Module):
    """Observations in [0, 1] -> [-1, 1] and, with ``octaves`` > 0, the fixed Fourier features
    sin(2^k pi x), cos(2^k pi x) for k < octaves (Tancik et al. 2020).

    Why: a ReLU MLP on two raw coordinates is biased towards smooth functions (spectral bias) and
    needs thousands of episodes to carve the sharp edges of the outage regions into Q; the
    features make those edges a few units away. They carry no map knowledge: a fixed function of
    the position only, with no parameters, so weight transfer is unchanged."""

    def __init__(self, obs_dim: int, octaves: int = 0):
        super().__init__()
        self.octaves = octaves
        freqs = torch.pi * 2.0 ** torch.arange(octaves, dtype=torch.float32)
        self.register_buffer("freqs", freqs, persistent=False)
        self.out_dim = obs_dim * (1 + 2 * octaves)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = 2.0 * obs - 1.0
        if self.octaves == 0:
            return x
        angles = (x[..., None] * self.freqs).flatten(-2)
        return torch.cat([x, torch.sin(angles), torch.cos(angles)], dim=-1)


class QNetwork(nn.Module):
    """Q(s, .) for every action: Q_C and Q_D of the robust agent (``robust.q_hidden`` -> A)."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int], octaves: int = 0):
        super().__init__()
        self.encode = PositionEncoding(obs_dim, octaves)
        self.net = mlp(self.encode.out_dim, hidden, n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(self.encode(obs))

    def head(self, features: torch.Tensor) -> torch.Tensor:
        """The network on already encoded observations (an update encodes its batch once)."""
        return self.net(features)


class DuelingQNetwork(nn.Module):
    """Q = V + A - mean_a A, the mean taken per sample over actions (not over the batch)."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int], octaves: int = 0):
        super().__init__()
        self.encode = PositionEncoding(obs_dim, octaves)
        self.trunk = mlp(self.encode.out_dim, hidden[:-1], hidden[-1])
        self.value = nn.Linear(hidden[-1], 1)
        self.advantage = nn.Linear(hidden[-1], n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.trunk(self.encode(obs)))
        adv = self.advantage(h)
        return self.value(h) + adv - adv.mean(dim=1, keepdim=True)


class PolicyNetwork(nn.Module):
    """pi(.|s) as logits (softmax outside): 512-256-128-128-64-64-32 -> A."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int], octaves: int = 0):
        super().__init__()
        self.encode = PositionEncoding(obs_dim, octaves)
        self.net = mlp(self.encode.out_dim, hidden, n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(self.encode(obs))

    def head(self, features: torch.Tensor) -> torch.Tensor:
        """Logits from already encoded observations (an update encodes its batch once)."""
        return self.net(features)

    def probs(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.forward(obs), dim=-1)

    def head_probs(self, features: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.head(features), dim=-1)

    def head_log_probs(self, features: torch.Tensor) -> torch.Tensor:
        return torch.log_softmax(self.head(features), dim=-1)


def distillation_loss(target: torch.Tensor, log_probs: torch.Tensor) -> torch.Tensor:
    """Cross-entropy of the policy's ``log_probs`` against the safe policy ``target``, i.e.
    KL(pi* || pi_hat) up to a constant: the paper's distillation (``eq:KLDivergence``) with the
    arguments swapped, since its KL(pi_hat || pi*) is infinite where pi* is zero. One definition
    for the robust agent's update and its policy process, which must compute it identically."""
    return -(target * log_probs).sum(1).mean()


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
