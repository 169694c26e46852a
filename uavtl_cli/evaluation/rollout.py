"""Fixed evaluation starts and batched greedy rollouts of any policy (docs/model.md, section 11)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavtl_cli.policies.base import Policy
from uavtl_cli.seeding import rng_for
from uavtl_cli.sim.core import UAVBatch
from uavtl_cli.sim.world import World, sample_starts


def evaluation_starts(world: World, episodes: int, seed: int) -> np.ndarray:
    """The standard starts: a function of (seed, env, band, episodes) only, so every policy and
    every run is evaluated from the same points."""
    return sample_starts(world, episodes, rng_for(seed, f"eval.starts.{world.env}.{world.band}"))


@dataclass
class Episodes:
    """Per-episode outcomes of one policy on a set of starts."""

    success: np.ndarray  # bool
    reached_goal: np.ndarray  # bool
    steps: np.ndarray  # int
    failures: np.ndarray  # int
    violation: np.ndarray  # bool: failures > d_th
    timeout: np.ndarray  # bool: truncated without reaching the goal
    returns: np.ndarray  # float: sum of rewards


def rollout(
    policy: Policy,
    world: World,
    starts: np.ndarray,
    seed: int = 0,
    trajectory: list[np.ndarray] | None = None,
) -> Episodes:
    """Run one episode per start, all in parallel, until every UAV is done. With
    ``trajectory`` (a list), the (n, 2) positions after reset and after every step are appended."""
    batch = UAVBatch(world, len(starts))
    obs = batch.reset(starts)
    if trajectory is not None:
        trajectory.append(batch.positions())
    policy.reset(world, starts, rng_for(seed, f"eval.policy.{policy.name}"))
    returns = np.zeros(len(starts))
    truncated = np.zeros(len(starts), dtype=bool)
    while not batch.done.all():
        out = batch.step(policy.act(obs, batch))
        returns += out.reward
        truncated |= out.truncated
        obs = out.observation
        if trajectory is not None:
            trajectory.append(batch.positions())
    return Episodes(
        success=batch.success.copy(),
        reached_goal=batch.reached_goal.copy(),
        steps=batch.steps.copy(),
        failures=batch.failures.copy(),
        violation=batch.failures > world.failure_budget,
        timeout=truncated & ~batch.reached_goal,
        returns=returns,
    )
