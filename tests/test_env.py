"""Simulator semantics (docs/model.md, section 6) on small hand-made worlds, and the Gymnasium
contract."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uavtl_cli  # noqa: F401  (registers uavtl/UAVPath-v0)
from tests.worlds import make_world
from uavtl_cli.errors import BadInputError
from uavtl_cli.sim.core import UAVBatch
from uavtl_cli.sim.env import ENV_ID, UAVPathEnv
from uavtl_cli.sim.world import sample_far_starts, sample_starts


def test_goal_cost_and_termination():
    world = make_world()
    batch = UAVBatch(world, 1)
    batch.reset(np.array([[45.0, 75.0]]))
    out = batch.step([0])  # +x to (55, 75): outside the goal square |x - 75| <= 10
    assert not out.terminated[0]
    assert out.cost[0] == pytest.approx(0.5 + 20.0 / 100.0)
    assert out.reward[0] == pytest.approx(-(0.5 + 0.2))
    out = batch.step([0])  # (65, 75): inside
    assert out.terminated[0] and not out.truncated[0] and batch.done[0]
    assert batch.success[0] and batch.steps[0] == 2
    np.testing.assert_allclose(out.observation[0], [0.65, 0.75], rtol=1e-6)
    out = batch.step([0])  # done UAVs ignore actions
    assert batch.steps[0] == 2 and out.reward[0] == 0.0


def test_boundary_and_no_fly_spend_the_step():
    no_fly = np.zeros((10, 10), np.uint8)
    no_fly[5, 6] = 1
    world = make_world(no_fly=no_fly)
    batch = UAVBatch(world, 2)
    batch.reset(np.array([[95.0, 5.0], [55.0, 55.0]]))
    batch.step([0, 0])  # UAV 0 would leave the area; UAV 1 would enter the no-fly cell (6, 5)
    np.testing.assert_allclose(batch.positions(), [[95.0, 5.0], [55.0, 55.0]])
    assert batch.steps.tolist() == [1, 1]
    batch.step([1, 2])
    np.testing.assert_allclose(batch.positions(), [[85.0, 5.0], [55.0, 65.0]])


def test_failure_counting_truncation_and_violation():
    failure = np.zeros((10, 10), np.uint8)
    failure[0, 1:] = 1  # a row of failures along y in [0, 10)
    world = make_world(failure=failure, max_steps=5, budget=2)
    batch = UAVBatch(world, 1)
    batch.reset(np.array([[5.0, 5.0]]))
    for t in range(4):
        out = batch.step([0])
        assert out.constraint_cost[0] == 1.0 and batch.failures[0] == t + 1
    assert not batch.done[0]  # exceeding the budget does not end the episode by default
    out = batch.step([1])
    assert out.truncated[0] and not out.terminated[0] and not batch.success[0]

    strict = make_world(failure=failure, max_steps=5, budget=2, terminate_on_violation=True)
    batch = UAVBatch(strict, 1)
    batch.reset(np.array([[5.0, 5.0]]))
    outs = [batch.step([0]).terminated[0] for _ in range(3)]
    assert outs == [False, False, True] and not batch.success[0]


def test_success_needs_budget():
    failure = np.zeros((10, 10), np.uint8)
    failure[7, 2:6] = 1
    world = make_world(failure=failure, budget=3)
    batch = UAVBatch(world, 1)
    batch.reset(np.array([[15.0, 75.0]]))
    while not batch.done[0]:
        batch.step([0])
    assert batch.reached_goal[0] and batch.failures[0] == 4 and not batch.success[0]


def test_eight_directions():
    world = make_world(directions=8)
    batch = UAVBatch(world, 1)
    batch.reset(np.array([[5.0, 5.0]]))
    batch.step([4])  # (+1, +1)
    np.testing.assert_allclose(batch.positions(), [[15.0, 15.0]])
    assert world.n_actions == 8


def test_start_rejection():
    failure = np.zeros((10, 10), np.uint8)
    failure[:, :5] = 1
    no_fly = np.zeros_like(failure)
    no_fly[:5, 5:] = 1
    world = make_world(failure=failure, no_fly=no_fly)
    starts = sample_starts(world, 2000, np.random.default_rng(0))
    ix, iy = world.cell_of(starts[:, 0], starts[:, 1])
    assert not failure[iy, ix].any() and not no_fly[iy, ix].any()
    assert not world.in_goal(starts[:, 0], starts[:, 1]).any()
    assert starts[:, 0].min() >= 50.0 and starts[:, 1].min() >= 50.0


def _bfs_moves(world, start) -> int:
    """Brute force: breadth-first search over the radio-free lattice through the start."""
    seen = {tuple(start)}
    frontier = [np.asarray(start, float)]
    for depth in range(200):
        if any(world.in_goal(p[0], p[1]) for p in frontier):
            return depth
        nxt = []
        for p in frontier:
            for m in world.moves:
                q = p + world.step_m * m
                if (q < 0).any() or (q >= world.area_m).any() or tuple(q) in seen:
                    continue
                seen.add(tuple(q))
                nxt.append(q)
        frontier = nxt
    raise AssertionError("goal not reached")


@pytest.mark.slow
@pytest.mark.parametrize("directions", [4, 8])
def test_far_starts_are_long_missions_by_brute_force(directions):
    """The training curriculum's far starts: free-space moves to the goal (what geometry alone
    says) agree with a breadth-first search, and lie in [min_moves, N_max]."""
    world = make_world(n=30, goal=(75.0, 75.0), max_steps=20, directions=directions)
    rng = np.random.default_rng(3)
    uniform = sample_starts(world, 60, rng)
    assert [int(m) for m in world.free_space_moves(uniform)] == [
        _bfs_moves(world, s) for s in uniform
    ]
    far = sample_far_starts(world, 300, rng, 12)
    moves = world.free_space_moves(far)
    assert moves.min() >= 12 and moves.max() <= 20
    assert len(far) == 300 and not world.in_goal(far[:, 0], far[:, 1]).any()
    # every far start is reachable in principle but some uniform starts are not
    assert (world.free_space_moves(sample_starts(world, 300, rng)) > 20).any()
    with pytest.raises(BadInputError, match="more than N_max"):
        sample_far_starts(world, 1, rng, 21)


def test_gym_env_contract_and_determinism():
    world = make_world(max_steps=20)
    env = UAVPathEnv(world=world)
    check_env(env, skip_render_check=True)
    a, _ = env.reset(seed=42)
    b, _ = env.reset(seed=42)
    np.testing.assert_array_equal(a, b)
    c, _ = env.reset(seed=43)
    assert not np.array_equal(a, c)
    obs, info = env.reset(options={"start": [55.0, 75.0]})
    assert info["failures_so_far"] == 0
    obs, reward, terminated, truncated, info = env.step(0)
    assert set(info) == {"cost", "constraint_cost", "failures_so_far", "is_success"}
    assert terminated and info["is_success"] and obs.dtype == np.float32
    with pytest.raises(RuntimeError):
        env.step(0)
    obs, _ = env.reset(options={"start": [5.0, 5.0]})
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(2)
        steps += 1
        if terminated or truncated:
            break
    assert truncated and steps == 20 and info["is_success"] is False


def test_bad_actions_and_starts_are_value_errors_not_crashes():
    """An action outside the move table or a start that is not a place in the area made the
    compiled kernel read out of bounds (a segfault for 10**6 or a NaN start)."""
    world = make_world(max_steps=20)
    env = UAVPathEnv(world=world)
    env.reset(seed=0)
    for action in (world.n_actions, 10**6, -1, 1.5):
        with pytest.raises(ValueError, match="invalid action"):
            env.step(action)
    obs, *_ = env.step(np.int64(0))  # a valid action still flies after the refusals
    assert obs.shape == (2,)
    for start in ([float("nan"), 0.0], [-1.0, 5.0], [5.0, world.area_m + 1.0]):
        with pytest.raises(ValueError, match="inside the"):
            env.reset(options={"start": start})
    batch = UAVBatch(world, 2)
    batch.reset(np.array([[5.0, 5.0], [15.0, 5.0]]))
    with pytest.raises(ValueError, match="actions must be in"):
        batch.step(np.array([0, world.n_actions]))
    batch.step(np.array([0, 1]))
    assert batch.steps.tolist() == [1, 1]


@pytest.mark.slow
def test_registered_id_builds_city(tmp_path):
    env = gym.make(ENV_ID, env="urban", band="mmwave", seed=0, workdir=tmp_path)
    assert env.spec.id == ENV_ID
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert (tmp_path / "cities" / "urban-seed0.h5").is_file()
    check_env(env.unwrapped, skip_render_check=True)
