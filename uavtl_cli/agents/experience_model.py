"""The robust agent's model of its own experience (``robust.model_share``): Dyna-style
transitions for the moves it has not tried.

The diagnosis behind it (docs/training.md, "A position-only policy reaches the oracle"): where
the highrise agent's Q_C is wrong, the optimal move has seldom or never been tried from that
place, although the place it leads to has often been reached from elsewhere. The world is
deterministic (spec 6): a move goes one step along a lattice, or stays where it is at the
area's edge and at a no-fly cell, and the failure indicator belongs to the place of arrival.
So what the agent has seen is a model of every move between places it has been: per lattice
cell one move wide (the geometry of the area and the step, as for the visit counts), the
failures it measured on arrival there, and the cells it found blocked. A minibatch then
carries, besides its replayed n-step transitions, one-step transitions (s, a, c, d, s') of
uniformly drawn actions at replayed places whose outcome the agent has already measured.

Nothing here reads a map: the arrival cells, their failures and the blocked cells are the
agent's own training moves (the teacher's advice included). The model is exact where one move
is one map cell (every shipped scenario: 10 m steps over 10 m cells); with another step a
lattice cell would hold parts of several map cells, and a flight ended by a violation
(``terminate_on_violation``) depends on the failures so far, which a place does not know, so
both are refused (``check_model_world``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from uavtl_cli.agents.replay import Batch
from uavtl_cli.errors import BadInputError


def lattice_side(world) -> int:
    """Lattice cells one move wide along each side of the area: the geometry alone (the area
    and the step), shared by the visit counts and the experience model."""
    return int(np.ceil(world.area_m / world.step_m))


def lattice_cells(pos_m: np.ndarray, world) -> tuple[np.ndarray, np.ndarray]:
    """Lattice cells (ix, iy) of positions ``(n, 2)`` [m]."""
    cell = np.floor(pos_m / world.step_m).astype(np.int64)
    cell = np.clip(cell, 0, lattice_side(world) - 1)
    return cell[:, 0], cell[:, 1]


def check_model_world(world) -> None:
    """Refuse a world where the model's one-step outcomes would not be the simulator's."""
    if not np.isclose(world.step_m, world.cell_size_m):
        raise BadInputError(
            f"robust.model_share needs one move per map cell (mission.step_m {world.step_m:g} m, "
            f"cell_size_m {world.cell_size_m:g} m)"
        )
    if world.terminate_on_violation:
        raise BadInputError("robust.model_share needs mission.terminate_on_violation: false")


class ExperienceModel:
    """Per lattice cell: arrivals seen, failures measured on them, and whether a move into it
    was refused (no-fly). Arrays are indexed [ix, iy]."""

    STATE_KEYS = ("model_arrivals", "model_failures", "model_blocked")

    def __init__(self, world, failure_cost: float, constraint_discount: float, discount: float):
        self.world = world
        self.failure_cost = float(failure_cost)
        self.discount = float(discount)
        self.constraint_discount = float(constraint_discount)
        side = lattice_side(world)
        self.arrivals = np.zeros((side, side), np.int64)
        self.failures = np.zeros((side, side), np.float64)
        self.blocked = np.zeros((side, side), np.bool_)

    def cells(self, pos_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return lattice_cells(pos_m, self.world)

    def inside(self, pos_m: np.ndarray) -> np.ndarray:
        return ((pos_m >= 0.0) & (pos_m < self.world.area_m)).all(axis=1)

    def record(self, obs, action: int, constraint: float, next_obs) -> None:
        """One real training move: the arrival's failure, and a refused move's target cell."""
        area = self.world.area_m
        pos = np.asarray(obs[:2], np.float64)[None] * area
        nxt = np.asarray(next_obs[:2], np.float64)[None] * area
        ix, iy = self.cells(nxt)
        self.arrivals[ix, iy] += 1
        self.failures[ix, iy] += float(constraint)
        target = pos + self.world.step_m * self.world.moves[int(action)]
        if np.array_equal(np.asarray(obs[:2]), np.asarray(next_obs[:2])) and self.inside(target)[0]:
            tx, ty = self.cells(target)  # inside the area and refused: a no-fly cell
            self.blocked[tx, ty] = True

    def transitions(self, obs: np.ndarray, actions: np.ndarray) -> dict[str, np.ndarray]:
        """What the model says each move does from ``obs`` (normalised positions): the place of
        arrival, its cost c + lambda d and failures d, whether it ends the flight at the goal,
        and whether the agent has measured that place at all (``known``)."""
        w = self.world
        pos = np.asarray(obs[:, :2], np.float64) * w.area_m
        target = pos + w.step_m * w.moves[actions]
        tx, ty = self.cells(target)
        stays = ~self.inside(target) | self.blocked[tx, ty]
        nxt = np.where(stays[:, None], pos, target)
        nx, ny = self.cells(nxt)
        seen = self.arrivals[nx, ny]
        d = self.failures[nx, ny] / np.maximum(seen, 1)
        goal = np.asarray(w.goal_m)
        c = w.move_penalty + np.hypot(*(nxt - goal).T) / w.area_m
        return {
            "next_obs": (nxt / w.area_m).astype(np.float32),
            "cost": c + self.failure_cost * d,
            "constraint": d,
            "done": w.in_goal(nxt[:, 0], nxt[:, 1]).astype(np.float64),
            "known": seen > 0,
        }

    def augment(
        self,
        batch: Batch,
        rows: int,
        replay,
        rng: np.random.Generator,
        steps: int = 1,
        next_actions: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> Batch:
        """``batch`` with up to ``rows`` model transitions appended (index -1, so that their
        TD errors set no priority): uniform replayed places, uniform first moves, kept where
        the first arrival has been measured. With ``steps`` > 1 each row goes on through the
        model with ``next_actions`` (the agent's cost-greedy move) for up to ``steps`` moves,
        as the replay's n-step rows do, and stops early at the goal or before a move whose
        arrival has not been measured (bootstrapping there). They carry their place's eps' and
        the batch's mean importance weight."""
        src = rng.integers(0, replay.size, size=2 * rows)
        actions = rng.integers(0, self.world.n_actions, size=2 * rows)
        obs = replay.obs[src]
        first = self.transitions(obs, actions)
        keep = np.flatnonzero(first["known"])[:rows]
        k = len(keep)
        # the first move, already known for every kept row
        cost, constraint = first["cost"][keep], first["constraint"][keep]
        g, g_d = np.full(k, self.discount), np.full(k, self.constraint_discount)
        place, done = first["next_obs"][keep], first["done"][keep]
        action = actions[keep].copy()
        alive = done == 0
        for _ in range(1, steps):
            if next_actions is None or not alive.any():
                break
            action[alive] = next_actions(place[alive])
            move = self.transitions(place, action)
            go = alive & move["known"]
            cost[go] += g[go] * move["cost"][go]
            constraint[go] += g_d[go] * move["constraint"][go]
            g[go] *= self.discount
            g_d[go] *= self.constraint_discount
            place[go] = move["next_obs"][go]
            done[go] = move["done"][go]
            alive = go & (done == 0)
        extra = {
            "idx": np.full(k, -1, np.int64),
            "obs": obs[keep],
            "action": actions[keep],
            "cost": cost,
            "constraint": constraint,
            "reward": np.zeros(k),
            "next_obs": place,
            "done": done,
            "discount": g,
            "eps": replay.eps[src[keep]],
            "weight": np.full(k, float(np.mean(batch.weight))),
            "discount_d": g_d,
        }
        fields = {
            name: np.concatenate([np.asarray(getattr(batch, name)), value])
            for name, value in extra.items()
        }
        return Batch(**fields)

    def state_dict(self) -> dict[str, np.ndarray]:
        return dict(zip(self.STATE_KEYS, (self.arrivals, self.failures, self.blocked), strict=True))

    def load_state_dict(self, state: dict) -> None:
        arrays = [np.asarray(state[key]) for key in self.STATE_KEYS]
        if any(a.shape != self.arrivals.shape for a in arrays):
            raise ValueError("the experience model's arrays are not of this world's shape")
        self.arrivals = arrays[0].astype(np.int64)
        self.failures = arrays[1].astype(np.float64)
        self.blocked = arrays[2].astype(np.bool_)
