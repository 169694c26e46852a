"""The robust agent's experience model (robust.model_share) against the simulator it imitates."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tests.worlds import make_world
from uavtl_cli.agents.experience_model import ExperienceModel
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.sim.core import UAVBatch
from uavtl_cli.training.loop import make_agent

SMALL = {"robust": {"q_hidden": [8], "policy_hidden": [8], "init_steps": 0, "replay_size": 400}}


def _world():
    rng = np.random.default_rng(3)
    failure = (rng.random((12, 12)) < 0.3).astype(np.uint8)
    no_fly = np.zeros((12, 12), np.uint8)
    no_fly[5, 2:5] = 1  # a wall; the UAVs below bump into it
    failure[no_fly == 1] = 0
    failure[6:9, 6:9] = 0  # the goal square is free
    return make_world(failure=failure, no_fly=no_fly, n=12, goal=(75.0, 75.0), half=10.0)


def _random_flights(world, model, rng, flights=60, steps=40):
    """Random walks through the simulator, every move recorded as a training move is."""
    uav = UAVBatch(world, 1)
    for _ in range(flights):
        obs = uav.reset(rng.uniform(0.0, world.area_m, size=(1, 2)))[0].copy()
        for _ in range(steps):
            a = int(rng.integers(world.n_actions))
            out = uav.step(np.array([a]))
            model.record(obs, a, float(out.constraint_cost[0]), out.observation[0])
            obs = out.observation[0].copy()
            if uav.done[0]:
                break


def test_the_model_predicts_what_the_simulator_does_wherever_it_has_measured():
    """Brute force: from many places, every move the model claims to know gives the
    simulator's next position, failure, cost + lambda failure and goal arrival; moves into a
    cell never reached, or into a wall not yet bumped into, are unknown."""
    world = _world()
    rng = np.random.default_rng(0)
    model = ExperienceModel(world, failure_cost=1.5, constraint_discount=1.0, discount=0.99)
    _random_flights(world, model, rng, flights=10)  # about 60 % of the cells reached
    assert model.blocked.sum() >= 1  # the walks found the wall
    assert model.blocked.T[world.no_fly == 0].sum() == 0  # and nothing else
    starts = rng.uniform(0.0, world.area_m, size=(400, 2))
    starts = starts[
        world.no_fly[(starts[:, 1] // 10).astype(int), (starts[:, 0] // 10).astype(int)] == 0
    ]
    known_moves = unknown_moves = 0
    for start in starts:
        obs = (start / world.area_m).astype(np.float32)
        model_out = model.transitions(np.repeat(obs[None], world.n_actions, 0), np.arange(4))
        for a in range(world.n_actions):
            uav = UAVBatch(world, 1)
            uav.reset(start[None])
            out = uav.step(np.array([a]))
            nxt = out.observation[0]
            if not model_out["known"][a]:
                unknown_moves += 1
                ix, iy = model.cells(nxt.astype(np.float64)[None] * world.area_m)
                bumped = np.array_equal(nxt, obs)
                assert model.arrivals[ix[0], iy[0]] == 0 or bumped
                continue
            known_moves += 1
            assert np.allclose(model_out["next_obs"][a], nxt, atol=1e-6)
            assert model_out["constraint"][a] == out.constraint_cost[0]
            want = out.cost[0] + 1.5 * out.constraint_cost[0]
            assert model_out["cost"][a] == pytest.approx(want, abs=1e-5)
            assert bool(model_out["done"][a]) == bool(out.terminated[0])
    assert known_moves > 500 and unknown_moves > 200  # both cases were exercised


def test_an_unvisited_cell_is_unknown_and_a_found_wall_keeps_the_uav_in_place():
    world = make_world(n=10)
    model = ExperienceModel(world, failure_cost=1.0, constraint_discount=1.0, discount=0.99)
    obs = np.array([[0.35, 0.45]], np.float32)  # lattice cell (3, 4)
    assert not model.transitions(obs, np.array([0]))["known"][0]
    model.record(obs[0], 0, 1.0, np.array([0.45, 0.45], np.float32))  # to (4, 4), a failure
    out = model.transitions(obs, np.array([0]))
    assert out["known"][0] and out["constraint"][0] == 1.0 and np.allclose(out["next_obs"], 0.45)
    # refused at (3, 5): a no-fly cell; the UAV stayed at (3, 4) and measured it (no failure)
    model.record(obs[0], 2, 0.0, obs[0])
    assert model.blocked[3, 5] and model.arrivals[3, 4] == 1
    out = model.transitions(obs, np.array([2, 3]))
    assert out["known"][0] and np.allclose(out["next_obs"][0], obs[0])
    assert out["constraint"][0] == 0.0 and not out["known"][1]
    # the area's edge is geometry: a move out of it stays, known once the place is measured
    edge = np.array([[0.05, 0.45]], np.float32)
    model.record(np.array([0.15, 0.45], np.float32), 1, 0.0, edge[0])
    out = model.transitions(edge, np.array([1]))
    assert out["known"][0] and np.allclose(out["next_obs"][0], edge[0])
    assert not model.blocked.any(axis=1)[0]  # the edge is never recorded as a wall


def test_augmented_minibatches_carry_model_rows_that_set_no_priority():
    world = _world()
    robust = {**SMALL["robust"], "model_share": 0.5}
    cfg = resolve_training({**SMALL, "algo": "robust", "policy_process": False, "robust": robust})
    agent = make_agent(cfg, world, "cpu")
    assert agent.model is not None
    rng = np.random.default_rng(1)
    uav = UAVBatch(world, 1)
    for _ in range(30):
        obs = uav.reset(rng.uniform(0.0, world.area_m, size=(1, 2)))[0].copy()
        agent.begin_episode(obs)
        while not uav.done[0]:
            a = agent.explore(obs, 0)
            out = uav.step(np.array([a]))
            agent.observe(
                obs,
                a,
                out.cost[0],
                out.constraint_cost[0],
                out.reward[0],
                out.observation[0].copy(),
                out.terminated[0],
                out.truncated[0],
            )
            obs = out.observation[0].copy()
        agent.end_episode()
    assert agent.model.arrivals.sum() == agent.global_step
    pre = agent.draw_batch(train_policy=True)
    b = pre.batch
    real, extra = b.idx >= 0, b.idx < 0
    assert real.sum() == cfg["batch_size"] and extra.sum() == 16
    assert np.all(b.discount[extra] == cfg["discount"]) and np.all(b.discount_d[extra] == 1.0)
    assert np.allclose(b.weight[extra], b.weight[real].mean())
    assert set(b.eps[extra]) <= set(agent.replay.eps[: agent.replay.size])
    again = agent.model.transitions(b.obs[extra], b.action[extra])
    assert again["known"].all() and np.array_equal(again["next_obs"], b.next_obs[extra])
    td_before = agent.replay.td[: agent.replay.size].copy()
    agent.prefetched = pre
    agent.learn()
    changed = np.flatnonzero(agent.replay.td[: agent.replay.size] != td_before)
    assert set(changed) <= set(b.idx[real])  # only replayed rows got new TD errors
    assert make_agent(resolve_training({**SMALL, "algo": "robust"}), world, "cpu").model is None


def test_model_share_is_validated():
    with pytest.raises(BadInputError):
        resolve_training({"algo": "robust", "robust": {"model_share": -0.1}})
    with pytest.raises(BadInputError, match="observe_time"):
        resolve_training({"algo": "robust", "observe_time": True, "robust": {"model_share": 0.5}})
    assert resolve_training({"algo": "robust"})["robust"]["model_share"] == 0.0
    with pytest.raises(BadInputError, match="cost_bonus"):
        resolve_training({"algo": "robust", "robust": {"model_share": 0.5, "cost_bonus": 1.0}})
    # a transfer learner's --config lands on its teacher's config: checked the same way
    from uavtl_cli.transfer.api import learner_config

    teacher = resolve_training({"algo": "robust", "observe_time": True})
    with pytest.raises(BadInputError, match="observe_time"):
        learner_config(teacher, {}, True, config_data={"robust": {"model_share": 0.5}})
    cfg = resolve_training(
        {**SMALL, "algo": "robust", "robust": {**SMALL["robust"], "model_share": 0.5}}
    )
    coarse = replace(make_world(n=10), cell_size_m=5.0)  # two map cells per move
    with pytest.raises(BadInputError, match="one move per map cell"):
        make_agent(cfg, coarse, "cpu")
    with pytest.raises(BadInputError, match="terminate_on_violation"):
        make_agent(cfg, make_world(n=10, terminate_on_violation=True), "cpu")


def test_multi_step_model_rows_sum_what_the_simulator_would_give_along_the_same_moves():
    """robust.model_steps: a row goes on through the model with the given next moves, like a
    replayed n-step row; its discounted sums, bootstrap place and discounts are those of the
    simulator flying the same moves, and it stops early only at the goal or before a move
    whose arrival has not been measured."""
    from types import SimpleNamespace

    world = _world()
    rng = np.random.default_rng(5)
    model = ExperienceModel(world, failure_cost=1.0, constraint_discount=1.0, discount=0.9)
    _random_flights(world, model, rng, flights=10)
    places = rng.uniform(0.0, world.area_m, size=(300, 2)) / world.area_m
    replay = SimpleNamespace(size=300, obs=places.astype(np.float32), eps=np.arange(300.0))
    batch = _one_row_batch()
    toward_goal = lambda obs: np.where(obs[:, 0] * world.area_m < 75.0, 0, 2)  # noqa: E731
    out = model.augment(batch, 120, replay, rng, steps=6, next_actions=toward_goal)
    assert len(out.idx) == 121 and out.idx[0] == 0 and np.all(out.idx[1:] == -1)
    assert np.allclose(out.weight, 0.7) and set(out.eps[1:]) <= set(replay.eps)
    moves_made = np.round(np.log(out.discount) / np.log(0.9)).astype(int)
    moves_made[0] = 0  # the replayed row
    assert np.all(out.discount_d[1:] == 1.0) and set(moves_made[1:]) <= set(range(1, 7))
    assert (moves_made > 1).sum() > 30 and (moves_made < 6).sum() > 10  # both cases occur
    for i in range(1, 121):
        uav = UAVBatch(world, 1)
        uav.reset((out.obs[i].astype(np.float64) * world.area_m)[None])
        action, cost, failures = int(out.action[i]), 0.0, 0.0
        for j in range(moves_made[i]):
            step = uav.step(np.array([action]))
            cost += 0.9**j * (step.cost[0] + step.constraint_cost[0])
            failures += step.constraint_cost[0]
            action = int(toward_goal(step.observation[None, 0])[0])
        assert out.cost[i] == pytest.approx(cost, abs=1e-4)
        assert out.constraint[i] == failures
        assert np.allclose(out.next_obs[i], step.observation[0], atol=1e-6)
        assert bool(out.done[i]) == bool(uav.reached_goal[0])
        if moves_made[i] < 6 and not out.done[i]:  # stopped before an unmeasured arrival
            nxt = model.transitions(out.next_obs[i][None], np.array([action]))
            assert not nxt["known"][0]


def _one_row_batch():
    """A replayed batch of one row, which the model rows follow."""
    from uavtl_cli.agents.replay import Batch

    one = np.ones(1)
    pos = np.full((1, 2), 0.5, np.float32)
    return Batch(
        np.zeros(1, np.int64),
        pos,
        np.zeros(1, np.int64),
        one,
        one,
        one,
        pos,
        one,
        one,
        one,
        0.7 * one,
        one,
    )
