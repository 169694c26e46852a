"""Known-space memory C (docs/model.md, section 10): exact radius queries, LFU eviction, exact save
and restore."""

from __future__ import annotations

import io

import numpy as np
import pytest

from uavtl_cli.errors import BadInputError
from uavtl_cli.transfer.memory import KnownSpaceMemory

THETA = 20.0


def brute_known(points: np.ndarray, queries: np.ndarray, theta: float = THETA) -> np.ndarray:
    """Distance to every stored point, with the same float64 test the memory documents."""
    out = np.zeros(len(queries), dtype=bool)
    for i in range(0, len(queries), 500):
        q = queries[i : i + 500]
        dx = points[None, :, 0] - q[:, None, 0]
        dy = points[None, :, 1] - q[:, None, 1]
        out[i : i + 500] = (dx * dx + dy * dy <= theta * theta).any(axis=1)
    return out


class ReferenceLFU:
    """The behaviour the memory must have, written the slow obvious way."""

    def __init__(self, capacity: int, theta: float = THETA) -> None:
        self.capacity, self.theta2 = capacity, theta * theta
        self.entries: list[list] = []  # [x, y, count, serial]
        self.serial = 0

    def is_known(self, x: float, y: float) -> bool:
        best = None
        for e in self.entries:
            dx, dy = e[0] - x, e[1] - y
            key = (dx * dx + dy * dy, e[3])
            if key[0] <= self.theta2 and (best is None or key < best[0]):
                best = (key, e)
        if best is None:
            return False
        best[1][2] += 1
        return True

    def add(self, x: float, y: float) -> None:
        if len(self.entries) == self.capacity:
            self.entries.remove(min(self.entries, key=lambda e: (e[2], e[3])))
        self.entries.append([x, y, 1, self.serial])
        self.serial += 1

    def as_sorted(self) -> list[tuple]:
        return sorted((e[3], e[0], e[1], e[2]) for e in self.entries)


def memory_as_sorted(mem: KnownSpaceMemory) -> list[tuple]:
    st = mem.state_dict()
    return sorted(
        (int(s), float(p[0]), float(p[1]), int(c))
        for s, p, c in zip(st["serials"], st["points"], st["counts"], strict=True)
    )


def test_radius_queries_match_brute_force():
    rng = np.random.default_rng(1)
    mem = KnownSpaceMemory(capacity=5000)
    stored = np.concatenate(
        [
            rng.uniform(-500.0, 500.0, (800, 2)),  # both signs around the origin
            rng.integers(-15, 15, (300, 2)) * THETA,  # exactly on grid-cell corners
            rng.integers(-15, 15, (200, 2)) * THETA + rng.choice([-1e-9, 1e-9], (200, 2)),
        ]
    )
    for p in stored:
        mem.add(p)
    assert len(mem) == len(stored)
    np.testing.assert_array_equal(mem.points(), stored)

    ang = rng.uniform(0.0, 2.0 * np.pi, 3000)
    base = stored[rng.integers(0, len(stored), 3000)]
    ring = np.stack([np.cos(ang), np.sin(ang)], 1)
    queries = np.concatenate(
        [
            rng.uniform(-550.0, 550.0, (6000, 2)),
            base + THETA * ring,  # on the circle, to rounding
            base + THETA * (1.0 + 1e-12) * ring,
            base + THETA * (1.0 - 1e-12) * ring,
            base + np.array([12.0, 16.0]),  # a 3-4-5 triangle: exactly Theta for integer points
            base + np.array([THETA, 0.0]),
            base - np.array([0.0, THETA + 1e-9]),
            rng.integers(-16, 16, (1000, 2)) * THETA + rng.uniform(-1e-6, 1e-6, (1000, 2)),
        ]
    )
    want = brute_known(stored, queries)
    got = mem.known_mask(queries)
    np.testing.assert_array_equal(got, want)
    assert 0.2 < want.mean() < 0.9  # both outcomes are well represented
    single = np.array([mem.is_known(q) for q in queries[::7]])
    np.testing.assert_array_equal(single, want[::7])


def test_exact_theta_boundary():
    mem = KnownSpaceMemory(capacity=10)
    mem.add(np.array([100.0, -40.0]))
    for off, known in [
        ((20.0, 0.0), True),
        ((0.0, -20.0), True),
        ((-12.0, 16.0), True),
        ((16.0, -12.0), True),
        ((20.0 + 1e-9, 0.0), False),
        ((12.0, 16.0 + 1e-9), False),
        ((14.15, 14.15), False),  # 20.011 m
    ]:
        q = np.array([100.0 + off[0], -40.0 + off[1]])
        assert mem.is_known(q) is known, off
        assert bool(mem.known_mask(q[None])[0]) is known


def test_dense_memory_matches_brute_force():
    """Many states per cell (the 200,000-in-1-km-square worst case, scaled down)."""
    rng = np.random.default_rng(2)
    mem = KnownSpaceMemory(capacity=20_000, theta_m=5.0)
    stored = rng.uniform(0.0, 100.0, (20_000, 2))
    for p in stored:
        mem.add(p)
    queries = rng.uniform(-10.0, 110.0, (1500, 2))
    np.testing.assert_array_equal(mem.known_mask(queries), brute_known(stored, queries, 5.0))


def test_lfu_eviction_order_and_ties_by_age():
    mem = KnownSpaceMemory(capacity=3)
    a, b, c, d, e, f = (np.array([100.0 * k, 0.0]) for k in range(6))
    for p in (a, b, c):
        mem.add(p)
    assert len(mem) == 3
    mem.add(d)  # all used once: the oldest (a) goes
    assert len(mem) == 3
    assert not mem.is_known(a)
    assert mem.is_known(b) and mem.is_known(b) and mem.is_known(c)  # b: 3 uses, c: 2, d: 1
    mem.add(e)  # d has the fewest uses
    assert not mem.is_known(d)
    np.testing.assert_array_equal(mem.counts(), [1, 3, 2])  # slots e (took d's), b, c
    mem.add(f)  # e
    assert not mem.is_known(e)
    assert mem.is_known(f)  # f: 2 uses, c: 2, b: 3
    mem.add(a)  # c and f tie at 2: c is older
    assert not mem.is_known(c)
    assert len(mem) == 3
    assert sorted(mem.points()[:, 0].tolist()) == [0.0, 100.0, 500.0]


def test_capacity_one():
    mem = KnownSpaceMemory(capacity=1)
    assert len(mem) == 0 and not mem.is_known(np.zeros(2))
    for k in range(5):
        mem.add(np.array([50.0 * k, 0.0]))
        assert len(mem) == 1
        assert mem.is_known(np.array([50.0 * k, 0.0]))
        assert k == 0 or not mem.is_known(np.array([50.0 * (k - 1), 0.0]))


def test_hit_counts_the_nearest_state():
    mem = KnownSpaceMemory(capacity=10)
    mem.add(np.array([0.0, 0.0]))
    mem.add(np.array([15.0, 0.0]))
    mem.add(np.array([-15.0, 0.0]))
    assert mem.is_known(np.array([10.0, 0.0]))  # both (0, 0) and (15, 0) are within Theta
    np.testing.assert_array_equal(mem.counts(), [1, 2, 1])
    assert mem.is_known(np.array([-4.0, 3.0]))  # (0, 0) at 5 m
    np.testing.assert_array_equal(mem.counts(), [2, 2, 1])
    assert mem.is_known(np.array([7.5, 0.0]))  # equidistant: the older insertion
    np.testing.assert_array_equal(mem.counts(), [3, 2, 1])
    assert not mem.is_known(np.array([50.0, 0.0]))  # a miss counts nothing
    mem.known_mask(np.array([[0.0, 0.0], [15.0, 0.0]]))  # the batched query counts nothing
    np.testing.assert_array_equal(mem.counts(), [3, 2, 1])


def test_random_sequence_matches_reference():
    rng = np.random.default_rng(3)
    mem, ref = KnownSpaceMemory(capacity=40), ReferenceLFU(40)
    for _ in range(3000):
        p = rng.integers(0, 12, 2) * 10.0 + rng.choice([0.0, 0.5], 2)  # many ties
        if rng.random() < 0.3:
            mem.add(p)
            ref.add(*p)
        else:
            assert mem.is_known(p) == ref.is_known(*p)
        assert len(mem) == len(ref.entries) <= 40
    assert memory_as_sorted(mem) == ref.as_sorted()


def test_table_compaction_keeps_lookups_exact():
    """A small memory that wanders over many cells empties and re-creates cells repeatedly."""
    rng = np.random.default_rng(4)
    mem, ref = KnownSpaceMemory(capacity=4), ReferenceLFU(4)
    for k in range(2000):
        p = np.array([30.0 * k, rng.uniform(-50.0, 50.0)])
        mem.add(p)
        ref.add(*p)
        q = p + rng.uniform(-25.0, 25.0, 2)
        assert mem.is_known(q) == ref.is_known(*q)
    assert memory_as_sorted(mem) == ref.as_sorted()


def _random_ops(rng: np.random.Generator, n: int) -> list[tuple[str, np.ndarray]]:
    pts = rng.integers(0, 15, (n, 2)) * 8.0 + rng.choice([0.0, 0.25], (n, 2))
    kinds = np.where(rng.random(n) < 0.35, "add", "query")
    return list(zip(kinds.tolist(), pts, strict=True))


def _apply(mem: KnownSpaceMemory, ops) -> list[bool]:
    out = []
    for kind, p in ops:
        if kind == "add":
            mem.add(p)
        else:
            out.append(mem.is_known(p))
    return out


def _same_state(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)


def test_state_dict_roundtrip_behaves_identically():
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(5)
    for cut in (0, 7, 300, 1500):
        mem = KnownSpaceMemory(capacity=30)
        _apply(mem, _random_ops(rng, cut))
        st = mem.state_dict()
        assert all(isinstance(v, (np.ndarray, int, float)) for v in st.values())
        # the trainer's path: NumPy -> tensors -> torch.save -> torch.load(weights_only=True)
        buf = io.BytesIO()
        torch.save({k: torch.from_numpy(v) if isinstance(v, np.ndarray) else v
                    for k, v in st.items()}, buf)  # fmt: skip
        buf.seek(0)
        loaded = torch.load(buf, weights_only=True)
        twin = KnownSpaceMemory(capacity=5, theta_m=1.0)  # capacity and Theta come from state
        twin.load_state_dict({k: v.numpy() if torch.is_tensor(v) else v for k, v in loaded.items()})
        _same_state(twin.state_dict(), st)
        assert len(twin) == len(mem) and twin.capacity == 30 and twin.theta_m == THETA
        later = _random_ops(rng, 1500)
        assert _apply(twin, later) == _apply(mem, later)
        _same_state(twin.state_dict(), mem.state_dict())
        probe = rng.uniform(-10.0, 130.0, (500, 2))
        np.testing.assert_array_equal(twin.known_mask(probe), mem.known_mask(probe))


def test_load_rejects_damaged_state():
    mem = KnownSpaceMemory(capacity=5)
    for k in range(3):
        mem.add(np.array([50.0 * k, 0.0]))
    good = mem.state_dict()
    for key, bad in [
        ("serials", np.array([0, 0, 1])),
        ("counts", np.array([1, 0, 1])),
        ("points", np.zeros((3, 3))),
        ("next_serial", 2),
        ("capacity", 2),
    ]:
        with pytest.raises(BadInputError):
            KnownSpaceMemory().load_state_dict({**good, key: bad})
    with pytest.raises(BadInputError):
        KnownSpaceMemory().load_state_dict({k: v for k, v in good.items() if k != "counts"})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"capacity": 0}, "capacity"),
        ({"capacity": -5}, "capacity"),
        ({"capacity": 2.5}, "capacity"),
        ({"capacity": True}, "capacity"),
        ({"theta_m": 0.0}, "Theta"),
        ({"theta_m": -1.0}, "Theta"),
        ({"theta_m": float("nan")}, "Theta"),
        ({"theta_m": float("inf")}, "Theta"),
        ({"theta_m": "x"}, "Theta"),
    ],
)
def test_bad_constructor_args(kwargs, match):
    with pytest.raises(BadInputError, match=match) as exc:
        KnownSpaceMemory(**kwargs)
    assert "\n" not in str(exc.value)


def test_bad_positions():
    mem = KnownSpaceMemory(capacity=5)
    for bad in ([np.nan, 0.0], [0.0, np.inf], [1e12, 0.0], [1.0, 2.0, 3.0], [1.0]):
        with pytest.raises(BadInputError):
            mem.add(np.array(bad))
        with pytest.raises(BadInputError):
            mem.is_known(np.array(bad))
    with pytest.raises(BadInputError):
        mem.known_mask(np.array([[0.0, 0.0], [np.nan, 1.0]]))
    assert len(mem) == 0
