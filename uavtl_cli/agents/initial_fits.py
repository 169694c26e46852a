"""The robust agent's starting point: networks fitted to what the geometry alone says.

Why: the paper starts pi_hat distance-seeking (appendix A), so the first episodes head for the
goal instead of wandering. The fit is supervised on uniformly drawn positions, made before any
episode, with the agent's own random generator (so a run's seed fixes it).
"""

from __future__ import annotations

import numpy as np
import torch


def distance_seeking_probs(world, pos_m: np.ndarray, temperature_m: float) -> np.ndarray:
    """pi(a|q) ~ exp(-(|q'_a - q_F| - min_a |q'_a - q_F|) / T) for the moves' targets q'."""
    nxt = pos_m[:, None, :] + world.step_m * world.moves[None, :, :]
    dist = np.hypot(nxt[..., 0] - world.goal_m[0], nxt[..., 1] - world.goal_m[1])
    logits = -(dist - dist.min(axis=1, keepdims=True)) / temperature_m
    p = np.exp(logits)
    return p / p.sum(axis=1, keepdims=True)


def fit_distance_seeking(agent, steps: int, temperature_m: float, batch: int = 256) -> None:
    """Fit ``agent.policy`` to ``distance_seeking_probs`` by cross-entropy."""
    opt = torch.optim.Adam(agent.policy.parameters(), lr=1e-3)
    area = agent.world.area_m
    for _ in range(steps):
        pos = agent.rng.uniform(0.0, area, (batch, 2))
        target = agent.tensor(distance_seeking_probs(agent.world, pos, temperature_m))
        logp = torch.log_softmax(agent.policy(agent.tensor(pos / area)), dim=1)
        loss = -(target * logp).sum(dim=1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
