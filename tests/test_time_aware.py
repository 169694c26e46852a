"""The time-aware agent (``observe_time``): its clock, the time limit as a terminal state, the
free-space prior over the moves left, and the architecture key that transfer keeps."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.test_agents import _free_space_cost_by_sum
from tests.worlds import make_world
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.evaluation.rollout import rollout
from uavtl_cli.sim.core import UAVBatch
from uavtl_cli.training.loop import make_agent
from uavtl_cli.transfer.api import learner_config

SMALL = {"q_hidden": [8], "policy_hidden": [8], "init_steps": 0, "replay_size": 200}


def _agent(world, algo="robust", observe_time=True, **extra):
    cfg = resolve_training(
        {
            "algo": algo,
            "observe_time": observe_time,
            "learning_starts": 10**6,  # store only: these tests read the replay
            "n_step": 3,
            "robust": SMALL,
            "dueling": {"hidden": [8], "replay_size": 200},
            **extra,
        }
    )
    return make_agent(cfg, world, "cpu")


@pytest.mark.parametrize("algo", ["robust", "dueling"])
def test_the_clock_is_the_third_input(algo):
    world = make_world(max_steps=40)
    timed, plain = _agent(world, algo), _agent(world, algo, observe_time=False)
    obs = np.array([[0.1, 0.2], [0.3, 0.4]], np.float32)
    assert (timed.obs_dim, plain.obs_dim) == (3, 2)
    np.testing.assert_array_equal(plain.features(obs, [5, 9]), obs)
    x = timed.features(obs, np.array([5, 9]))
    np.testing.assert_allclose(x, [[0.1, 0.2, 5 / 40], [0.3, 0.4, 9 / 40]], rtol=1e-6)
    assert x.dtype == np.float32
    np.testing.assert_allclose(timed.features(obs, 0)[:, 2], [0.0, 0.0])
    first = timed.network_names[0]
    assert getattr(timed, first).encode(torch.zeros(1, 3)).shape[1] == 3 * (1 + 2 * 6)


def test_greedy_acting_reads_the_batch_clock():
    """The greedy action depends on the clock the batch counts: a policy that goes +x for the
    first 4 steps and +y after flies an L, and without a batch a time-aware agent refuses."""
    world = make_world(n=20, goal=(185.0, 185.0), half=5.0, max_steps=8)
    agent = _agent(world)

    def scores(x: torch.Tensor) -> torch.Tensor:
        late = (x[:, 2] * world.max_steps >= 4).float()[:, None]
        return (
            torch.tensor([[1.0, 0.0, 0.0, 0.0]]) * (1 - late)
            + torch.tensor([[0.0, 0.0, 1.0, 0.0]]) * late
        )

    agent.greedy_scores = scores
    trajectory: list[np.ndarray] = []
    rollout(agent, world, np.array([[15.0, 15.0]]), trajectory=trajectory)
    path = np.stack(trajectory)[:, 0]
    np.testing.assert_allclose(path[4], [55.0, 15.0])
    np.testing.assert_allclose(path[8], [55.0, 55.0])
    with pytest.raises(ValueError, match="UAVBatch"):
        agent.act(np.zeros((1, 2), np.float32))


@pytest.mark.parametrize("observe_time", [True, False])
def test_the_time_limit_is_terminal_only_for_a_time_aware_agent(observe_time):
    """An episode that runs out of steps: a time-aware agent stores the transitions that reach
    the limit as terminal (no bootstrap from a state with no step left); a position-only agent
    bootstraps through the truncation (the limit is not in its state)."""
    world = make_world(n=20, goal=(185.0, 185.0), half=5.0, max_steps=6)
    agent = _agent(world, observe_time=observe_time)
    batch = UAVBatch(world, 1)
    obs = agent.features(batch.reset(np.array([[15.0, 15.0]])), batch.steps)[0]
    agent.begin_episode(obs)
    while not batch.done[0]:
        out = batch.step(np.array([1]))  # -x into the wall: never reaches the goal
        nxt = agent.features(out.observation, batch.steps)[0].copy()
        agent.observe(obs, 1, out.cost[0], 0.0, out.reward[0], nxt, False, bool(out.truncated[0]))
        obs = nxt
    assert out.truncated[0] and not out.terminated[0]
    r = agent.replay
    assert r.size == 6
    # n_step = 3: the first three windows end before the limit, the last three at it
    expect = [0, 0, 0, 1, 1, 1] if observe_time else [0] * 6
    np.testing.assert_array_equal(r.done[: r.size], expect)
    if observe_time:  # the clock runs 0/6 .. 5/6 at s and ends at 6/6
        np.testing.assert_allclose(r.obs[: r.size, 2], np.arange(6) / 6, rtol=1e-6)
        assert r.next_obs[r.size - 1, 2] == pytest.approx(1.0)


def test_free_space_prior_counts_only_the_moves_left():
    """With a clock, the prior's later steps stop at N_max: at t the move taken leaves
    N_max - t - 1, so the prior equals the step-by-step sum over a horizon of N_max - t."""
    world = make_world(n=50, cell=10.0, goal=(300.0, 350.0), half=20.0, max_steps=30)
    agent = _agent(world)
    rng = np.random.default_rng(1)
    pos = rng.uniform(0.0, world.area_m, (60, 2))
    for t in [0, 7, 29, 30]:
        x = agent.features(pos / world.area_m, t).astype(np.float64)
        short = make_world(
            n=50, cell=10.0, goal=(300.0, 350.0), half=20.0, max_steps=max(30 - t - 1, 0)
        )
        by_sum = _free_space_cost_by_sum(_agent(short, observe_time=False), pos)
        np.testing.assert_allclose(agent.prior.cost_at(x), by_sum, rtol=1e-5, atol=1e-5)
    plain = _agent(world, observe_time=False)
    np.testing.assert_allclose(
        plain.prior.cost_at(pos / world.area_m), _free_space_cost_by_sum(plain, pos), 1e-12
    )


def test_transfer_keeps_the_teachers_clock():
    """``observe_time`` shapes the networks' input: a learner config may not change it."""
    teacher = resolve_training({"algo": "robust", "observe_time": True})
    assert learner_config(teacher, {}, True)["observe_time"] is True
    with pytest.raises(BadInputError, match="observe_time"):
        learner_config(teacher, {}, True, config_data={"observe_time": False})
