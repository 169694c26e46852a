"""The known-space memory C of teacher advice (docs/model.md, section 10): which UAV positions the
learner knows.

A position is *known* when its nearest stored state lies within Theta (Euclidean, distance
<= Theta, decided as ``dx*dx + dy*dy <= Theta*Theta`` in float64, the same arithmetic a brute-force
NumPy check does). Queries cost O(1) for a bounded density of stored states: states live in a
uniform grid hash whose cells are Theta wide, so only the 3 x 3 cells around a query can hold a
state within Theta (and a neighbouring cell is skipped once a nearer state is found). When the
memory is full, the least frequently used state leaves it. Footprint: about 190 bytes per unit
of capacity (38 MB at the default 200,000), allocated up front.

Everything is deterministic (no randomness; every tie is broken by insertion order), and the
state can be saved and restored exactly, so a run resumed from a checkpoint is bit-identical.

Layout (all preallocated NumPy arrays, worked on by Numba kernels):

- ``_pts[s]``: the point in slot ``s``; the occupied slots are always ``0 .. len-1`` (a slot is
  freed only by an eviction, and the new state takes it at once).
- ``_node[row, s]``: per-slot integers: the use count, the insertion serial (0, 1, 2, ... over
  the memory's life), the links of the slot's cell list (doubly linked, for O(1) removal), and
  the slot's place in a binary min-heap on (count, serial) that yields the LFU victim in
  O(log n); a hit raises the count and sifts the slot down, O(log n).
- ``_tab``: an open-addressing hash table (linear probing) from a grid cell (cx, cy) to the head
  slot of its list. A cell whose list empties stays in the table; when used entries reach half
  the table, it is compacted in place (amortised O(1): it holds at most ``capacity`` live cells,
  a quarter of its size).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from uavtl_cli.errors import BadInputError

# rows of _node
_CNT, _SER, _NXT, _PRV, _HEAP, _HPOS = range(6)
# entries of _meta
_LEN, _NEXT_SERIAL, _TUSED = range(3)
_FREE = -2  # _tab head of a table entry that holds no cell
_NONE = -1  # no slot (end of a list, a cell whose list is empty, no nearest state)

# Cells are a hair wider than Theta: then a state that the float64 test accepts is never two
# cells away from the query through the rounding of x / cell, as long as |x| / Theta stays far
# below 2**52 * 2**-20. _MAX_ABS_CELLS bounds |x| / Theta (a generous 16.7 million Theta: 335,000
# km at Theta = 20 m), so the 3 x 3 neighbourhood is exact.
_CELL_WIDEN = 1.0 + 2.0**-20
_MAX_ABS_CELLS = 2.0**24
_EDGE_SLACK = 2.0**-20
# the 3 x 3 cells around a query, its own first
_ORDER = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


@nb.njit(cache=True, inline="always")
def _hash(cx, cy, mask):
    return ((cx * 73856093) ^ (cy * 19349663)) & mask


@nb.njit(cache=True)
def _find(tab, cx, cy):
    """The table entry of cell (cx, cy), or the free entry where it would go."""
    mask = tab.shape[0] - 1
    i = _hash(cx, cy, mask)
    while True:
        if tab[i, 2] == _FREE or (tab[i, 0] == cx and tab[i, 1] == cy):
            return i
        i = (i + 1) & mask


@nb.njit(cache=True, inline="always")
def _before(node, a, b):
    """Heap order: fewer uses first, then the older insertion (serials are unique)."""
    ca = node[_CNT, a]
    cb = node[_CNT, b]
    return ca < cb or (ca == cb and node[_SER, a] < node[_SER, b])


@nb.njit(cache=True)
def _sift_down(node, n, i):
    heap = node[_HEAP]
    pos = node[_HPOS]
    s = heap[i]
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and _before(node, heap[c + 1], heap[c]):
            c += 1
        if not _before(node, heap[c], s):
            break
        heap[i] = heap[c]
        pos[heap[i]] = i
        i = c
    heap[i] = s
    pos[s] = i


@nb.njit(cache=True)
def _sift_up(node, i):
    heap = node[_HEAP]
    pos = node[_HPOS]
    s = heap[i]
    while i > 0:
        p = (i - 1) // 2
        if not _before(node, s, heap[p]):
            break
        heap[i] = heap[p]
        pos[heap[i]] = i
        i = p
    heap[i] = s
    pos[s] = i


@nb.njit(cache=True)
def _link(pts, node, tab, meta, s, h):
    """Put slot s at the head of its cell's list (creating the cell's table entry if needed)."""
    cx = np.int64(math.floor(pts[s, 0] / h))
    cy = np.int64(math.floor(pts[s, 1] / h))
    i = _find(tab, cx, cy)
    if tab[i, 2] == _FREE:
        tab[i, 0] = cx
        tab[i, 1] = cy
        tab[i, 2] = _NONE
        meta[_TUSED] += 1
    head = tab[i, 2]
    node[_NXT, s] = head
    node[_PRV, s] = _NONE
    if head != _NONE:
        node[_PRV, head] = s
    tab[i, 2] = s


@nb.njit(cache=True)
def _unlink(pts, node, tab, s, h):
    nxt = node[_NXT, s]
    prv = node[_PRV, s]
    if nxt != _NONE:
        node[_PRV, nxt] = prv
    if prv != _NONE:
        node[_NXT, prv] = nxt
    else:
        cx = np.int64(math.floor(pts[s, 0] / h))
        cy = np.int64(math.floor(pts[s, 1] / h))
        tab[_find(tab, cx, cy), 2] = nxt


@nb.njit(cache=True)
def _compact(pts, node, tab, meta, h):
    """Drop the cells whose lists are empty: re-enter each list head in a cleared table."""
    tab[:, 2] = _FREE
    meta[_TUSED] = 0
    for s in range(meta[_LEN]):
        if node[_PRV, s] == _NONE:
            cx = np.int64(math.floor(pts[s, 0] / h))
            cy = np.int64(math.floor(pts[s, 1] / h))
            i = _find(tab, cx, cy)
            tab[i, 0] = cx
            tab[i, 1] = cy
            tab[i, 2] = s
            meta[_TUSED] += 1


@nb.njit(cache=True)
def _nearest(pts, node, tab, x, y, h, theta2):
    """The nearest stored slot within Theta of (x, y) (ties: the older insertion), or -1.

    The query's own cell goes first; a neighbouring cell is skipped when even its nearest edge
    is farther than the best state so far (the edge distance is shrunk by _EDGE_SLACK cells,
    far more than the rounding of x / cell, so no state at the best distance or nearer is ever
    skipped). In a dense memory this visits about one cell instead of nine.
    """
    cx = np.int64(math.floor(x / h))
    cy = np.int64(math.floor(y / h))
    slack = h * _EDGE_SLACK
    lo_x = max(x - cx * h - slack, 0.0)
    hi_x = max((cx + 1) * h - x - slack, 0.0)
    lo_y = max(y - cy * h - slack, 0.0)
    hi_y = max((cy + 1) * h - y - slack, 0.0)
    best = _NONE
    best_d2 = theta2
    for off in _ORDER:
        gx = lo_x if off[0] < 0 else (hi_x if off[0] > 0 else 0.0)
        gy = lo_y if off[1] < 0 else (hi_y if off[1] > 0 else 0.0)
        if gx * gx + gy * gy > best_d2:
            continue
        s = tab[_find(tab, cx + off[0], cy + off[1]), 2]
        while s >= 0:
            dx = pts[s, 0] - x
            dy = pts[s, 1] - y
            d2 = dx * dx + dy * dy
            if d2 < best_d2 or (
                d2 == best_d2 and (best == _NONE or node[_SER, s] < node[_SER, best])
            ):
                best = s
                best_d2 = d2
            s = node[_NXT, s]
    return best


@nb.njit(cache=True)
def _is_known(pts, node, tab, meta, x, y, h, theta2):
    s = _nearest(pts, node, tab, x, y, h, theta2)
    if s == _NONE:
        return False
    node[_CNT, s] += 1
    _sift_down(node, meta[_LEN], node[_HPOS, s])
    return True


@nb.njit(cache=True)
def _known_mask(pts, node, tab, xy, h, theta2, out):
    for k in range(xy.shape[0]):
        out[k] = _nearest(pts, node, tab, xy[k, 0], xy[k, 1], h, theta2) != _NONE


@nb.njit(cache=True)
def _add(pts, node, tab, meta, x, y, h):
    """Store (x, y); when full, the new state replaces the heap root (the LFU state)."""
    n = meta[_LEN]
    cap = pts.shape[0]
    if 2 * (meta[_TUSED] + 1) > tab.shape[0]:  # before any slot is half updated
        _compact(pts, node, tab, meta, h)
    if n == cap:
        s = node[_HEAP, 0]
        _unlink(pts, node, tab, s, h)
    else:
        s = n
    pts[s, 0] = x
    pts[s, 1] = y
    node[_CNT, s] = 1
    node[_SER, s] = meta[_NEXT_SERIAL]
    meta[_NEXT_SERIAL] += 1
    _link(pts, node, tab, meta, s, h)
    if n == cap:
        _sift_down(node, n, 0)
    else:
        node[_HEAP, n] = s
        node[_HPOS, s] = n
        meta[_LEN] = n + 1
        _sift_up(node, n)
    return s


@nb.njit(cache=True)
def _rebuild(pts, node, tab, meta, h):
    """Cell lists and heap from the slots' points, counts and serials (after a restore)."""
    n = meta[_LEN]
    for s in range(n):
        _link(pts, node, tab, meta, s, h)
        node[_HEAP, s] = s
        node[_HPOS, s] = s
    for i in range(n // 2 - 1, -1, -1):
        _sift_down(node, n, i)


class KnownSpaceMemory:
    """Memory C of visited UAV positions [m] with radius-Theta lookups and LFU eviction.

    Use counts: a new state starts with count 1 (its insertion is its first use); each
    ``is_known`` hit adds 1 to the *nearest* stored state (ties: the older insertion). When full,
    ``add`` first evicts the state with the lowest count, the oldest insertion among equals.
    Positions must be finite with |coordinate| < 2**24 Theta (BadInputError otherwise).
    """

    def __init__(self, capacity: int = 200_000, theta_m: float = 20.0) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)):
            raise BadInputError(f"memory capacity must be an integer, got {capacity!r}")
        if capacity < 1:
            raise BadInputError(f"memory capacity must be >= 1, got {capacity}")
        try:
            theta = float(theta_m)
        except (TypeError, ValueError):
            raise BadInputError(f"memory Theta must be a number, got {theta_m!r}") from None
        if not (theta > 0.0 and math.isfinite(theta)):
            raise BadInputError(f"memory Theta must be a finite number > 0 m, got {theta_m!r}")
        self._alloc(int(capacity), theta)

    def _alloc(self, capacity: int, theta: float) -> None:
        self.capacity = capacity
        self.theta_m = theta
        self._theta2 = theta * theta
        self._h = theta * _CELL_WIDEN
        self._max_abs = theta * _MAX_ABS_CELLS
        self._pts = np.zeros((capacity, 2), dtype=np.float64)
        self._node = np.zeros((6, capacity), dtype=np.int64)
        # at least 4 entries per possible live cell, a power of two for the probe mask
        size = 1 << max(4, (4 * capacity - 1).bit_length())
        self._tab = np.zeros((size, 3), dtype=np.int64)
        self._tab[:, 2] = _FREE
        self._meta = np.zeros(3, dtype=np.int64)

    def __len__(self) -> int:
        return int(self._meta[_LEN])

    def _xy(self, pos_m: np.ndarray) -> tuple[float, float]:
        """(x, y) as Python floats (the cheapest way into the kernels), checked."""
        try:
            x, y = pos_m.tolist() if type(pos_m) is np.ndarray else pos_m
            x, y = float(x), float(y)
        except (TypeError, ValueError):
            raise BadInputError(f"memory position must be 2 numbers, got {pos_m!r}") from None
        m = self._max_abs
        if not (-m < x < m and -m < y < m):
            raise BadInputError(f"memory position must be finite and within {m:g} m, got {pos_m}")
        return x, y

    def is_known(self, pos_m: np.ndarray) -> bool:
        """Within Theta of a stored state? A hit counts as one use of the NEAREST stored state
        (LFU); a miss changes nothing."""
        x, y = self._xy(pos_m)
        return _is_known(self._pts, self._node, self._tab, self._meta, x, y, self._h, self._theta2)

    def add(self, pos_m: np.ndarray) -> None:
        """Store a state with count 1; when full, first evict the least frequently used entry
        (ties: the oldest insertion). Duplicates are stored like any other state."""
        x, y = self._xy(pos_m)
        _add(self._pts, self._node, self._tab, self._meta, x, y, self._h)

    def known_mask(self, points_m: np.ndarray) -> np.ndarray:
        """Batched ``is_known`` for (k, 2) points that does NOT count uses (analysis, tests)."""
        xy = np.ascontiguousarray(points_m, dtype=np.float64).reshape(-1, 2)
        if not (np.abs(xy) < self._max_abs).all():
            raise BadInputError(f"memory positions must be finite and < {self._max_abs:g} m")
        out = np.empty(xy.shape[0], dtype=np.bool_)
        _known_mask(self._pts, self._node, self._tab, xy, self._h, self._theta2, out)
        return out

    def points(self) -> np.ndarray:
        """A copy of the stored states, (len, 2), in slot order."""
        return self._pts[: len(self)].copy()

    def counts(self) -> np.ndarray:
        """A copy of the use counts, aligned with ``points()``."""
        return self._node[_CNT, : len(self)].copy()

    def state_dict(self) -> dict:
        """Everything that decides later behaviour: slots' points, counts and serials (NumPy
        arrays) and plain numbers. The grid and the heap are rebuilt from them on load."""
        n = len(self)
        return {
            "capacity": self.capacity,
            "theta_m": self.theta_m,
            "points": self._pts[:n].copy(),
            "counts": self._node[_CNT, :n].copy(),
            "serials": self._node[_SER, :n].copy(),
            "next_serial": int(self._meta[_NEXT_SERIAL]),
        }

    def load_state_dict(self, state: dict) -> None:
        """Exact restore from ``state_dict()`` (arrays may come back as tensors or arrays);
        capacity and Theta are taken from the state. A damaged state raises BadInputError."""
        try:
            capacity = int(state["capacity"])
            theta = float(state["theta_m"])
            pts = np.asarray(state["points"], dtype=np.float64)
            cnt = np.asarray(state["counts"], dtype=np.int64)
            ser = np.asarray(state["serials"], dtype=np.int64)
            next_serial = int(state["next_serial"])
        except (KeyError, TypeError, ValueError) as exc:
            raise BadInputError(f"bad known-space memory state: {exc}") from None
        n = pts.shape[0] if pts.ndim == 2 else -1
        if not (
            capacity >= 1
            and theta > 0.0
            and math.isfinite(theta)
            and pts.shape == (n, 2)
            and 0 <= n <= capacity
            and cnt.shape == (n,)
            and ser.shape == (n,)
            and (cnt >= 1).all()
            and (ser >= 0).all()
            and (ser < next_serial).all()
            and np.unique(ser).size == n
            and (np.abs(pts) < theta * _MAX_ABS_CELLS).all()
        ):
            raise BadInputError("bad known-space memory state: inconsistent arrays")
        self._alloc(capacity, theta)
        self._pts[:n] = pts
        self._node[_CNT, :n] = cnt
        self._node[_SER, :n] = ser
        self._meta[_LEN] = n
        self._meta[_NEXT_SERIAL] = next_serial
        _rebuild(self._pts, self._node, self._tab, self._meta, self._h)
