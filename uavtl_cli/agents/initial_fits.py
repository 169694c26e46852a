"""The robust agent's starting point: networks fitted to what the geometry alone says.

Why: the paper starts pi_hat from the inverse distance to the goal (appendix A), so the first
episodes head for the goal instead of wandering. Two targets (``robust.init``):

- ``distance`` (the default): pi(a|q) ~ exp(-|q'_a - q_F| / T), distance-seeking at a
  temperature T in metres;
- ``paper``: pi(a|q) ~ 1 / |q'_a - q_F|, the paper's inverse distance as printed, normalised over
  the actions; the four end points q'_a differ in distance by at most two moves, so this start is
  nearly uniform far from the goal.

The fit is supervised on uniformly drawn positions, made before any episode, with the agent's
own random generator (so a run's seed fixes it).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

# The inverse distance of an end point that falls on the goal itself: 1 / (1 mm).
MIN_GOAL_DISTANCE_M = 1e-3


def next_goal_distances(world, pos_m: np.ndarray) -> np.ndarray:
    """|q'_a - q_F| per position (rows) and move (columns), q'_a the move's end point."""
    nxt = pos_m[:, None, :] + world.step_m * world.moves[None, :, :]
    return np.hypot(nxt[..., 0] - world.goal_m[0], nxt[..., 1] - world.goal_m[1])


def distance_seeking_probs(world, pos_m: np.ndarray, temperature_m: float) -> np.ndarray:
    """pi(a|q) ~ exp(-(|q'_a - q_F| - min_a |q'_a - q_F|) / T) for the moves' targets q'."""
    dist = next_goal_distances(world, pos_m)
    logits = -(dist - dist.min(axis=1, keepdims=True)) / temperature_m
    p = np.exp(logits)
    return p / p.sum(axis=1, keepdims=True)


def inverse_distance_probs(world, pos_m: np.ndarray) -> np.ndarray:
    """pi(a|q) = (1 / |q'_a - q_F|) / sum_b (1 / |q'_b - q_F|): the paper's appendix A."""
    inv = 1.0 / np.maximum(next_goal_distances(world, pos_m), MIN_GOAL_DISTANCE_M)
    return inv / inv.sum(axis=1, keepdims=True)


def initial_probs(init: str, temperature_m: float) -> Callable[[object, np.ndarray], np.ndarray]:
    """The target of ``robust.init`` as a function of (world, positions in metres)."""
    if init == "distance":
        return lambda world, pos_m: distance_seeking_probs(world, pos_m, temperature_m)
    if init == "paper":
        return inverse_distance_probs
    raise ValueError(f"unknown robust.init {init!r} (distance or paper)")


def fit_policy(agent, probs, steps: int, batch: int = 256) -> None:
    """Fit ``agent.policy`` to ``probs(world, positions)`` by cross-entropy."""
    opt = torch.optim.Adam(agent.policy.parameters(), lr=1e-3)
    area = agent.world.area_m
    for _ in range(steps):
        pos = agent.rng.uniform(0.0, area, (batch, 2))
        target = agent.tensor(probs(agent.world, pos))
        logp = torch.log_softmax(agent.policy(agent.tensor(pos / area)), dim=1)
        loss = -(target * logp).sum(dim=1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()


def fit_initial_policy(agent, init: str, steps: int, temperature_m: float) -> None:
    """The policy's start of ``robust.init`` (``distance`` or ``paper``), fitted in ``steps``."""
    fit_policy(agent, initial_probs(init, temperature_m), steps)
