"""Batched stepping of many UAVs at once (docs/model.md, section 6): one Numba loop, O(1) map
lookups per UAV.

Positions are kept as the start plus an integer number of steps along each axis,
x = x0 + step * i, so a path is exactly a walk on the start's lattice (the oracle searches the
same lattice) and no rounding accumulates. A move that would leave the area or enter a no-fly
cell leaves the UAV where it is; the step is spent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from uavtl_cli.sim.world import World


@nb.njit(cache=True)
def _step_kernel(
    x0,
    y0,
    off,
    steps,
    failures,
    done,
    reached,
    actions,
    moves,
    step_m,
    area,
    cell,
    failure,
    no_fly,
    goal_x,
    goal_y,
    goal_w,
    max_steps,
    budget,
    move_penalty,
    failure_penalty,
    terminate_on_violation,
    reward,
    cost,
    constraint,
    terminated,
    truncated,
    obs,
):
    ny, nx = failure.shape
    for k in range(x0.shape[0]):
        if done[k]:
            reward[k] = 0.0
            cost[k] = 0.0
            constraint[k] = 0.0
            terminated[k] = False
            truncated[k] = False
            continue
        a = actions[k]
        i = off[k, 0] + moves[a, 0]
        j = off[k, 1] + moves[a, 1]
        x = x0[k] + step_m * i
        y = y0[k] + step_m * j
        if 0.0 <= x < area and 0.0 <= y < area:
            cx = min(int(x / cell), nx - 1)
            cy = min(int(y / cell), ny - 1)
            if no_fly[cy, cx] == 0:
                off[k, 0] = i
                off[k, 1] = j
        x = x0[k] + step_m * off[k, 0]
        y = y0[k] + step_m * off[k, 1]
        obs[k, 0] = x / area
        obs[k, 1] = y / area
        cx = min(int(x / cell), nx - 1)
        cy = min(int(y / cell), ny - 1)
        d = float(failure[cy, cx])
        steps[k] += 1
        failures[k] += failure[cy, cx]
        c = move_penalty + np.sqrt((x - goal_x) ** 2 + (y - goal_y) ** 2) / area
        cost[k] = c
        constraint[k] = d
        reward[k] = -(c + failure_penalty * d)
        term = abs(x - goal_x) <= goal_w and abs(y - goal_y) <= goal_w
        reached[k] = term
        if terminate_on_violation and failures[k] > budget:
            term = True
        trunc = (not term) and steps[k] >= max_steps
        terminated[k] = term
        truncated[k] = trunc
        done[k] = term or trunc


@dataclass
class StepResult:
    """Per-UAV outputs of one batched step (zeros and False for UAVs already done)."""

    reward: np.ndarray
    cost: np.ndarray
    constraint_cost: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    observation: np.ndarray  # (n, 2) float32, updated in place


def check_actions(actions: np.ndarray, n_actions: int) -> None:
    """Actions index the kernel's move table: one outside [0, n_actions) would read past it."""
    if actions.size and (actions.min() < 0 or actions.max() >= n_actions):
        raise ValueError(f"actions must be in 0..{n_actions - 1}, got {actions.tolist()}")


class UAVBatch:
    """``n`` UAVs flying in one world. ``reset(starts)`` then ``step(actions)`` until ``done``."""

    def __init__(self, world: World, n: int):
        self.world = world
        self.n = n
        self.start = np.zeros((n, 2))
        self.offset = np.zeros((n, 2), dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.failures = np.zeros(n, dtype=np.int64)
        self.done = np.ones(n, dtype=np.bool_)
        self.reached_goal = np.zeros(n, dtype=np.bool_)
        self._out = StepResult(
            np.zeros(n),
            np.zeros(n),
            np.zeros(n),
            np.zeros(n, dtype=np.bool_),
            np.zeros(n, dtype=np.bool_),
            np.zeros((n, 2), dtype=np.float32),
        )
        w = world
        self._const = (
            w.moves,
            w.step_m,
            w.area_m,
            w.cell_size_m,
            w.failure,
            w.no_fly,
            w.goal_m[0],
            w.goal_m[1],
            w.goal_half_width_m,
            w.max_steps,
            w.failure_budget,
            w.move_penalty,
            w.failure_penalty,
            w.terminate_on_violation,
        )

    def reset(self, starts: np.ndarray) -> np.ndarray:
        """Start every UAV at ``starts`` (n, 2) [m]; returns the observations. A start outside
        the area, or not a number, is a ValueError: the kernels index the maps by position."""
        starts = np.asarray(starts, dtype=np.float64)
        area = self.world.area_m
        if not (np.isfinite(starts).all() and (starts >= 0.0).all() and (starts <= area).all()):
            raise ValueError(f"starts must lie inside the {area:g} m area, got {starts.tolist()}")
        self.start[:] = starts
        self.offset[:] = 0
        self.steps[:] = 0
        self.failures[:] = 0
        self.done[:] = False
        self.reached_goal[:] = False
        self._out.observation[:] = self.observations()
        return self._out.observation.copy()

    def positions(self) -> np.ndarray:
        """(n, 2) positions [m]."""
        return self.start + self.world.step_m * self.offset

    def observations(self) -> np.ndarray:
        """(n, 2) float32 normalised positions (x / L, y / L): all an agent sees."""
        return (self.positions() / self.world.area_m).astype(np.float32)

    def step(self, actions: np.ndarray) -> StepResult:
        """Advance every UAV that is not done by one action (ignored for the others)."""
        actions = np.asarray(actions, dtype=np.int64)
        check_actions(actions, self.world.n_actions)
        o = self._out
        _step_kernel(
            self.start[:, 0],
            self.start[:, 1],
            self.offset,
            self.steps,
            self.failures,
            self.done,
            self.reached_goal,
            actions,
            *self._const,
            o.reward,
            o.cost,
            o.constraint_cost,
            o.terminated,
            o.truncated,
            o.observation,
        )
        return o

    @property
    def success(self) -> np.ndarray:
        """Reached the goal within N_max with failures <= d_th."""
        return self.reached_goal & (self.failures <= self.world.failure_budget)
