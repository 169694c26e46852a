"""Map-blind yardsticks (docs/model.md, section 7): greedy towards the goal and uniformly random."""

from __future__ import annotations

import numpy as np

from uavtl_cli.policies.base import Policy
from uavtl_cli.sim.world import World


def greedy_actions(pos: np.ndarray, world: World) -> np.ndarray:
    """Move along the axis with the larger remaining distance to the goal centre (x on ties):
    actions 0 (+x), 1 (-x), 2 (+y), 3 (-y), shared by the 4- and 8-direction sets."""
    dx = world.goal_m[0] - pos[:, 0]
    dy = world.goal_m[1] - pos[:, 1]
    along_x = np.abs(dx) >= np.abs(dy)
    return np.where(along_x, np.where(dx >= 0, 0, 1), np.where(dy >= 0, 2, 3)).astype(np.int64)


class GreedyPolicy(Policy):
    """Flies straight at the goal, ignoring radio."""

    name = "greedy"

    def reset(self, world: World, starts: np.ndarray, rng: np.random.Generator) -> None:
        self.world = world

    def act(self, obs: np.ndarray, batch) -> np.ndarray:
        return greedy_actions(batch.positions(), self.world)


class RandomPolicy(Policy):
    """Uniform actions from the evaluation's random stream."""

    name = "random"

    def reset(self, world: World, starts: np.ndarray, rng: np.random.Generator) -> None:
        self.n_actions = world.n_actions
        self.rng = rng

    def act(self, obs: np.ndarray, batch) -> np.ndarray:
        return self.rng.integers(0, self.n_actions, size=obs.shape[0])
