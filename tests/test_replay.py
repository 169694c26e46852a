"""Sum-tree sampling, n-step returns at episode ends and truncations, window priorities."""

from __future__ import annotations

import numpy as np
import pytest

from uavtl_cli.agents.replay import NStepPrioritizedReplay
from uavtl_cli.agents.sum_tree import SumTree


def test_sum_tree_proportions_and_updates():
    tree = SumTree(5)
    tree.update(np.arange(5), np.array([1.0, 2.0, 3.0, 4.0, 0.0]))
    assert tree.total == pytest.approx(10.0)
    rng = np.random.default_rng(0)
    leaves = tree.find(rng.uniform(0, tree.total, 200_000))
    freq = np.bincount(leaves, minlength=5) / leaves.size
    np.testing.assert_allclose(freq, [0.1, 0.2, 0.3, 0.4, 0.0], atol=0.005)
    tree.update(np.array([4, 0]), np.array([10.0, 0.0]))
    assert tree.total == pytest.approx(19.0)
    leaves = tree.find(rng.uniform(0, tree.total, 100_000))
    assert (leaves != 0).all()
    np.testing.assert_allclose(np.mean(leaves == 4), 10 / 19, atol=0.01)


def _episode(replay, n_steps, terminated, episode=0, cost=1.0):
    for t in range(n_steps):
        last = t == n_steps - 1
        replay.add_step(
            [t, 0],
            t % 4,
            cost,
            float(t % 2),
            -cost,
            [t + 1, 0],
            last and terminated,
            last and not terminated,
            slack=0.5,
            episode=episode,
        )


def test_n_step_returns_and_flush_at_termination():
    g = 0.9
    rb = NStepPrioritizedReplay(100, 2, n_step=3, discount=g)
    _episode(rb, 5, terminated=True)
    assert rb.size == 5  # nothing lost: 2 windows emitted in flight, 3 flushed at the goal
    np.testing.assert_allclose(rb.cost[:5], [1 + g + g**2] * 3 + [1 + g, 1.0])
    np.testing.assert_allclose(rb.constraint[:3], [g, 1 + g**2, g])  # d_t = t mod 2
    np.testing.assert_allclose(rb.next_obs[:5, 0], [3, 4, 5, 5, 5])
    np.testing.assert_allclose(rb.discount[:5], [g**3, g**3, g**3, g**2, g])
    np.testing.assert_array_equal(rb.done[:5], [0, 0, 1, 1, 1])  # windows ending at the goal
    assert (rb.slack[:5] == 0.5).all() and (rb.episode[:5] == 0).all()


def test_truncation_bootstraps():
    rb = NStepPrioritizedReplay(100, 2, n_step=4, discount=0.99)
    _episode(rb, 6, terminated=False)
    assert rb.size == 6 and not rb.done[:6].any()
    np.testing.assert_allclose(rb.next_obs[:6, 0], [4, 5, 6, 6, 6, 6])
    assert rb.window == []


def test_window_priorities_and_importance_weights():
    rb = NStepPrioritizedReplay(
        50, 2, n_step=3, discount=0.99, eta=0.9, priority_exponent=1.0, priority_offset=0.0
    )
    _episode(rb, 4, terminated=True, episode=0)
    _episode(rb, 4, terminated=True, episode=1)
    rb.update_td(np.arange(8), np.array([1.0, 2.0, 4.0, 8.0, 1.0, 1.0, 1.0, 1.0]))
    # window of item 1 is items 1, 2, 3 (episode 0): 0.9 * 8 + 0.1 * 14 / 3
    assert rb.window_td(np.array([1]))[0] == pytest.approx(0.9 * 8 + 0.1 * 14 / 3)
    # item 3 is the last of episode 0: its window stops at the boundary
    assert rb.window_td(np.array([3]))[0] == pytest.approx(8.0)
    assert rb.tree.leaf(np.array([3]))[0] == pytest.approx(8.0)
    batch = rb.sample(64, np.random.default_rng(1), beta=1.0)
    p = rb.tree.leaf(batch.idx)
    np.testing.assert_allclose(batch.weight, rb.tree.leaf(np.arange(8)).min() / p)
    assert batch.weight.max() == pytest.approx(1.0)


def test_state_round_trip():
    rb = NStepPrioritizedReplay(8, 2, n_step=3, discount=0.9)
    _episode(rb, 5, terminated=True)
    _episode(rb, 2, terminated=False, episode=1)
    rb.add_step([0, 0], 1, 1.0, 0.0, -1.0, [1, 0], False, False, 0.1, 2)  # open window
    other = NStepPrioritizedReplay(8, 2, n_step=3, discount=0.9)
    other.load_state_dict(rb.state_dict())
    for f in rb.FIELDS:
        np.testing.assert_array_equal(getattr(rb, f), getattr(other, f))
    np.testing.assert_array_equal(rb.tree.tree, other.tree.tree)
    assert len(other.window) == 1 and other.pos == rb.pos


def test_min_tree_matches_a_scan_after_updates_wraps_and_loading():
    """The O(1) smallest priority (importance weights) equals a scan of the stored leaves."""
    rng = np.random.default_rng(5)
    rb = NStepPrioritizedReplay(37, 2, n_step=4, discount=0.99)  # not a power of two: wraps
    for episode in range(30):
        _episode(rb, int(rng.integers(1, 9)), terminated=bool(rng.random() < 0.5), episode=episode)
        idx = rng.choice(rb.size, size=min(rb.size, 6), replace=False)
        rb.update_td(idx, rng.exponential(1.0, idx.size))
        stored = rb.tree.leaf(np.arange(rb.size))
        assert rb.tree.min_positive == stored.min()
    other = NStepPrioritizedReplay(37, 2, n_step=4, discount=0.99)
    other.load_state_dict(rb.state_dict())
    assert other.tree.min_positive == rb.tree.min_positive
    np.testing.assert_array_equal(other.tree.mins, rb.tree.mins)


def test_compiled_window_refresh_matches_the_numpy_reference():
    """``update_td``'s compiled pass sets every touched leaf to the priority of
    ``window_td`` (episode ends, the ring's wrap) and leaves the others alone."""
    rng = np.random.default_rng(11)
    rb = NStepPrioritizedReplay(41, 2, n_step=5, discount=0.99, eta=0.9, priority_exponent=0.6)
    for episode in range(40):  # about 180 transitions through 41 slots: wraps several times
        _episode(rb, int(rng.integers(1, 9)), terminated=bool(rng.random() < 0.5), episode=episode)
        idx = rng.choice(rb.size, size=min(rb.size, 7), replace=False)
        before = rb.tree.leaf(np.arange(rb.size)).copy()
        rb.update_td(idx, rng.exponential(1.0, idx.size))
        touched = np.unique((idx[:, None] - np.arange(rb.n_step)[None, :]) % rb.capacity)
        touched = touched[touched < rb.size]
        expect = before.copy()
        expect[touched] = rb._priority(rb.window_td(touched))
        np.testing.assert_allclose(rb.tree.leaf(np.arange(rb.size)), expect, rtol=1e-12)
        assert rb.tree.total == pytest.approx(rb.tree.leaf(np.arange(rb.size)).sum(), rel=1e-12)
