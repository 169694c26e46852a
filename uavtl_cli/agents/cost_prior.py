"""The free-space prior of the robust agent's Q_C (``robust.q_c_residual``).

Q_C = network + prior, where the prior is what a move costs if the rest of the flight were in
free space: the network then learns only the correction that failure regions and detours
cause, which is far smaller than the cost-to-go itself. The prior runs on every update's
minibatch and every action, so its sum over the remaining moves is in closed form and compiled.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _free_space_cost(pos, moves, step, area, gx, gy, half, caps, s0, s1, move_penalty):
    """``FreeSpacePrior.cost`` for every row of ``pos`` and every move, compiled: it runs on
    each update's 64 rows, where some twenty NumPy calls cost 0.1 ms."""
    n, n_moves = pos.shape[0], moves.shape[0]
    out = np.empty((n, n_moves))
    top = area - 1e-6
    for i in range(n):
        for a in range(n_moves):
            x = min(max(pos[i, 0] + step * moves[a, 0], 0.0), top)
            y = min(max(pos[i, 1] + step * moves[a, 1], 0.0), top)
            dx = max(abs(x - gx) - half, 0.0)
            dy = max(abs(y - gy) - half, 0.0)
            k = math.ceil(dx / step) + math.ceil(dy / step)  # moves still needed after a
            dist = math.hypot(x - gx, y - gy)
            big_k = int(min(k, caps[i]))
            m = int(min(max(math.ceil(dist / step) - 1.0, 0.0), big_k))
            later = move_penalty * s0[big_k] + (dist * s0[m] - step * s1[m]) / area
            out[i, a] = move_penalty + dist / area + later
    return out


def discount_tables(max_steps: int, discount: float) -> tuple[np.ndarray, np.ndarray]:
    """S0[j] = sum_{t=1}^{j} g^t and S1[j] = sum_{t=1}^{j} t g^t for j = 0 .. N_max."""
    t = np.arange(1, max_steps + 1)
    g = discount**t
    return np.concatenate([[0.0], np.cumsum(g)]), np.concatenate([[0.0], np.cumsum(t * g)])


class FreeSpacePrior:
    """The free-space cost-to-go of each move, at positions or at network inputs.

    ``observe_time``: the inputs carry the clock t / N_max, and a flight ends at N_max, which
    caps the moves still to pay for. ``timeout_cost`` (P): such a flight does not end for free
    at N_max but pays P for not arriving (``robust.timeout_cost``)."""

    def __init__(self, world, discount: float, observe_time: bool, timeout_cost: float):
        self.world = world
        self.discount = float(discount)
        self.observe_time = observe_time
        self.timeout_cost = float(timeout_cost)
        self.tables = discount_tables(world.max_steps, self.discount)

    def cost(self, pos_m: np.ndarray, steps_left=None) -> np.ndarray:
        """c(q'_a) + discounted cost of flying on to the goal in free space along a shortest
        lattice path, the distance to the goal shrinking by one step per move:

            c(q'_a) + sum_{t=1}^{K} g^t (mp + max(dist - step t, 0) / L),  K = min(k, N_max),

        in closed form from the tables S0[j] = sum_{t<=j} g^t and S1[j] = sum_{t<=j} t g^t (the
        max is positive for the first m = min(K, ceil(dist / step) - 1) terms). ``steps_left``
        ((n,) moves left after this one, for a time-aware agent whose episode ends at N_max)
        caps K further."""
        w = self.world
        pos_m = np.ascontiguousarray(pos_m, dtype=np.float64).reshape(-1, 2)
        if steps_left is None:
            caps = np.full(len(pos_m), float(w.max_steps))
        else:
            caps = np.ascontiguousarray(steps_left, dtype=np.float64).reshape(-1)
        s0, s1 = self.tables
        return _free_space_cost(
            pos_m,
            np.ascontiguousarray(w.moves, dtype=np.float64),
            float(w.step_m),
            float(w.area_m),
            float(w.goal_m[0]),
            float(w.goal_m[1]),
            float(w.goal_half_width_m),
            caps,
            s0,
            s1,
            float(w.move_penalty),
        )

    def cost_at(self, x: np.ndarray) -> np.ndarray:
        """``cost`` at network inputs ``x`` (see ``Agent.features``). With a timeout cost the
        flight does not end for free at N_max: the prior is the uncapped cost-to-go plus the
        discounted P of the moves whose shortest path cannot arrive in time."""
        pos = x[:, :2] * self.world.area_m
        if self.timeout_cost <= 0:
            return self.cost(pos, self.steps_left(x))
        left = self.steps_left(x)
        late = self.moves_needed(pos) > left[:, None]
        penalty = self.timeout_cost * self.discount**left
        return self.cost(pos) + late * penalty[:, None]

    def moves_needed(self, pos_m: np.ndarray) -> np.ndarray:
        """(n, A) lattice moves from each move's target to the goal region (0 inside it)."""
        w = self.world
        nxt = np.clip(pos_m[:, None, :] + w.step_m * w.moves[None], 0.0, w.area_m - 1e-6)
        return w.free_space_moves(nxt)

    def timeout_terminal_cost(self, x: np.ndarray) -> float:
        """What a time-aware flight that stops at N_max short of the goal pays on its last
        move (at network input ``x``, where it stopped): alpha times the free-space cost of
        flying on from there, as the position-only agent's bootstrap would expect, plus P."""
        pos = np.asarray(x, np.float64)[None, :2] * self.world.area_m
        rest = float(self.cost(pos).min())  # the best first move's cost-to-go
        return self.discount * rest + self.timeout_cost

    def steps_left(self, x: np.ndarray) -> np.ndarray | None:
        """Moves left after this one at network inputs ``x``: N_max - t - 1 from the clock
        t / N_max of a time-aware agent; None (the full horizon) otherwise."""
        if not self.observe_time:
            return None
        return np.maximum(self.world.max_steps * (1.0 - x[:, 2]) - 1.0, 0.0).round()
