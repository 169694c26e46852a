"""The BFS oracle against independent exhaustive searches on small random maps."""

from __future__ import annotations

import itertools
from collections import deque

import numpy as np
import pytest

from tests.worlds import make_world
from uavtl_cli.evaluation.rollout import rollout
from uavtl_cli.policies.oracle import OraclePolicy, oracle_path, oracle_steps
from uavtl_cli.sim.core import UAVBatch


def plain_bfs(world, start) -> int:
    """Breadth-first search over every (lattice offset, failures) state, no pruning."""
    step = world.step_m
    x0, y0 = start
    seen = {(0, 0, 0)}
    queue = deque([(0, 0, 0, 0)])
    while queue:
        i, j, f, t = queue.popleft()
        x, y = x0 + step * i, y0 + step * j
        if world.in_goal(np.array(x), np.array(y)):
            return t
        if t == world.max_steps:
            continue
        for di, dj in world.moves:
            qi, qj = i + di, j + dj
            qx, qy = x0 + step * qi, y0 + step * qj
            if not (0 <= qx < world.area_m and 0 <= qy < world.area_m):
                continue
            cx, cy = int(qx // world.cell_size_m), int(qy // world.cell_size_m)
            if world.no_fly[cy, cx]:
                continue
            g = f + int(world.failure[cy, cx])
            if g <= world.failure_budget and (qi, qj, g) not in seen:
                seen.add((qi, qj, g))
                queue.append((qi, qj, g, t + 1))
    return -1


def random_world(rng, budget, density, directions=4, max_steps=30):
    failure = (rng.random((8, 8)) < density).astype(np.uint8)
    no_fly = (rng.random((8, 8)) < 0.08).astype(np.uint8)
    return make_world(
        failure=failure,
        no_fly=no_fly,
        n=8,
        goal=(65.0, 55.0),
        half=5.0,
        max_steps=max_steps,
        budget=budget,
        directions=directions,
    )


@pytest.mark.parametrize("budget", [0, 1, 2, 3])
@pytest.mark.parametrize("directions", [4, 8])
def test_oracle_matches_plain_bfs(budget, directions):
    rng = np.random.default_rng(100 + budget + directions)
    unreachable = solved = 0
    for _ in range(25):
        world = random_world(rng, budget, rng.uniform(0.2, 0.6), directions)
        starts = rng.uniform(0, 80, (6, 2))
        got = oracle_steps(world, starts)
        want = np.array([plain_bfs(world, s) for s in starts])
        np.testing.assert_array_equal(got, want)
        unreachable += int((want < 0).sum())
        solved += int((want > 0).sum())
    assert unreachable > 5 and solved > 20  # both outcomes exercised


def test_oracle_matches_all_action_sequences():
    """Every one of the 4^7 action sequences flown by the simulator itself."""
    rng = np.random.default_rng(5)
    seqs = np.array(list(itertools.product(range(4), repeat=7)))
    for _ in range(6):
        world = random_world(rng, int(rng.integers(0, 3)), 0.35, max_steps=7)
        start = rng.uniform(0, 80, 2)
        batch = UAVBatch(world, len(seqs))
        batch.reset(np.repeat(start[None], len(seqs), axis=0))
        first_success = np.full(len(seqs), -1)
        for t in range(7):
            batch.step(seqs[:, t])
            newly = batch.success & (first_success < 0) & batch.done
            first_success[newly] = t + 1
        best = first_success[first_success > 0].min() if (first_success > 0).any() else -1
        assert oracle_steps(world, start[None])[0] == best


def test_oracle_policy_flies_its_plan():
    rng = np.random.default_rng(9)
    world = random_world(rng, 2, 0.3)
    starts = rng.uniform(0, 80, (40, 2))
    best = oracle_steps(world, starts)
    eps = rollout(OraclePolicy(), world, starts)
    np.testing.assert_array_equal(eps.success, best >= 0)
    np.testing.assert_array_equal(eps.steps[best > 0], best[best > 0])
    steps, path = oracle_path(world, starts[np.argmax(best)])
    assert steps == len(path) == best.max()


def test_distance_bound():
    world = make_world(n=20, goal=(150.0, 150.0), half=10.0, max_steps=10, budget=0)
    starts = np.array([[145.0, 95.0], [95.0, 95.0], [15.0, 15.0]])
    got = oracle_steps(world, starts)
    # no failures anywhere: steps = Manhattan lattice distance to the goal square, if <= N_max
    assert got.tolist() == [5, 10, -1]
    assert (got[got >= 0] <= world.max_steps).all()
