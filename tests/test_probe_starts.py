"""Training starts on the agent's own failed greedy flights (probe_start_share)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.test_training import SCENARIO, _cfg
from uavtl_cli.config.scenario import resolve
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.maps.builder import build_city_map
from uavtl_cli.policies import make_yardstick
from uavtl_cli.policies.base import Policy
from uavtl_cli.sim.world import allowed_starts, sample_starts, world_from_city
from uavtl_cli.training.loop import Trainer
from uavtl_cli.training.probe_starts import ProbeStarts, failed_flight_points
from uavtl_cli.training.runs import RunDir


@pytest.fixture(scope="module")
def world():
    cfg = resolve(SCENARIO, "test")
    return world_from_city(build_city_map(cfg), "sub6"), cfg


class AwayPolicy(Policy):
    """Always the move farthest from the goal: every flight times out."""

    name = "away"

    def act(self, obs, batch):
        w = batch.world
        pos = obs * w.area_m
        # the move whose next position is farthest from the goal
        nxt = pos[:, None, :] + w.step_m * np.asarray(w.moves)[None, :, :]
        return np.argmax(np.linalg.norm(nxt - np.asarray(w.goal_m), axis=2), axis=1)


def test_allowed_starts_is_the_rule_sample_starts_draws_by(world):
    w, _ = world
    rng = np.random.default_rng(3)
    pts = rng.uniform(-20.0, w.area_m + 20.0, size=(4000, 2))
    ok = allowed_starts(w, pts)
    for (x, y), keep in zip(pts, ok, strict=True):
        inside = 0.0 <= x <= w.area_m and 0.0 <= y <= w.area_m
        ix = min(int(x // w.cell_size_m), w.failure.shape[1] - 1) if inside else 0
        iy = min(int(y // w.cell_size_m), w.failure.shape[0] - 1) if inside else 0
        gx, gy = w.goal_m
        in_goal = abs(x - gx) <= w.goal_half_width_m and abs(y - gy) <= w.goal_half_width_m
        expected = inside and not w.failure[iy, ix] and not w.no_fly[iy, ix] and not in_goal
        assert keep == expected
    starts = sample_starts(w, 500, np.random.default_rng(4))
    assert allowed_starts(w, starts).all()


def test_failed_flight_points_keeps_the_distinct_allowed_points_of_failed_flights(world):
    w, _ = world
    starts = sample_starts(w, 3, np.random.default_rng(7))  # allowed points, all different
    a, b, d = starts
    goal = np.array(w.goal_m, dtype=float)
    # flight 0 fails and revisits a; flight 1 succeeds (its own point d is not kept); flight 2
    # fails and ends in the goal, where it stays (its repeats collapse, the goal is no start)
    flights = [np.stack([a, a, b]), np.stack([d, d, d]), np.stack([a, goal, goal])]
    trajectory = [np.stack([f[i] for f in flights]) for i in range(3)]
    pts = failed_flight_points(w, trajectory, np.array([False, True, False]))
    assert sorted(map(tuple, pts)) == sorted([tuple(a), tuple(b)])


def test_refresh_pools_the_failed_probes_only(world):
    w, _ = world
    probes = ProbeStarts(w, 12, seed=0)
    assert probes.draw(np.random.default_rng(0)) is None  # nothing before the first refresh
    rate = probes.refresh(AwayPolicy(), eval_seed=0)
    assert rate == 0.0
    assert len(probes.pool) > 12  # the whole flights, not just their starts
    assert allowed_starts(w, probes.pool).all()
    draws = np.vstack([probes.draw(np.random.default_rng(i)) for i in range(200)])
    assert {tuple(p) for p in draws} <= {tuple(p) for p in probes.pool}


def test_the_pool_is_empty_exactly_when_every_probe_succeeds(world):
    """A failed flight keeps at least its start (an allowed start), a successful one nothing."""
    w, _ = world
    rates = []
    for seed in range(6):
        probes = ProbeStarts(w, 20, seed=seed)
        for policy in (make_yardstick("oracle"), make_yardstick("random"), AwayPolicy()):
            rates.append(probes.refresh(policy, eval_seed=0))
            assert (len(probes.pool) == 0) == (rates[-1] == 1.0)
    assert min(rates) < 1.0 and max(rates) == 1.0  # both cases occurred


def test_probe_state_round_trips(world):
    w, _ = world
    p = ProbeStarts(w, 10, seed=2)
    p.refresh(AwayPolicy(), eval_seed=0)
    q = ProbeStarts(w, 10, seed=99)
    q.load_state(p.state())
    assert np.array_equal(p.pool, q.pool)
    assert np.array_equal(sample_starts(w, 5, p.rng), sample_starts(w, 5, q.rng))


def test_training_starts_come_from_the_pool_at_the_share(tmp_path, world):
    w, scenario = world
    tcfg = _cfg("robust", top={"probe_start_share": 0.4, "probe_starts": 10})
    trainer = Trainer(RunDir(tmp_path / "r"), tcfg, w, scenario["evaluation"])
    trainer.probe.refresh(AwayPolicy(), eval_seed=0)
    pool = {tuple(p) for p in trainer.probe.pool}
    n = 2000
    from_pool = sum(tuple(trainer.draw_start()[0]) in pool for _ in range(n))
    # uniform draws almost never land exactly on a pool point
    assert abs(from_pool / n - 0.4) < 4 * np.sqrt(0.4 * 0.6 / n)


def test_off_by_default_and_validated(tmp_path, world):
    w, scenario = world
    tcfg = _cfg("robust")
    assert tcfg["probe_start_share"] == 0.0
    assert Trainer(RunDir(tmp_path / "r"), tcfg, w, scenario["evaluation"]).probe is None
    with pytest.raises(BadInputError):
        resolve_training({"probe_start_share": 1.5})
    with pytest.raises(BadInputError):
        resolve_training({"probe_starts": 0})
