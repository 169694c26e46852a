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
    """The free-space cost-to-go of each move, at positions or at network inputs."""

    def __init__(self, world, discount: float):
        self.world = world
        self.discount = float(discount)
        self.tables = discount_tables(world.max_steps, self.discount)

    def cost(self, pos_m: np.ndarray) -> np.ndarray:
        """c(q'_a) + discounted cost of flying on to the goal in free space along a shortest
        lattice path, the distance to the goal shrinking by one step per move:

            c(q'_a) + sum_{t=1}^{K} g^t (mp + max(dist - step t, 0) / L),  K = min(k, N_max),

        in closed form from the tables S0[j] = sum_{t<=j} g^t and S1[j] = sum_{t<=j} t g^t (the
        max is positive for the first m = min(K, ceil(dist / step) - 1) terms)."""
        w = self.world
        pos_m = np.ascontiguousarray(pos_m, dtype=np.float64).reshape(-1, 2)
        caps = np.full(len(pos_m), float(w.max_steps))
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
        """``cost`` at network inputs ``x`` (normalised positions)."""
        return self.cost(x[:, :2] * self.world.area_m)
