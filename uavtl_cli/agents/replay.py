"""Prioritised n-step replay (Schaul et al. 2016; n-step returns as in the paper, eq. 22-23).

Transitions enter through an n-step window per episode: when the window holds N1 steps its oldest
step leaves as an n-step transition (s, a, sum_i alpha^i c_i, sum_i alpha^i d_i, s', done,
alpha^k) with k the steps actually summed; at an episode end the window is flushed, so the last
N1 - 1 steps (the ones next to the goal) are never lost. A terminal transition does not
bootstrap; a truncated one does (truncation is a time limit, not an MDP end).

Priorities: each stored transition keeps its latest |TD error|; its sampling priority is
eta * max + (1 - eta) * mean of those errors over its n-step window (the stored transitions
t .. t + N1 - 1 of the same episode), as in the paper's eq. 24 (after R2D2), raised to the
power ``priority_exponent``; importance weights (p_min / p)^beta correct the sampling bias.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from uavtl_cli.agents.sum_tree import SumTree, _tree_update


@nb.njit(cache=True)
def _refresh_windows(
    td, episode, size, pos, n_step, eta, offset, exponent, idx, tree, mins, size_pow2
):
    """Re-prioritise every transition whose n-step window contains one of ``idx``: the
    stored rows j with j <= i < j + N1 for a changed i, each set to (eta max + (1 - eta) mean
    of |TD| over its window + offset) ** exponent, the window cut at its episode's end and,
    once the ring is full, at the write position (``window_td`` in one compiled pass)."""
    capacity = td.size
    cand = np.empty(idx.size * n_step, np.int64)
    k = 0
    for i in range(idx.size):
        for o in range(n_step):
            cand[k] = (idx[i] - o + capacity) % capacity
            k += 1
    touched = np.unique(cand)
    touched = touched[touched < size]
    full = size >= capacity
    prio = np.empty(touched.size)
    for a in range(touched.size):
        j = touched[a]
        start = (j - pos + capacity) % capacity
        top, total, count = 0.0, 0.0, 0
        for o in range(n_step):
            w = (j + o) % capacity
            if w >= size or episode[w] != episode[j]:
                continue
            if full and (w - pos + capacity) % capacity < start:
                continue  # past the write position: older data of another episode
            top = max(top, td[w])
            total += td[w]
            count += 1
        prio[a] = (eta * top + (1.0 - eta) * total / max(count, 1) + offset) ** exponent
    _tree_update(tree, mins, size_pow2, touched, prio)


@dataclass
class Batch:
    idx: np.ndarray
    obs: np.ndarray
    action: np.ndarray
    cost: np.ndarray  # n-step discounted cost sum
    constraint: np.ndarray  # n-step discounted constraint sum
    reward: np.ndarray  # n-step discounted reward sum
    next_obs: np.ndarray
    done: np.ndarray  # 1.0 if the n-step window ended in a terminal state
    discount: np.ndarray  # alpha^k, the bootstrap discount
    slack: np.ndarray  # the episode's Lyapunov slack eps' (robust agent)
    weight: np.ndarray  # importance-sampling weight
    discount_d: np.ndarray  # the constraint's bootstrap discount alpha_d^k


@dataclass
class Continuations:
    """What happened inside stored n-step windows (``NStepPrioritizedReplay.continuations``):
    arrays of shape (rows, N1 - 1) for the moves after each window's first."""

    obs: np.ndarray  # s_{t+i}
    action: np.ndarray  # a_{t+i}
    cost: np.ndarray  # c_{t+i}, undiscounted
    first_cost: np.ndarray  # c_t (rows,)
    valid: np.ndarray  # True while slot i is a continuation of the window (a prefix)


class NStepPrioritizedReplay:
    """Ring buffer of n-step transitions with window-based priorities."""

    FIELDS = (
        "obs",
        "action",
        "cost",
        "constraint",
        "reward",
        "next_obs",
        "done",
        "discount",
        "discount_d",
        "slack",
        "episode",
        "td",
        "step_cost",
        "step_index",
    )

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        n_step: int,
        discount: float,
        eta: float = 0.9,
        priority_exponent: float = 0.6,
        priority_offset: float = 1e-3,
        constraint_discount: float | None = None,
    ):
        self.capacity, self.n_step, self.discount_factor = capacity, n_step, discount
        # The constraint cost d may have its own discount (1.0: failures are counted, as the
        # per-episode budget counts them); by default it shares the cost's.
        self.constraint_discount_factor = (
            discount if constraint_discount is None else constraint_discount
        )
        self.eta = eta
        self.priority_exponent, self.priority_offset = priority_exponent, priority_offset
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros(capacity, np.int64)
        self.cost = np.zeros(capacity)
        self.constraint = np.zeros(capacity)
        self.reward = np.zeros(capacity)
        self.done = np.zeros(capacity)
        self.discount = np.zeros(capacity)
        self.discount_d = np.zeros(capacity)
        self.slack = np.zeros(capacity)
        self.episode = np.full(capacity, -1, np.int64)
        self.td = np.zeros(capacity)
        # the window's first step alone: its cost and its index in the episode, so that the
        # stored transitions j, j + 1, ... of one episode give the moves inside j's window
        # (``continuations``)
        self.step_cost = np.zeros(capacity)
        self.step_index = np.full(capacity, -1, np.int64)
        self.episode_steps = 0  # steps of the current episode added so far
        self.tree = SumTree(capacity)
        self.pos = 0
        self.size = 0
        self.max_td = 1.0
        self.window: list[tuple] = []

    # -- n-step assembly -------------------------------------------------------------------
    def add_step(
        self,
        obs,
        action,
        cost,
        constraint,
        reward,
        next_obs,
        terminated,
        truncated,
        slack: float,
        episode: int,
        store: bool = True,
    ) -> None:
        """One environment step of the current episode; emits n-step transitions. With
        ``store=False`` the step still counts in the returns of earlier transitions but no
        transition starts from it (a transfer learner that trains only on its own decisions)."""
        self.window.append(
            (
                np.asarray(obs, np.float32),
                int(action),
                float(cost),
                float(constraint),
                float(reward),
                np.asarray(next_obs, np.float32),
                bool(terminated),
                bool(store),
            )
        )
        self.episode_steps += 1
        if terminated or truncated:
            while self.window:
                self._emit(slack, episode)
            self.episode_steps = 0
        elif len(self.window) == self.n_step:
            self._emit(slack, episode)

    def _emit(self, slack: float, episode: int) -> None:
        c = d = r = 0.0
        g = gd = 1.0
        for _, _, ci, di, ri, _, _, _ in self.window:
            c += g * ci
            d += gd * di
            r += g * ri
            g *= self.discount_factor
            gd *= self.constraint_discount_factor
        obs, action = self.window[0][0], self.window[0][1]
        next_obs, terminal = self.window[-1][5], self.window[-1][6]
        first = (self.window[0][2], self.episode_steps - len(self.window))
        if self.window[0][7]:
            self._store(
                obs, action, c, d, r, next_obs, float(terminal), (g, gd), slack, episode, first
            )
        self.window.pop(0)

    def _store(self, obs, action, c, d, r, next_obs, done, discount, slack, episode, first) -> None:
        i = self.pos
        self.obs[i], self.action[i], self.cost[i], self.constraint[i] = obs, action, c, d
        self.reward[i], self.next_obs[i], self.done[i] = r, next_obs, done
        self.discount[i], self.discount_d[i] = discount
        self.slack[i], self.episode[i], self.td[i] = slack, episode, self.max_td
        self.step_cost[i], self.step_index[i] = first
        self.tree.update(np.array([i]), np.array([self._priority(self.max_td)]))
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    # -- sampling and priorities -----------------------------------------------------------
    def _priority(self, td: np.ndarray | float) -> np.ndarray:
        return (np.asarray(td) + self.priority_offset) ** self.priority_exponent

    def sample(self, batch_size: int, rng: np.random.Generator, beta: float) -> Batch:
        total = self.tree.total
        edges = np.linspace(0.0, total, batch_size + 1)
        mass = rng.uniform(edges[:-1], edges[1:])  # stratified, as in Schaul et al.
        idx = np.minimum(self.tree.find(np.minimum(mass, total * (1 - 1e-12))), self.size - 1)
        p = self.tree.leaf(idx) / total
        p_min = self.tree.min_positive / total
        weight = (p_min / np.maximum(p, 1e-300)) ** beta
        return Batch(
            idx,
            self.obs[idx],
            self.action[idx],
            self.cost[idx],
            self.constraint[idx],
            self.reward[idx],
            self.next_obs[idx],
            self.done[idx],
            self.discount[idx],
            self.slack[idx],
            weight,
            self.discount_d[idx],
        )

    def update_td(self, idx: np.ndarray, td: np.ndarray) -> None:
        """Store new |TD errors| and refresh the window priorities they enter."""
        td = np.abs(np.asarray(td, dtype=float))
        self.td[idx] = td
        self.max_td = max(self.max_td, float(td.max(initial=0.0)))
        # every transition whose window [j, j + N1) contains a changed one
        _refresh_windows(
            self.td,
            self.episode,
            self.size,
            self.pos,
            self.n_step,
            self.eta,
            self.priority_offset,
            self.priority_exponent,
            np.ascontiguousarray(idx, dtype=np.int64),
            self.tree.tree,
            self.tree.mins,
            self.tree.size_pow2,
        )

    def window_td(self, idx: np.ndarray) -> np.ndarray:
        """eta * max + (1 - eta) * mean of |TD| over each transition's n-step window (the
        reference for ``update_td``'s compiled refresh, and for inspection)."""
        win = (idx[:, None] + np.arange(self.n_step)[None, :]) % self.capacity
        same = (self.episode[win] == self.episode[idx][:, None]) & (win < self.size)
        same &= ~self._wrapped(idx[:, None], win)
        td = np.where(same, self.td[win], 0.0)
        count = same.sum(1)
        return self.eta * td.max(1) + (1 - self.eta) * td.sum(1) / np.maximum(count, 1)

    def _wrapped(self, start: np.ndarray, win: np.ndarray) -> np.ndarray:
        """True for window slots past the write position (older data of another episode)."""
        if self.size < self.capacity:
            return np.zeros(win.shape, dtype=bool)
        dist_start = (start - self.pos) % self.capacity
        dist_win = (win - self.pos) % self.capacity
        return dist_win < dist_start

    def continuations(self, idx: np.ndarray) -> Continuations:
        """The moves inside each stored transition's n-step window after its first: for
        i = 1 .. N1 - 1 the place s_{t+i}, the move a_{t+i} and its cost c_{t+i}, read from
        the stored transition that starts there (j + i in the ring, of the same episode and
        the next step index). ``valid`` ends at the first slot that is not such a
        continuation: the window's end (an episode end, where the next slot starts another
        episode), a step stored without a transition (``store=False``), or a slot overwritten
        since."""
        idx = np.asarray(idx, np.int64)
        offsets = np.arange(1, self.n_step)
        slots = (idx[:, None] + offsets[None, :]) % self.capacity
        inside = slots < self.size
        same = (self.episode[slots] == self.episode[idx][:, None]) & (
            self.step_index[slots] == self.step_index[idx][:, None] + offsets[None, :]
        )
        known = (self.step_index[idx] >= 0)[:, None]  # -1: a checkpoint made before the field
        valid = np.cumprod(inside & same & known, axis=1).astype(bool)
        return Continuations(
            obs=self.obs[slots],
            action=self.action[slots],
            cost=self.step_cost[slots],
            first_cost=self.step_cost[idx],
            valid=valid,
        )

    # -- checkpointing ---------------------------------------------------------------------
    def state_dict(self) -> dict:
        state = {f: getattr(self, f)[: self.size].copy() for f in self.FIELDS}
        state.update(
            pos=self.pos,
            size=self.size,
            max_td=self.max_td,
            tree=self.tree.tree.copy(),
            window=[list(w) for w in self.window],
            episode_steps=self.episode_steps,
        )
        return state

    def load_state_dict(self, state: dict) -> None:
        size = int(state["size"])
        for f in self.FIELDS:
            getattr(self, f)[:size] = state[f]
        self.episode_steps = int(state["episode_steps"])
        self.pos, self.size, self.max_td = int(state["pos"]), size, float(state["max_td"])
        self.tree.tree[:] = state["tree"]
        self.tree.rebuild_mins()
        self.window = [tuple(w) for w in state["window"]]
