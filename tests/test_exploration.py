"""The robust agent's exploration: training draws from pi_hat softened or count-boosted
(uavtl_cli/agents/exploration.py), checked against the formulas and by the draws' frequencies."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.test_agents import SMALL, _agent
from tests.worlds import make_world
from uavtl_cli.agents.exploration import count_boosted, softened
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.training.loop import make_agent


def test_explore_temperature_draws_from_the_softened_policy():
    """robust.explore_temperature = T_e draws training actions from softmax(log pi_hat / T_e):
    the frequencies match it (a sharp pi_hat spreads), and T_e = 1 draws from pi_hat itself."""
    p = np.array([0.9, 0.07, 0.02, 0.01])
    assert np.allclose(softened(p, 1.0), p)
    expected = np.exp(np.log(p) / 4.0) / np.exp(np.log(p) / 4.0).sum()
    assert np.allclose(softened(p, 4.0), expected) and softened(p, 4.0).max() < 0.5
    assert softened(np.array([1.0, 0.0, 0.0, 0.0]), 4.0)[1] == 0.0  # impossible stays so
    world = make_world(failure=np.zeros((10, 10), np.uint8))
    draws = {}
    for t in (1.0, 4.0):
        cfg = resolve_training(
            {**SMALL, "algo": "robust", "robust": {**SMALL["robust"], "explore_temperature": t}}
        )
        agent = make_agent(cfg, world, "cpu")
        obs = np.array([0.3, 0.6], dtype=np.float32)
        with torch.no_grad():
            pi = agent.policy.probs(agent.tensor(obs[None]))[0].double().numpy()
        counts = np.bincount([agent.explore(obs, 0) for _ in range(4000)], minlength=4) / 4000
        draws[t] = (counts, softened(pi, t))
    for counts, want in draws.values():
        assert np.abs(counts - want).max() < 0.03
    with pytest.raises(BadInputError):
        resolve_training({"algo": "robust", "robust": {"explore_temperature": 0.0}})


def test_explore_temperature_from_starts_the_softening_at_that_episode():
    """robust.explore_temperature_from = E: training draws come from pi_hat itself before
    episode E and from the softened policy from E on (late exploration once pi_hat is sharp)."""
    world = make_world(failure=np.zeros((10, 10), np.uint8))
    robust = {**SMALL["robust"], "explore_temperature": 4.0, "explore_temperature_from": 3}
    agent = make_agent(
        resolve_training({**SMALL, "algo": "robust", "robust": robust}), world, "cpu"
    )
    obs = np.array([0.3, 0.6], dtype=np.float32)
    with torch.no_grad():  # a sharp pi_hat, as after distillation, so softening shows
        output = [m for m in agent.policy.modules() if isinstance(m, torch.nn.Linear)][-1]
        output.weight.mul_(8.0)
        output.bias.mul_(8.0)
        pi = agent.policy.probs(agent.tensor(obs[None]))[0].double().numpy()
    for episode, want in ((0, pi), (2, pi), (3, softened(pi, 4.0)), (10, softened(pi, 4.0))):
        agent.episode = episode
        counts = np.bincount([agent.explore(obs, 0) for _ in range(4000)], minlength=4) / 4000
        assert np.abs(counts - want).max() < 0.03, episode
    assert np.abs(pi - softened(pi, 4.0)).max() > 0.2  # the two cases differ measurably
    with pytest.raises(BadInputError):
        resolve_training({"algo": "robust", "robust": {"explore_temperature_from": -1}})


def test_count_bonus_draws_the_seldom_tried_actions_more_often():
    """robust.count_bonus = kappa draws training actions from softmax(log pi + kappa /
    sqrt(1 + N)), N the agent's own moves per (lattice cell, action), counted as it observes."""
    p = np.array([0.94, 0.03, 0.02, 0.01])
    same = count_boosted(p, np.array([7, 7, 7, 7]), 3.0)
    assert np.allclose(same, p)  # equal counts: the bonus cancels
    counts = np.array([400, 0, 3, 0])
    want = p * np.exp(3.0 / np.sqrt(1.0 + counts))
    assert np.allclose(count_boosted(p, counts, 3.0), want / want.sum())
    assert count_boosted(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(4), 3.0)[1] == 0.0
    world = make_world(failure=np.zeros((10, 10), np.uint8))
    agent = _agent(world, count_bonus=3.0)
    assert agent.visit_counts.shape == (10, 10, 4) and agent.visit_counts.sum() == 0
    obs = np.array([0.34, 0.61], dtype=np.float32)  # lattice cell (3, 6) of this 100 m world
    agent.observe(obs, 2, 0.5, 0.0, -0.5, np.array([0.34, 0.71], np.float32), False, False)
    assert agent.visit_counts[3, 6, 2] == 1 and agent.visit_counts.sum() == 1
    agent.visit_counts[3, 6] = [400, 0, 3, 0]
    with torch.no_grad():
        pi = agent.policy.probs(agent.tensor(obs[None]))[0].double().numpy()
    draws = np.bincount([agent.explore(obs, 0) for _ in range(4000)], minlength=4) / 4000
    expected = count_boosted(pi, agent.visit_counts[3, 6], 3.0)
    assert np.abs(draws - expected).max() < 0.03
    assert np.abs(expected - pi).max() > 0.1  # the bonus shifts the draws measurably
    assert _agent(world).visit_counts is None  # off by default: no counts kept
    with pytest.raises(BadInputError):
        resolve_training({"algo": "robust", "robust": {"count_bonus": -1.0}})
