"""The replay's sum tree: O(log n) priority updates and proportional sampling, compiled."""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _tree_update(tree, mins, size_pow2, idx, value):
    """Set the leaves, then walk each one up to the root. The last walk through a node comes
    after every change below it, so each node ends as the sum (min) of its final children: the
    same additions as a level-by-level update, about 50x faster than NumPy per call."""
    for k in range(idx.size):
        node = idx[k] + size_pow2
        tree[node] = value[k]
        mins[node] = value[k] if value[k] > 0 else np.inf
    for k in range(idx.size):
        node = (idx[k] + size_pow2) // 2
        while node >= 1:
            tree[node] = tree[2 * node] + tree[2 * node + 1]
            mins[node] = min(mins[2 * node], mins[2 * node + 1])
            node //= 2


@nb.njit(cache=True)
def _tree_find(tree, size_pow2, mass):
    out = np.empty(mass.size, np.int64)
    for k in range(mass.size):
        m = mass[k]
        node = 1
        while node < size_pow2:
            left = 2 * node
            if m >= tree[left]:
                m -= tree[left]
                node = left + 1
            else:
                node = left
        out[k] = node - size_pow2
    return out


class SumTree:
    """Binary tree of priorities: O(log n) update and proportional sampling, and a parallel
    min tree, so the smallest stored priority (for the importance weights) costs O(1) instead of
    a scan of the whole buffer."""

    def __init__(self, capacity: int):
        self.capacity = capacity
        self.size_pow2 = 1 << max(0, (capacity - 1).bit_length())
        self.tree = np.zeros(2 * self.size_pow2)
        self.mins = np.full(2 * self.size_pow2, np.inf)  # empty leaves are +inf

    def update(self, idx: np.ndarray, value: np.ndarray) -> None:
        idx = np.ascontiguousarray(idx, dtype=np.int64).reshape(-1)
        value = np.broadcast_to(np.asarray(value, dtype=np.float64), idx.shape)
        _tree_update(self.tree, self.mins, self.size_pow2, idx, np.ascontiguousarray(value))

    def rebuild_mins(self) -> None:
        """Recompute the min tree from the leaves (after loading the sum tree)."""
        leaves = self.tree[self.size_pow2 :]
        self.mins[self.size_pow2 :] = np.where(leaves > 0, leaves, np.inf)
        level = self.size_pow2 // 2
        while level >= 1:
            nodes = np.arange(level, 2 * level)
            self.mins[nodes] = np.minimum(self.mins[2 * nodes], self.mins[2 * nodes + 1])
            level //= 2

    @property
    def total(self) -> float:
        return float(self.tree[1])

    @property
    def min_positive(self) -> float:
        """The smallest positive leaf (inf when none)."""
        return float(self.mins[1])

    def leaf(self, idx: np.ndarray) -> np.ndarray:
        return self.tree[np.asarray(idx) + self.size_pow2]

    def find(self, mass: np.ndarray) -> np.ndarray:
        """Leaf index whose cumulative-priority interval contains each ``mass``."""
        mass = np.asarray(mass, dtype=np.float64)
        return _tree_find(
            self.tree, self.size_pow2, np.ascontiguousarray(mass).reshape(-1)
        ).reshape(mass.shape)
