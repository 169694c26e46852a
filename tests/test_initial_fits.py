"""The robust agent's starting point (paper appendix A): a distance-seeking policy (the
default) or the paper's inverse distance (``robust.init: paper``), both checked against the
geometry by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tests.worlds import make_world
from uavtl_cli.agents.initial_fits import distance_seeking_probs, inverse_distance_probs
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


@pytest.mark.slow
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


def _kl(target, agent, world, pos):
    with torch.no_grad():
        probs = agent.policy.probs(agent.tensor(pos / world.area_m)).double().numpy()
    return np.sum(target * (np.log(target) - np.log(probs)), axis=1)


def test_inverse_distance_probabilities_by_hand():
    """pi(a|q) = (1/|q'_a - q_F|) / sum_b (1/|q'_b - q_F|), q'_a the end point of move a."""
    world = make_world()
    pos = np.array([[10.0, 20.0], [75.0, 30.0], [90.0, 90.0], [60.0, 80.0]])
    got = inverse_distance_probs(world, pos)
    for p, row in zip(pos, got, strict=True):
        inv = np.array([1.0 / math.dist(p + world.step_m * m, world.goal_m) for m in world.moves])
        np.testing.assert_allclose(row, inv / inv.sum(), rtol=1e-12)
    # the nearest end point is the likeliest move, but far from the goal barely so
    for p, row, best in zip(pos, got, _nearest_moves(world, pos), strict=True):
        assert int(np.argmax(row)) in best, p
    far = inverse_distance_probs(world, np.array([[-900.0, -900.0]]))[0]
    assert far.max() - far.min() < 0.02
    # an end point on the goal itself: a finite, normalised target
    on_goal = world.goal_m - world.step_m * np.asarray(world.moves[0])
    row = inverse_distance_probs(world, on_goal[None, :])[0]
    assert np.isfinite(row).all() and np.argmax(row) == 0 and row.sum() == pytest.approx(1.0)


def test_paper_init_fits_the_inverse_distance():
    world = make_world()
    pos = np.random.default_rng(1).uniform(0.0, world.area_m, (400, 2))
    paper = _robust(world, init="paper")
    assert paper.cfg["robust"]["init"] == "paper"
    target = inverse_distance_probs(world, pos)
    assert _kl(target, paper, world, pos).mean() < 0.01
    # it is not the distance-seeking start: that one's target is far from the paper's fit
    distance = distance_seeking_probs(world, pos, paper.cfg["robust"]["init_temperature_m"])
    assert _kl(distance, paper, world, pos).mean() > 5 * _kl(target, paper, world, pos).mean()


def _same_weights(a, b) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


@pytest.mark.slow
def test_the_default_init_is_the_distance_seeking_fit_as_before():
    """``robust.init: distance`` (the default) gives the agent that uavtl gave before the key
    existed, bit for bit: the fit below is the code of that day, run on an unfitted agent."""
    world = make_world()
    default = _robust(world)
    assert default.cfg["robust"]["init"] == "distance"
    explicit = _robust(world, init="distance")
    before = _robust(world, init_steps=0)  # the same networks and generator, not yet fitted
    opt = torch.optim.Adam(before.policy.parameters(), lr=1e-3)
    area, temperature = world.area_m, default.cfg["robust"]["init_temperature_m"]
    for _ in range(default.cfg["robust"]["init_steps"]):
        pos = before.rng.uniform(0.0, area, (256, 2))
        target = before.tensor(distance_seeking_probs(world, pos, temperature))
        logp = torch.log_softmax(before.policy(before.tensor(pos / area)), dim=1)
        loss = -(target * logp).sum(dim=1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    for name in default.network_names:
        assert _same_weights(getattr(default, name), getattr(explicit, name)), name
        assert _same_weights(getattr(default, name), getattr(before, name)), name
