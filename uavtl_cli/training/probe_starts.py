"""Training starts where the agent's own greedy flights fail (``probe_start_share``).

Why: in highrise the learner falls short of what its objective, solved exactly, gives, at the
places its greedy policy flies to but its training seldom visits, where the optimal move was
mostly never tried (docs/training.md, "A position-only policy reaches the oracle"). A bonus on
the next move did not take it there. So at every periodic evaluation the agent also flies
greedily from fresh uniform starts (probes), and the points its unsuccessful probes pass through
become the pool from which a share of the next training episodes start. It uses the agent's own
flights and the simulator's start rule (spec 6), never a map.
"""

from __future__ import annotations

import numpy as np
import torch

from uavtl_cli.evaluation.rollout import rollout
from uavtl_cli.policies.base import Policy
from uavtl_cli.seeding import rng_for
from uavtl_cli.sim.world import World, allowed_starts, sample_starts


def failed_flight_points(
    world: World, trajectory: list[np.ndarray], success: np.ndarray
) -> np.ndarray:
    """(m, 2) distinct points of the flights that did not succeed, each one allowed as a start.

    ``trajectory`` is ``rollout``'s: the (n, 2) positions after the reset and after every step
    (a finished UAV stays where it ended, so its repeats collapse)."""
    path = np.stack(trajectory)[:, ~success]  # (T + 1, failed flights, 2)
    points = np.unique(path.reshape(-1, 2), axis=0)
    return points[allowed_starts(world, points)]


class ProbeStarts:
    """The pool of failed-probe points, refreshed from greedy flights, and its state."""

    def __init__(self, world: World, n_probes: int, seed: int):
        self.world, self.n_probes = world, n_probes
        self.rng = rng_for(seed, "train.probe")
        self.pool = np.empty((0, 2))

    def refresh(self, policy: Policy, eval_seed: int) -> float:
        """Fly ``policy`` greedily from new uniform starts; the failed flights' points become
        the pool. Returns the probes' success rate."""
        starts = sample_starts(self.world, self.n_probes, self.rng)
        trajectory: list[np.ndarray] = []
        eps = rollout(policy, self.world, starts, eval_seed, trajectory=trajectory)
        self.pool = failed_flight_points(self.world, trajectory, eps.success)
        return float(eps.success.mean())

    def draw(self, rng: np.random.Generator) -> np.ndarray | None:
        """(1, 2): a point of the pool, uniformly; None while the pool is empty."""
        if not len(self.pool):
            return None
        return self.pool[rng.integers(len(self.pool))][None, :].copy()

    def state(self) -> dict:
        return {"rng": self.rng.bit_generator.state, "pool": torch.from_numpy(self.pool.copy())}

    def load_state(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.pool = state["pool"].numpy().astype(np.float64).reshape(-1, 2)


__all__ = ["ProbeStarts", "failed_flight_points"]
