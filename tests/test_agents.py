"""Robust-agent pieces that have a plain definition to check against."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.worlds import make_world
from uavtl_cli.agents.safe_policy import stopping_time_value
from uavtl_cli.config.training import resolve_training
from uavtl_cli.training.loop import make_agent

SMALL = {"robust": {"q_hidden": [8], "policy_hidden": [8], "init_steps": 0, "replay_size": 100}}


def _agent(world, **robust):
    cfg = resolve_training({**SMALL, "algo": "robust", "robust": {**SMALL["robust"], **robust}})
    return make_agent(cfg, world, "cpu")


def _free_space_cost_by_sum(agent, pos_m):
    """The prior as its definition reads: one term per later step, summed step by step."""
    w, g = agent.world, agent.cfg["discount"]
    out = np.zeros((len(pos_m), len(w.moves)))
    for i, p in enumerate(pos_m):
        for a, move in enumerate(w.moves):
            q = np.clip(p + w.step_m * move, 0.0, w.area_m - 1e-6)
            dx = max(abs(q[0] - w.goal_m[0]) - w.goal_half_width_m, 0.0)
            dy = max(abs(q[1] - w.goal_m[1]) - w.goal_half_width_m, 0.0)
            k = np.ceil(dx / w.step_m) + np.ceil(dy / w.step_m)
            dist = float(np.hypot(q[0] - w.goal_m[0], q[1] - w.goal_m[1]))
            total = w.move_penalty + dist / w.area_m
            for t in range(1, w.max_steps + 1):
                if t <= k:
                    total += g**t * (w.move_penalty + max(dist - w.step_m * t, 0.0) / w.area_m)
            out[i, a] = total
    return out


def test_free_space_cost_closed_form_matches_the_sum():
    world = make_world(n=50, cell=10.0, goal=(300.0, 350.0), half=20.0, max_steps=30)
    agent = _agent(world)
    rng = np.random.default_rng(0)
    pos = np.concatenate(
        [
            rng.uniform(0.0, world.area_m, (300, 2)),  # far starts: k > N_max for many
            world.goal_m + rng.uniform(-40.0, 40.0, (100, 2)),  # at and around the goal
            [[0.0, 0.0], [world.area_m - 1e-6, world.area_m - 1e-6], [300.0, 330.0]],
            world.goal_m + np.array([[0.0, 10.0], [10.0, 0.0], [0.0, 0.0]]),  # dist = k steps
        ]
    )
    np.testing.assert_allclose(
        agent.free_space_cost(pos), _free_space_cost_by_sum(agent, pos), rtol=1e-12, atol=1e-12
    )


@pytest.mark.parametrize("gamma_d", [None, 1.0])
@pytest.mark.parametrize("scale", [1.0, 0.3])
def test_eps_prime_is_the_budget_slack_over_q_t(gamma_d, scale):
    world = make_world(max_steps=30, budget=4)
    agent = _agent(world, budget_scale=scale, constraint_discount=gamma_d)
    obs = np.array([0.2, 0.7], np.float32)
    agent.begin_episode(obs)
    s0 = torch.as_tensor(obs[None])
    with torch.no_grad():
        d0 = float((agent.policy_target.probs(s0) * agent.q_d(s0)).sum())
    q_t0 = float(stopping_time_value(0, 30, agent.cfg["discount"] if gamma_d is None else gamma_d))
    assert agent.episode_eps() == pytest.approx((scale * 4 - d0) / q_t0, rel=1e-6)


@pytest.mark.parametrize("end", [1.0, 0.4])
def test_importance_weight_exponent_anneals_from_start_to_end(end):
    """beta runs linearly from priority_beta_start at episode 0 to priority_beta_end at the last
    episode; configs without the key (older runs) anneal to 1."""
    world = make_world()
    cfg = resolve_training(
        {
            **SMALL,
            "algo": "robust",
            "episodes": 10,
            "priority_beta_start": 0.4,
            "priority_beta_end": end,
        }
    )
    agent = make_agent(cfg, world, "cpu")
    seen = []
    for episode in (0, 5, 10):
        agent.episode = episode
        seen.append(agent.beta())
    assert seen == pytest.approx([0.4, 0.4 + 0.5 * (end - 0.4), end])
    del agent.cfg["priority_beta_end"]
    assert agent.beta() == pytest.approx(1.0)
