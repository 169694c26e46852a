"""The robust agent's starting point: networks fitted to what the geometry alone says.

Why: the paper starts pi_hat distance-seeking (appendix A), so the first episodes head for the
goal instead of wandering; Q_C can likewise start at the free-space cost-to-go
(``robust.q_prior_steps``), the part of the cost that the radio does not change. Both are
supervised fits on uniformly drawn positions, made before any episode, with the agent's own
random generator (so a run's seed fixes them).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def distance_seeking_probs(world, pos_m: np.ndarray, temperature_m: float) -> np.ndarray:
    """pi(a|q) ~ exp(-(|q'_a - q_F| - min_a |q'_a - q_F|) / T) for the moves' targets q'."""
    nxt = pos_m[:, None, :] + world.step_m * world.moves[None, :, :]
    dist = np.hypot(nxt[..., 0] - world.goal_m[0], nxt[..., 1] - world.goal_m[1])
    logits = -(dist - dist.min(axis=1, keepdims=True)) / temperature_m
    p = np.exp(logits)
    return p / p.sum(axis=1, keepdims=True)


def random_features(agent, pos_m: np.ndarray) -> np.ndarray:
    """Network inputs at ``pos_m`` for the initial fits: with ``observe_time`` a uniform
    clock, so the fit holds at every step (no draw otherwise: the same runs as before)."""
    obs = pos_m / agent.world.area_m
    if not agent.observe_time:
        return obs
    return agent.features(obs, agent.rng.integers(0, agent.world.max_steps, len(pos_m)))


def fit_distance_seeking(agent, steps: int, temperature_m: float, batch: int = 256) -> None:
    """Fit ``agent.policy`` to ``distance_seeking_probs`` by cross-entropy."""
    opt = torch.optim.Adam(agent.policy.parameters(), lr=1e-3)
    area = agent.world.area_m
    for _ in range(steps):
        pos = agent.rng.uniform(0.0, area, (batch, 2))
        target = agent.tensor(distance_seeking_probs(agent.world, pos, temperature_m))
        logp = torch.log_softmax(agent.policy(agent.tensor(random_features(agent, pos))), dim=1)
        loss = -(target * logp).sum(dim=1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()


def fit_cost_prior(agent, steps: int, batch: int = 256) -> None:
    """Fit ``agent.q_c`` to the free-space cost-to-go of ``agent.prior`` by squared error."""
    opt = torch.optim.Adam(agent.q_c.parameters(), lr=1e-3)
    area = agent.world.area_m
    for _ in range(steps):
        pos = agent.rng.uniform(0.0, area, (batch, 2))
        x = random_features(agent, pos)
        if agent.switches.timeout_cost > 0:
            target = agent.tensor(agent.prior.cost_at(x))
        else:  # as before the option existed (the same draws and targets)
            target = agent.tensor(agent.prior.cost(pos, agent.prior.steps_left(x)))
        loss = F.mse_loss(agent.q_c(agent.tensor(x)), target)
        opt.zero_grad()
        loss.backward()
        opt.step()
