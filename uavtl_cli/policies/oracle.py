"""The full-knowledge oracle (docs/model.md, section 7): exact minimum-step paths under the failure
budget.

Breadth-first search over (lattice position, failures used <= d_th) with the simulator's moves,
boundary and no-fly rules and goal test. A state is dropped when the same position was reached
at the same or an earlier step with no more failures (it cannot lead anywhere sooner or safer).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from uavtl_cli.policies.base import Policy
from uavtl_cli.policies.yardsticks import greedy_actions
from uavtl_cli.sim.world import World


@nb.njit(cache=True)
def _lattice(x0, step, area):
    """Offsets i with 0 <= x0 + step * i < area: (i_min, count)."""
    i_min = int(math.ceil(-x0 / step - 1e-12))
    while x0 + step * i_min < 0.0:
        i_min += 1
    i_max = int(math.floor((area - x0) / step + 1e-12))
    while x0 + step * i_max >= area:
        i_max -= 1
    return i_min, i_max - i_min + 1


@nb.njit(cache=True)
def oracle_search(
    x0,
    y0,
    failure,
    no_fly,
    moves,
    step,
    area,
    cell,
    goal_x,
    goal_y,
    goal_w,
    max_steps,
    budget,
    want_path,
):
    """Fewest steps to the goal from (x0, y0) with at most ``budget`` failures (-1: impossible
    within ``max_steps``), and the actions of one such path when ``want_path``."""
    ny, nx = failure.shape
    i_min, w = _lattice(x0, step, area)
    j_min, h = _lattice(y0, step, area)
    n_pos = w * h
    fail = np.empty(n_pos, dtype=np.int64)
    blocked = np.empty(n_pos, dtype=np.bool_)
    goal = np.empty(n_pos, dtype=np.bool_)
    for jj in range(h):
        y = y0 + step * (j_min + jj)
        cy = min(int(y / cell), ny - 1)
        for ii in range(w):
            x = x0 + step * (i_min + ii)
            cx = min(int(x / cell), nx - 1)
            p = jj * w + ii
            fail[p] = failure[cy, cx]
            blocked[p] = no_fly[cy, cx] != 0
            goal[p] = abs(x - goal_x) <= goal_w and abs(y - goal_y) <= goal_w
    start = (0 - j_min) * w + (0 - i_min)
    empty_path = np.empty(0, dtype=np.int64)
    if goal[start]:
        return 0, empty_path
    n_states = n_pos * (budget + 1)
    parent = np.full(n_states if want_path else 1, -1, dtype=np.int64)
    parent_action = np.full(n_states if want_path else 1, -1, dtype=np.int64)
    best = np.full(n_pos, budget + 1, dtype=np.int64)  # fewest failures seen at this position
    layer_of = np.full(n_pos, -1, dtype=np.int64)  # layer of this position's current entry
    slot_of = np.zeros(n_pos, dtype=np.int64)
    cur_p = np.empty(n_pos, dtype=np.int64)
    cur_f = np.empty(n_pos, dtype=np.int64)
    nxt_p = np.empty(n_pos, dtype=np.int64)
    nxt_f = np.empty(n_pos, dtype=np.int64)
    cur_p[0], cur_f[0], n_cur = start, 0, 1
    best[start] = 0
    for t in range(1, max_steps + 1):
        n_nxt = 0
        for e in range(n_cur):
            p, f = cur_p[e], cur_f[e]
            pi, pj = p % w, p // w
            for a in range(moves.shape[0]):
                qi, qj = pi + moves[a, 0], pj + moves[a, 1]
                if qi < 0 or qj < 0 or qi >= w or qj >= h:
                    continue
                q = qj * w + qi
                if blocked[q]:
                    continue
                g = f + fail[q]
                if g >= best[q] and layer_of[q] != t:
                    continue  # reached earlier with no more failures
                if layer_of[q] == t:
                    s = slot_of[q]
                    if g >= nxt_f[s]:
                        continue
                    nxt_f[s] = g  # same step, fewer failures: replace the entry
                else:
                    if g > budget:
                        continue
                    layer_of[q] = t
                    slot_of[q] = n_nxt
                    nxt_p[n_nxt], nxt_f[n_nxt] = q, g
                    n_nxt += 1
                best[q] = min(best[q], g)
                if want_path:
                    parent[q * (budget + 1) + g] = p * (budget + 1) + f
                    parent_action[q * (budget + 1) + g] = a
                if goal[q]:
                    if not want_path:
                        return t, empty_path
                    path = np.empty(t, dtype=np.int64)
                    s_id = q * (budget + 1) + g
                    for k in range(t - 1, -1, -1):
                        path[k] = parent_action[s_id]
                        s_id = parent[s_id]
                    return t, path
        if n_nxt == 0:
            break
        cur_p, nxt_p = nxt_p, cur_p
        cur_f, nxt_f = nxt_f, cur_f
        n_cur = n_nxt
    return -1, empty_path


@nb.njit(cache=True, parallel=True)
def oracle_steps_batch(
    starts, failure, no_fly, moves, step, area, cell, goal_x, goal_y, goal_w, max_steps, budget
):
    """Fewest steps (or -1) for many starts at once, in parallel."""
    out = np.empty(starts.shape[0], dtype=np.int64)
    for k in nb.prange(starts.shape[0]):
        out[k], _ = oracle_search(
            starts[k, 0],
            starts[k, 1],
            failure,
            no_fly,
            moves,
            step,
            area,
            cell,
            goal_x,
            goal_y,
            goal_w,
            max_steps,
            budget,
            False,
        )
    return out


def _args(world: World):
    return (
        world.failure,
        world.no_fly,
        world.moves,
        world.step_m,
        world.area_m,
        world.cell_size_m,
        world.goal_m[0],
        world.goal_m[1],
        world.goal_half_width_m,
        world.max_steps,
        world.failure_budget,
    )


def oracle_steps(world: World, starts: np.ndarray) -> np.ndarray:
    """Fewest steps to a budget-respecting success per start; -1 where none exists."""
    return oracle_steps_batch(np.ascontiguousarray(starts, dtype=np.float64), *_args(world))


def oracle_path(world: World, start: np.ndarray) -> tuple[int, np.ndarray]:
    """(steps, actions) of one optimal path from ``start``; (-1, []) if there is none."""
    return oracle_search(float(start[0]), float(start[1]), *_args(world), True)


class OraclePolicy(Policy):
    """Follows an optimal planned path; where none exists it flies greedily (and fails)."""

    name = "oracle"
    uses_map = True

    def reset(self, world: World, starts: np.ndarray, rng: np.random.Generator) -> None:
        self.world = world
        self.plans = [oracle_path(world, s)[1] for s in starts]
        self.feasible = np.array(
            [len(p) > 0 or world.in_goal(*s) for p, s in zip(self.plans, starts, strict=True)]
        )

    def act(self, obs: np.ndarray, batch) -> np.ndarray:
        actions = greedy_actions(obs * self.world.area_m, self.world)
        for k in np.flatnonzero(~batch.done):
            plan = self.plans[k]
            if batch.steps[k] < len(plan):
                actions[k] = plan[batch.steps[k]]
        return actions
