"""The policy interface shared by yardsticks and trained agents."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class Policy(ABC):
    """Maps a batch of observations to actions.

    ``reset`` is called once per batch of episodes with their starts (only the oracle may use the
    starts and the world's maps; learning agents see observations only). ``act`` gets the (n, 2)
    float32 observations of every UAV in the batch and returns (n,) int actions; entries for
    UAVs that are already done are ignored.
    """

    name: str = "policy"
    run: str | None = None  # the run folder name for trained agents, None for yardsticks
    uses_map: bool = False

    def reset(self, world, starts: np.ndarray, rng: np.random.Generator) -> None:  # noqa: B027
        """Prepare for a batch of episodes (default: nothing to do)."""

    @abstractmethod
    def act(self, obs: np.ndarray, batch) -> np.ndarray:
        """Actions for the batch."""
