"""Cost targets cut where the behaviour left the cost-greedy policy (robust.cost_trace_cut)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.worlds import make_world
from uavtl_cli.agents.replay import NStepPrioritizedReplay
from uavtl_cli.agents.trace_cut import find_cost_cuts
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.training.loop import make_agent

N = 5
GAMMA = 0.9


def _fill(replay, rng, episodes=40, skip_share=0.0):
    """Random episodes into ``replay``; returns each episode's steps as the truth."""
    truth = {}
    for ep in range(episodes):
        length = int(rng.integers(1, 3 * N))
        terminal = bool(rng.random() < 0.5)
        steps = []
        for t in range(length):
            obs = rng.normal(size=2).astype(np.float32)
            nxt = rng.normal(size=2).astype(np.float32)
            step = dict(
                obs=obs,
                action=int(rng.integers(4)),
                cost=float(rng.normal()),
                store=bool(rng.random() >= skip_share),
            )
            steps.append(step)
            last = t == length - 1
            replay.add_step(
                obs, step["action"], step["cost"], 0.0, 0.0, nxt,
                terminal and last, (not terminal) and last, 0.0, ep, step["store"],
            )  # fmt: skip
        truth[ep] = steps
    return truth


@pytest.mark.parametrize("capacity, skip_share", [(1000, 0.0), (97, 0.0), (1000, 0.3), (61, 0.2)])
def test_continuations_are_the_moves_inside_each_window(capacity, skip_share):
    """Brute force from the episodes as flown: for every stored transition, slot i of its
    continuation is valid exactly while step t+i lies inside its window, every step t+1..t+i
    was stored with a transition still in the ring, and then holds that step's place, move
    and cost; the first step's cost is the window's own. Wrapped rings and steps stored
    without a transition (a transfer learner's teacher moves) included."""
    rng = np.random.default_rng(capacity)
    replay = NStepPrioritizedReplay(capacity, 2, N, GAMMA)
    truth = _fill(replay, rng, skip_share=skip_share)
    idx = np.arange(replay.size)
    cont = replay.continuations(idx)
    stored = {(int(replay.episode[j]), int(replay.step_index[j])) for j in idx}
    checked_valid = 0
    for j in idx:
        ep, t = int(replay.episode[j]), int(replay.step_index[j])
        steps = truth[ep]
        np.testing.assert_array_equal(replay.obs[j], steps[t]["obs"])
        assert cont.first_cost[j] == steps[t]["cost"]
        window = min(N, len(steps) - t)
        expected = True
        for i in range(1, N):
            expected = expected and i < window and (ep, t + i) in stored
            assert cont.valid[j, i - 1] == expected, (j, i)
            if expected:
                checked_valid += 1
                np.testing.assert_array_equal(cont.obs[j, i - 1], steps[t + i]["obs"])
                assert cont.action[j, i - 1] == steps[t + i]["action"]
                assert cont.cost[j, i - 1] == steps[t + i]["cost"]
        if bool(cont.valid[j].all()) or (window < N and cont.valid[j, : window - 1].all()):
            # the whole window is visible: its stored n-step sum is the steps' own
            k = window
            costs = [steps[t + i]["cost"] for i in range(k)]
            assert replay.cost[j] == pytest.approx(sum(GAMMA**i * c for i, c in enumerate(costs)))
    assert checked_valid > 40


def test_continuations_survive_a_checkpoint_and_old_checkpoints_look_into_no_window():
    rng = np.random.default_rng(1)
    replay = NStepPrioritizedReplay(500, 2, N, GAMMA)
    _fill(replay, rng, episodes=10)
    state = replay.state_dict()
    again = NStepPrioritizedReplay(500, 2, N, GAMMA)
    again.load_state_dict(state)
    idx = np.arange(replay.size)
    a, b = replay.continuations(idx), again.continuations(idx)
    np.testing.assert_array_equal(a.valid, b.valid)
    np.testing.assert_array_equal(a.cost, b.cost)
    # a 0.1.0 checkpoint made before the window's first-step fields: migrated, it loads and
    # looks into no window
    from uavtl_cli.agents.base import _to_numpy, _to_tensors
    from uavtl_cli.config.migrate import migrate_checkpoint

    for key in ("step_cost", "step_index", "episode_steps"):
        state.pop(key)
    checkpoint = {"format": 1, "agent": {"replay": _to_tensors(state), "counters": {}}}
    old = NStepPrioritizedReplay(500, 2, N, GAMMA)
    old.load_state_dict(_to_numpy(migrate_checkpoint(checkpoint)["agent"]["replay"]))
    assert not old.continuations(idx).valid.any()
    np.testing.assert_array_equal(old.cost[: old.size], replay.cost[: replay.size])


def _loop_cuts(cont, q_table, tolerance, gamma):
    """The cut by its definition, one row and one move at a time."""
    out = {}
    for r in range(cont.valid.shape[0]):
        for i in range(1, cont.valid.shape[1] + 1):
            if not cont.valid[r, i - 1]:
                break
            q = q_table[(r, i)]
            if q[cont.action[r, i - 1]] - q.min() > tolerance:
                cost = cont.first_cost[r] + sum(gamma**m * cont.cost[r, m - 1] for m in range(1, i))
                out[r] = (i, cost, cont.obs[r, i - 1], int(q.argmin()))
                break
    return out


@pytest.mark.parametrize("tolerance", [0.0, 0.3, 1.0])
def test_the_cut_is_at_the_first_move_worse_than_the_greedy_one(tolerance):
    """Against a loop over the definition: random windows, random Q_C values per place,
    the first move more than ``tolerance`` above the cheapest cuts the row, the target sums
    the costs before it and bootstraps at its place with the cheapest move."""
    rng = np.random.default_rng(int(tolerance * 10))
    rows, after = 300, N - 1
    from uavtl_cli.agents.replay import Continuations

    lengths = rng.integers(0, after + 1, size=rows)
    valid = np.arange(after)[None, :] < lengths[:, None]
    obs = rng.normal(size=(rows, after, 2)).astype(np.float32)
    obs[..., 0] = np.arange(rows)[:, None] * 100 + np.arange(after)[None, :]  # a key per place
    cont = Continuations(
        obs=obs,
        action=rng.integers(0, 4, size=(rows, after)),
        cost=rng.normal(size=(rows, after)),
        first_cost=rng.normal(size=rows),
        valid=valid,
    )
    q_table = {
        (r, i): np.round(rng.normal(size=4), 1) for r in range(rows) for i in range(1, after + 1)
    }

    def cost_q(x):
        keys = [(int(v // 100), int(v % 100) + 1) for v in x[:, 0]]
        return torch.as_tensor(np.stack([q_table[k] for k in keys]))

    cut = find_cost_cuts(cont, cost_q, tolerance, GAMMA)
    expected = _loop_cuts(cont, q_table, tolerance, GAMMA)
    assert sorted(cut.rows.tolist()) == sorted(expected)
    assert 0 < len(expected) < rows
    for r, k, cost, place, action in zip(
        cut.rows, cut.steps, cut.cost, cut.obs, cut.action, strict=True
    ):
        ek, ecost, eplace, eaction = expected[int(r)]
        assert (k, action) == (ek, eaction)
        assert cost == pytest.approx(ecost)
        np.testing.assert_array_equal(place, eplace)


SMALL = {
    "episodes": 12,
    "learning_starts": 50,
    "batch_size": 16,
    "robust": {"q_hidden": [16], "policy_hidden": [16], "init_steps": 20, "replay_size": 2000},
}


def _trained(cut):
    cfg = resolve_training({**SMALL, "robust": {**SMALL["robust"], "cost_trace_cut": cut}})
    cfg["seed"] = 0
    world = make_world(n=10)
    agent = make_agent(cfg, world, "cpu")
    rng = np.random.default_rng(0)
    from uavtl_cli.sim.core import UAVBatch

    uav = UAVBatch(world, 1)
    for _ in range(cfg["episodes"]):
        obs = uav.reset(rng.uniform(0.0, world.area_m, size=(1, 2)))[0].copy()
        agent.begin_episode(obs)
        for step in range(world.max_steps):
            a = agent.explore(obs, step)
            out = uav.step(np.array([a]))
            nxt = out.observation[0].copy()
            agent.observe(
                obs, a, float(out.cost[0]), float(out.constraint_cost[0]), float(out.reward[0]),
                nxt, bool(out.terminated[0]), bool(out.truncated[0]),
            )  # fmt: skip
            obs = nxt
            if uav.done[0]:
                break
        agent.end_episode()
    agent.close()
    return agent


@pytest.mark.slow
def test_a_cut_that_never_triggers_changes_nothing_and_one_that_does_changes_q_c_only():
    """An infinite tolerance gives the uncut run bit for bit (the option adds no draw and no
    other change); tolerance 0 cuts and changes Q_C's weights."""
    base, never, always = _trained(None), _trained(1e12), _trained(0.0)
    for name in ("q_c", "q_d", "policy"):
        for p, q in zip(
            getattr(base, name).parameters(), getattr(never, name).parameters(), strict=True
        ):
            assert torch.equal(p, q), name
    changed = any(
        not torch.equal(p, q)
        for p, q in zip(base.q_c.parameters(), always.q_c.parameters(), strict=True)
    )
    assert changed


@pytest.mark.slow
def test_the_cut_target_bootstraps_with_the_target_networks_cheapest_move():
    agent = _trained(0.0)
    b = agent.replay.sample(16, np.random.default_rng(5), 1.0)
    y = torch.zeros(16)
    cut = find_cost_cuts(agent.replay.continuations(b.idx), agent.cost_values, 0.0, 0.99)
    assert cut.rows.size > 0
    out = agent.cut_cost_targets(b, y)
    with torch.no_grad():
        v = agent.cost_q(agent.tensor(cut.obs), target=True)
    for n, r in enumerate(cut.rows):
        want = cut.cost[n] + 0.99 ** cut.steps[n] * float(v[n, cut.action[n]])
        assert float(out[r]) == pytest.approx(want, rel=1e-5)
    untouched = np.setdiff1d(np.arange(16), cut.rows)
    assert torch.equal(out[untouched], y[untouched])


def test_a_negative_tolerance_is_refused():
    with pytest.raises(BadInputError, match="cost_trace_cut"):
        resolve_training({"robust": {"cost_trace_cut": -1.0}})
