"""What the simulator knows about one (city, band): the failure map, no-fly cells and mission.

The maps are read here and only here (and by the oracle); agents see positions and costs only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavtl_cli.config.schema import MAX_FAILURE_BUDGET
from uavtl_cli.errors import BadInputError

# Moves of the 4- and 8-direction action sets, in units of one step: +x, -x, +y, -y, diagonals.
MOVES_4 = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], dtype=np.int64)
MOVES_8 = np.vstack([MOVES_4, np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], dtype=np.int64)])


@dataclass(frozen=True)
class World:
    """Static data of one environment; arrays are (ny, nx), indexed [iy, ix]."""

    env: str
    band: str
    failure: np.ndarray  # uint8
    no_fly: np.ndarray  # uint8
    area_m: float
    cell_size_m: float
    goal_m: tuple[float, float]
    goal_half_width_m: float
    step_m: float
    max_steps: int
    failure_budget: int
    move_penalty: float
    failure_penalty: float
    moves: np.ndarray  # (A, 2) int64, in steps
    terminate_on_violation: bool
    config_sha256: str = ""

    @property
    def n_actions(self) -> int:
        return len(self.moves)

    def cell_of(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ny, nx = self.failure.shape
        ix = np.clip(np.floor(x / self.cell_size_m).astype(np.int64), 0, nx - 1)
        iy = np.clip(np.floor(y / self.cell_size_m).astype(np.int64), 0, ny - 1)
        return ix, iy

    def in_goal(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        gx, gy = self.goal_m
        w = self.goal_half_width_m
        return (np.abs(x - gx) <= w) & (np.abs(y - gy) <= w)

    def free_space_moves(self, pos_m: np.ndarray) -> np.ndarray:
        """Lattice moves from positions ``(..., 2)`` to the goal region with no radio in the
        way (0 inside it): what the geometry alone, which the agent knows, says a flight needs."""
        gap = np.ceil(
            np.maximum(np.abs(pos_m - self.goal_m) - self.goal_half_width_m, 0.0) / self.step_m
        )
        return gap.max(axis=-1) if len(self.moves) == 8 else gap.sum(axis=-1)


def world_from_city(city, band: str, failure_budget: int | None = None) -> World:
    """The world of one band of a built city, with the scenario's mission (d_th overridable)."""
    if band not in city.bands:
        raise BadInputError(f"band '{band}' is not in this city map (has {', '.join(city.bands)})")
    mission = city.cfg["mission"]
    budget = mission["failure_budget"] if failure_budget is None else failure_budget
    if not 0 <= budget <= MAX_FAILURE_BUDGET:
        raise BadInputError(f"--d-th must be in 0..{MAX_FAILURE_BUDGET}, got {budget}")
    return World(
        env=city.cfg["name"],
        band=band,
        failure=np.ascontiguousarray(city.bands[band].failure, dtype=np.uint8),
        no_fly=np.ascontiguousarray(city.no_fly, dtype=np.uint8),
        area_m=float(city.cfg["area_m"]),
        cell_size_m=float(city.cfg["cell_size_m"]),
        goal_m=(float(mission["goal_m"][0]), float(mission["goal_m"][1])),
        goal_half_width_m=float(mission["goal_half_width_m"]),
        step_m=float(mission["step_m"]),
        max_steps=int(mission["max_steps"]),
        failure_budget=int(budget),
        move_penalty=float(mission["move_penalty"]),
        failure_penalty=float(mission["failure_penalty"]),
        moves=MOVES_8 if mission["directions"] == 8 else MOVES_4,
        terminate_on_violation=bool(mission["terminate_on_violation"]),
        config_sha256=city.config_sha256,
    )


def allowed_starts(world: World, xy: np.ndarray) -> np.ndarray:
    """(n,) bool: which points of ``xy`` (n, 2) may start a mission (docs/model.md, section 6): in
    the area and not in a failure cell, a no-fly cell or the goal."""
    inside = np.all((xy >= 0.0) & (xy <= world.area_m), axis=1)
    ix, iy = world.cell_of(xy[:, 0], xy[:, 1])
    free = ~(world.failure.astype(bool) | world.no_fly.astype(bool))
    return inside & free[iy, ix] & ~world.in_goal(xy[:, 0], xy[:, 1])


def sample_starts(world: World, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 2) uniform starts in the area, rejecting failure cells, no-fly cells and the goal."""
    out = np.empty((0, 2))
    if (world.failure.astype(bool) | world.no_fly.astype(bool)).all():
        raise BadInputError(f"{world.env}/{world.band}: no cell is free of radio failure")
    while len(out) < n:
        cand = rng.uniform(0.0, world.area_m, size=(2 * (n - len(out)) + 8, 2))
        out = np.vstack([out, cand[allowed_starts(world, cand)]])
    return out[:n]


def check_far_starts(world: World, min_moves: int) -> None:
    """Refuse a curriculum whose long missions cannot exist in this world (before a run
    folder is written, not at the first long episode)."""
    if min_moves > world.max_steps:
        raise BadInputError(
            f"long_start_min_steps ({min_moves}) is more than N_max ({world.max_steps})"
        )


def sample_far_starts(world: World, n: int, rng: np.random.Generator, min_moves: int) -> np.ndarray:
    """(n, 2) starts drawn as ``sample_starts`` does, kept only where the goal is between
    ``min_moves`` free-space moves and N_max away: the long missions, for a training curriculum."""
    check_far_starts(world, min_moves)
    out = np.empty((0, 2))
    for _ in range(1000):
        cand = sample_starts(world, 4 * (n - len(out)) + 16, rng)
        moves = world.free_space_moves(cand)
        out = np.vstack([out, cand[(moves >= min_moves) & (moves <= world.max_steps)]])
        if len(out) >= n:
            return out[:n]
    raise BadInputError(
        f"{world.env}/{world.band}: no free start lies {min_moves}-{world.max_steps} moves "
        "from the goal"
    )
