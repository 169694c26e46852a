"""The robust agent's starting point (paper appendix A): a distance-seeking policy and, as an
option, Q_C fitted to the free-space cost-to-go, both checked against the geometry by hand."""

from __future__ import annotations

import math

import numpy as np
import torch

from tests.worlds import make_world
from uavtl_cli.agents.initial_fits import distance_seeking_probs
from uavtl_cli.config.training import resolve_training
from uavtl_cli.training.loop import make_agent


def _robust(world, **robust):
    base = {"policy_hidden": [64, 64], "q_hidden": [64, 64], "replay_size": 100}
    cfg = resolve_training({"algo": "robust", "seed": 3, "robust": {**base, **robust}})
    return make_agent(cfg, world, "cpu")


def _nearest_moves(world, pos_m):
    """Per position, the moves whose end point is nearest the goal (a set: ties happen)."""
    out = []
    for p in pos_m:
        dist = [
            math.dist(p + world.step_m * np.asarray(m), world.goal_m) for m in world.moves.tolist()
        ]
        out.append({a for a, d in enumerate(dist) if d <= min(dist) + 1e-9})
    return out


def test_distance_seeking_probabilities_by_hand():
    world = make_world()
    pos = np.array([[10.0, 20.0], [75.0, 30.0], [90.0, 90.0]])
    got = distance_seeking_probs(world, pos, temperature_m=10.0)
    for p, row in zip(pos, got, strict=True):
        dist = np.array([math.dist(p + world.step_m * m, world.goal_m) for m in world.moves])
        want = np.exp(-(dist - dist.min()) / 10.0)
        np.testing.assert_allclose(row, want / want.sum(), rtol=1e-12)
    # a colder temperature puts more mass on the nearest move
    cold = distance_seeking_probs(world, pos, temperature_m=1.0)
    assert np.all(cold.max(1) > got.max(1))


def _agreement(agent, world, pos):
    with torch.no_grad():
        greedy = agent.policy.probs(agent.tensor(pos / world.area_m)).argmax(1).numpy()
    nearest = _nearest_moves(world, pos)
    return np.mean([a in best for a, best in zip(greedy, nearest, strict=True)])


def test_fitted_policy_heads_for_the_goal_and_matches_its_target():
    world = make_world()
    pos = np.random.default_rng(0).uniform(0.0, world.area_m, (400, 2))
    unfitted = _robust(world, init_steps=0)
    fitted = _robust(world)  # the default: 400 Adam steps at T = 10 m
    assert fitted.cfg["robust"]["init_steps"] == 400
    assert _agreement(fitted, world, pos) >= 0.95
    assert _agreement(unfitted, world, pos) < 0.6  # four moves: an unfitted net is near chance
    target = distance_seeking_probs(world, pos, fitted.cfg["robust"]["init_temperature_m"])
    with torch.no_grad():
        probs = fitted.policy.probs(fitted.tensor(pos / world.area_m)).double().numpy()
    kl = np.sum(target * (np.log(target) - np.log(probs)), axis=1)
    assert kl.mean() < 0.02



