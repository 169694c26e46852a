"""The priced tree (a position-only yardstick) against Dijkstra, the Bellman equation and the
simulator on small hand-made and random maps."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from tests.worlds import make_world
from uavtl_cli.errors import BadInputError
from uavtl_cli.evaluation.rollout import rollout
from uavtl_cli.policies import make_yardstick
from uavtl_cli.policies.oracle import OraclePolicy
from uavtl_cli.policies.priced_tree import (
    PricedTreePolicy,
    cell_centres,
    cell_moves,
    priced_q,
    priced_tree,
)
from uavtl_cli.sim.world import sample_starts


def random_world(seed: int, n: int = 12):
    rng = np.random.default_rng(seed)
    failure = (rng.random((n, n)) < 0.25).astype(np.uint8)
    no_fly = (rng.random((n, n)) < 0.08).astype(np.uint8)
    goal = (85.0, 95.0)
    for arr in (failure, no_fly):  # keep the goal square free
        arr[7:11, 6:11] = 0
    return make_world(failure, no_fly, n=n, goal=goal, half=10.0, max_steps=60, budget=3)


def entered_cost(world, price: float) -> np.ndarray:
    xc, yc = cell_centres(world)
    dist = np.hypot(xc - world.goal_m[0], yc - world.goal_m[1]) / world.area_m
    return (world.move_penalty + dist + price * world.failure).ravel()


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("price", [0.0, 1.0, 5.0])
def test_undiscounted_values_are_dijkstra_distances(seed, price):
    world = random_world(seed)
    cost = entered_cost(world, price)
    nxt = cell_moves(world)
    src = np.repeat(np.arange(cost.size)[None, :], len(nxt), axis=0).ravel()
    dst = nxt.ravel()
    move = src != dst  # a move spent in place never shortens a path of positive costs
    graph = csr_matrix((cost[dst[move]], (src[move], dst[move])), shape=(cost.size, cost.size))
    xc, yc = cell_centres(world)
    goal = np.flatnonzero(world.in_goal(xc, yc).ravel())
    # distances *to* the goal: search the reversed graph from the goal cells
    expected = dijkstra(graph.T.tocsr(), indices=goal, min_only=True)
    value = priced_q(world, price, discount=1.0).min(axis=0)
    value[goal] = 0.0
    reachable = np.isfinite(expected)
    assert reachable.sum() > cost.size // 2
    np.testing.assert_allclose(value[reachable], expected[reachable], rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_discounted_q_satisfies_bellman_and_the_tree_earns_it(seed):
    world = random_world(seed)
    price, discount = 2.0, 0.9
    q = priced_q(world, price, discount)
    cost = entered_cost(world, price)
    nxt = cell_moves(world)
    xc, yc = cell_centres(world)
    goal = world.in_goal(xc, yc).ravel()
    value = np.where(goal, 0.0, q.min(axis=0))
    np.testing.assert_allclose(
        q, cost[nxt] + discount * np.where(goal[nxt], 0.0, value[nxt]), atol=1e-8
    )
    # following the tree from every cell pays exactly its value (policy evaluation by walking)
    tree = priced_tree(world, price, discount).ravel()
    for p in np.flatnonzero(~goal & (world.no_fly.ravel() == 0)):
        paid, weight, here = 0.0, 1.0, p
        for _ in range(2000):
            here_next = nxt[tree[here], here]
            paid += weight * cost[here_next]
            weight *= discount
            here = here_next
            if goal[here]:
                break
        assert paid == pytest.approx(value[p], abs=1e-6)


def test_the_price_chooses_between_a_short_cut_and_a_detour():
    # a wall of failure cells across the middle, open at the right edge
    failure = np.zeros((10, 10), np.uint8)
    failure[5, :8] = 1
    world = make_world(failure, goal=(25.0, 85.0), half=5.0, max_steps=40, budget=5)
    start = np.array([[25.0, 15.0]])
    cheap = rollout(PricedTreePolicy(failure_price=0.0), world, start)
    dear = rollout(PricedTreePolicy(failure_price=100.0), world, start)
    assert cheap.success[0] and cheap.failures[0] == 1 and cheap.steps[0] == 7
    assert dear.success[0] and dear.failures[0] == 0 and dear.steps[0] > 7


@pytest.mark.parametrize("seed", range(4))
def test_never_solves_a_start_that_the_oracle_cannot(seed):
    world = random_world(seed)
    starts = sample_starts(world, 80, np.random.default_rng(seed))
    oracle = rollout(OraclePolicy(), world, starts)
    tree = rollout(make_yardstick("priced-tree"), world, starts)
    assert not (tree.success & ~oracle.success).any()
    assert tree.success.sum() > 0


def test_refuses_what_it_cannot_plan():
    world = random_world(0)
    with pytest.raises(BadInputError, match="discount"):
        priced_q(world, 1.0, discount=0.0)
    with pytest.raises(BadInputError, match="failure price"):
        priced_q(world, -1.0)
    from dataclasses import replace

    with pytest.raises(BadInputError, match="one move per cell"):
        priced_q(replace(world, step_m=5.0), 1.0)
