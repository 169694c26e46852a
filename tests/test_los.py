"""Exact segment/box blocking against brute-force sampling, and the grid traversal against
testing every building."""

from __future__ import annotations

import numpy as np
import pytest

from uavtl_cli.radio.los import line_of_sight, los_brute_force, segment_hits_box


def _sampled_hit(p0, p1, box, n=4001):
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = p0 + t * (p1 - p0)
    x0, y0, x1, y1, h = box
    inside = (pts[:, 0] > x0) & (pts[:, 0] < x1) & (pts[:, 1] > y0) & (pts[:, 1] < y1)
    inside &= (pts[:, 2] > 0) & (pts[:, 2] < h)
    return bool(inside.any()), int(inside.sum())


def test_segment_box_against_brute_force_sampling():
    rng = np.random.default_rng(7)
    checked_hits = checked_misses = 0
    for _ in range(3000):
        x0, y0 = rng.uniform(0, 100, 2)
        w, d = rng.uniform(2, 40, 2)
        box = np.array([x0, y0, x0 + w, y0 + d, rng.uniform(5, 90)])
        p0 = np.array([*rng.uniform(-20, 120, 2), rng.uniform(0, 60)])
        p1 = np.array([*rng.uniform(-20, 120, 2), rng.uniform(0, 120)])
        exact = segment_hits_box(*p0, *p1, *box)
        sampled, n_inside = _sampled_hit(p0, p1, box)
        if sampled:
            # A sample strictly inside the box proves the segment is blocked.
            assert exact, (p0, p1, box)
            checked_hits += 1
        elif exact:
            # Sampling may miss only a tiny clipped chord: re-sample much more finely.
            fine, _ = _sampled_hit(p0, p1, box, n=400_001)
            assert fine, (p0, p1, box)
        else:
            checked_misses += 1
    assert checked_hits > 200 and checked_misses > 200  # both outcomes well exercised


@pytest.mark.parametrize(
    ("p0", "p1", "blocked"),
    [
        ((-5, 5, 10), (20, 5, 10), True),  # straight through the middle
        ((0, 5, 60), (20, 5, 60), False),  # above the roof (h = 50)
        ((0, 10, 10), (20, 10, 10), False),  # grazing the y = 10 face
        ((0, 12, 10), (20, 12, 10), False),  # beside the box
        ((5, 5, 0), (5, 5, 49), True),  # vertical inside
        ((-5, 5, 25), (0, 5, 100), False),  # ends before the box
        ((0, 0, 40), (20, 20, 60), True),  # diagonal, enters below the roof
    ],
)
def test_segment_box_hand_cases(p0, p1, blocked):
    box = (0.0, 0.0, 10.0, 10.0, 50.0)  # x, y in [0, 10], 50 m tall
    assert segment_hits_box(*map(float, p0), *map(float, p1), *box) is blocked


@pytest.mark.slow
def test_grid_traversal_equals_every_building():
    rng = np.random.default_rng(3)
    n = 400
    cx, cy = rng.uniform(0, 1000, (2, n))
    w = rng.uniform(5, 60, n)
    boxes = np.column_stack([cx - w / 2, cy - w / 2, cx + w / 2, cy + w / 2, rng.uniform(1, 95, n)])
    boxes[:, :4] = boxes[:, :4].clip(0, 1000)
    sites = np.column_stack([rng.uniform(0, 1000, (5, 2)), rng.uniform(10, 40, 5)])
    pts = np.column_stack([rng.uniform(0, 1000, (3000, 2)), np.full(3000, 100.0)])
    # include axis-aligned and degenerate directions
    pts[:5, :2] = sites[:5, :2] + np.array([[0, 300], [300, 0], [0, -1], [0, 0], [-250, 0]])
    pts[:, :2] = pts[:, :2].clip(0, 1000)
    for bucket in (7.0, 25.0, 130.0):
        fast = line_of_sight(sites, pts, boxes, 1000.0, bucket_m=bucket)
        np.testing.assert_array_equal(fast, los_brute_force(sites, pts, boxes))
    assert 0.05 < fast.mean() < 0.95  # the case is not trivial


def test_no_buildings_all_los():
    out = line_of_sight(
        np.array([[0.0, 0.0, 25.0]]), np.array([[10.0, 10.0, 100.0]]), np.empty((0, 5)), 100.0
    )
    assert out.tolist() == [[1]]
