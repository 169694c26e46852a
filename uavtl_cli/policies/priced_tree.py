"""The priced tree: the best one-action-per-cell policy of the agents' priced objective.

The oracle plans every start on its own and counts the failures it has used, so its flights
may leave one cell in different directions. A trained agent's greedy policy sees its position
only: one action per place. This yardstick is the position-only counterpart of the oracle: value
iteration over the cells of the map for the discounted sum of the simulator's per-move cost c
plus lambda x failures (the dueling agent's reward with lambda = lambda_d, the robust agent's
Q_C with lambda = ``robust.failure_cost``), and the argmin action in every cell. What it
reaches on the standard starts is what a map-blind agent that learnt its own objective exactly
could reach (docs/experiments/position-only-ceiling.md). It reads the map,
so like the oracle it is a yardstick only, never seen by an agent.
"""

from __future__ import annotations

import numpy as np

from uavtl_cli.errors import BadInputError
from uavtl_cli.policies.base import Policy
from uavtl_cli.sim.world import World

DEFAULT_DISCOUNT = 0.99  # the agents' alpha (training key ``discount``)


def cell_centres(world: World) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of every cell centre, each (ny, nx) [m]."""
    ny, nx = world.failure.shape
    xc = (np.arange(nx) + 0.5) * world.cell_size_m
    yc = (np.arange(ny) + 0.5) * world.cell_size_m
    return np.meshgrid(xc, yc)


def cell_moves(world: World) -> np.ndarray:
    """(A, ny * nx) flat index of the cell each move leads to from each cell: the same cell where
    the move would leave the area or enter a no-fly cell (the simulator spends it in place)."""
    ny, nx = world.failure.shape
    iy, ix = np.mgrid[0:ny, 0:nx]
    out = np.empty((len(world.moves), ny, nx), dtype=np.int64)
    for a, (mx, my) in enumerate(world.moves):
        jx, jy = ix + mx, iy + my
        inside = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny)
        jx, jy = np.where(inside, jx, ix), np.where(inside, jy, iy)
        free = world.no_fly[jy, jx] == 0
        out[a] = np.where(free, jy * nx + jx, iy * nx + ix).reshape(ny, nx)
    return out.reshape(len(world.moves), -1)


def priced_q(
    world: World, failure_price: float, discount: float = DEFAULT_DISCOUNT, tol: float = 1e-10
) -> np.ndarray:
    """(A, ny * nx) exact Q of the discounted sum of c + lambda x d over the cells, with c the
    simulator's per-move cost at the cell entered (its centre) and d its failure; a flight ends
    on entering a goal cell (a cell whose centre is in the goal square), so there Q is that
    move's cost. Value iteration until no value moves by ``tol``."""
    if failure_price < 0 or not 0.0 < discount <= 1.0:
        raise BadInputError("the failure price must be >= 0 and the discount in (0, 1]")
    if world.step_m != world.cell_size_m:
        raise BadInputError(
            f"the priced tree needs one move per cell (step {world.step_m:g} m, cell "
            f"{world.cell_size_m:g} m)"
        )
    xc, yc = cell_centres(world)
    dist = np.hypot(xc - world.goal_m[0], yc - world.goal_m[1]) / world.area_m
    cost = (world.move_penalty + dist + failure_price * world.failure).ravel()
    goal = world.in_goal(xc, yc).ravel()
    nxt = cell_moves(world)
    step_cost = cost[nxt]
    cont = np.where(goal[nxt], 0.0, discount)  # no value after a move into the goal
    value = np.zeros(cost.size)
    # Each sweep extends the horizon by one move; a discount of 1 needs at most as many sweeps
    # as the longest cheapest path has moves, and the bound guards against an unreachable goal.
    for _ in range(10 * cost.size):
        q = step_cost + cont * value[nxt]
        new = q.min(axis=0)
        new[goal] = 0.0
        done = np.max(np.abs(new - value)) <= tol
        value = new
        if done:
            break
    return step_cost + cont * value[nxt]


def priced_tree(
    world: World, failure_price: float, discount: float = DEFAULT_DISCOUNT
) -> np.ndarray:
    """(ny, nx) int64 actions: argmin of ``priced_q`` in every cell (ties to the first)."""
    q = priced_q(world, failure_price, discount)
    return q.argmin(axis=0).reshape(world.failure.shape).astype(np.int64)


class CellTablePolicy(Policy):
    """Flies a table of actions, one per cell of the map: a position-only policy (built from the
    map, so a yardstick)."""

    name = "cell table"
    uses_map = True

    def __init__(self, table: np.ndarray):
        self.table = table

    def reset(self, world: World, starts: np.ndarray, rng: np.random.Generator) -> None:
        self.world = world

    def act(self, obs: np.ndarray, batch) -> np.ndarray:
        pos = batch.positions()
        ix, iy = self.world.cell_of(pos[:, 0], pos[:, 1])
        return self.table[iy, ix]


class PricedTreePolicy(CellTablePolicy):
    """Flies the priced tree of the world it is reset in. ``failure_price`` None prices a
    failure as the mission's lambda_d (the dueling agent's reward; the robust default's
    ``failure_cost`` is the same 1)."""

    name = "priced-tree"

    def __init__(self, failure_price: float | None = None, discount: float = DEFAULT_DISCOUNT):
        self.failure_price = failure_price
        self.discount = discount

    def reset(self, world: World, starts: np.ndarray, rng: np.random.Generator) -> None:
        price = world.failure_penalty if self.failure_price is None else self.failure_price
        self.table = priced_tree(world, price, self.discount)  # a fraction of a second
        super().reset(world, starts, rng)
