"""The Dueling DDQN update as the paper's appendix B writes it (Wang et al. 2016, van Hasselt
et al. 2016), in plain functions on a minibatch's tensors; ``dueling.py`` runs the networks and
calls them in order. ``keep`` is alpha^k (1 - done) of each row: the discount of its
bootstrap, 0 where the flight ended at the goal."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def double_q_target(
    reward: torch.Tensor, keep: torch.Tensor, q_next: torch.Tensor, q_next_target: torch.Tensor
) -> torch.Tensor:
    """y = r_{n:n+N1} + alpha^k Q^-(s', argmax_a Q(s', a)): the online network chooses the
    bootstrap action, the target network values it (double Q-learning)."""
    best = q_next.argmax(dim=1, keepdim=True)
    return reward + keep * q_next_target.gather(1, best)[:, 0]


def td_loss(q: torch.Tensor, target: torch.Tensor, weight: torch.Tensor, kind: str) -> torch.Tensor:
    """mean_i w_i l(Q(s_i, a_i) - y_i), l the Huber loss or the square (``dueling.loss``), w the
    importance weights of the prioritised replay."""
    if kind == "huber":
        per_sample = F.smooth_l1_loss(q, target, reduction="none")
    else:
        per_sample = (q - target) ** 2
    return (weight * per_sample).mean()


def priorities(q: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """|y - Q(s, a)| per row: the replay's new TD errors (windowed into the priority there)."""
    return (target - q).abs().detach()
