"""Robust-agent pieces that have a plain definition to check against."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from tests.worlds import make_world
from uavtl_cli.agents.safe_policy import stopping_time_value
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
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


@pytest.mark.slow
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
        agent.prior.cost(pos), _free_space_cost_by_sum(agent, pos), rtol=1e-12, atol=1e-12
    )


@pytest.mark.parametrize("gamma_d", [None, 1.0])
def test_slack_is_the_budget_left_over_q_t(gamma_d):
    world = make_world(max_steps=30, budget=4)
    agent = _agent(world, constraint_discount=gamma_d)
    obs = np.array([0.2, 0.7], np.float32)
    agent.begin_episode(obs)
    s0 = torch.as_tensor(obs[None])
    with torch.no_grad():
        q_d = torch.maximum(agent.q_d(s0), agent.q_d2(s0))  # the twins (the default)
        d0 = float((agent.policy_target.probs(s0) * q_d).sum())
    q_t0 = float(stopping_time_value(0, 30, agent.cfg["discount"] if gamma_d is None else gamma_d))
    assert agent.episode_slack() == pytest.approx((4 - d0) / q_t0, rel=1e-6)


@pytest.mark.parametrize("end", [1.0, 0.4])
def test_importance_weight_exponent_anneals_from_start_to_end(end):
    """beta runs linearly from priority_beta_start at episode 0 to priority_beta_end at the last
    episode."""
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


def _fill_replay(agent, world, steps: int, seed: int = 0) -> None:
    """Random-action episodes into the agent's replay (no learning)."""
    from uavtl_cli.sim.core import UAVBatch

    rng = np.random.default_rng(seed)
    batch = UAVBatch(world, 1)
    filled = episode = 0
    while filled < steps:
        obs = batch.reset(rng.uniform(0, world.area_m, (1, 2)))[0]
        agent.begin_episode(obs)
        while not batch.done[0]:
            a = int(rng.integers(world.n_actions))
            o = batch.step(np.array([a]))
            nxt = o.observation[0].copy()
            agent.replay.add_step(
                obs, a, o.cost[0], o.constraint_cost[0], o.reward[0], nxt,
                bool(o.terminated[0]), bool(o.truncated[0]), agent.episode_slack(), episode,
            )  # fmt: skip
            obs, filled = nxt, filled + 1
        episode += 1


def test_twin_constraint_is_the_larger_estimate_and_both_twins_learn():
    failure = np.zeros((10, 10), np.uint8)
    failure[3:6, 3:6] = 1
    world = make_world(failure=failure, budget=2)
    single = _agent(world, twin_constraint=False)
    assert single.network_names == ("q_c", "q_d", "policy") and not hasattr(single, "q_d2")
    agent = _agent(world, twin_constraint=True)
    assert "q_d2" in agent.network_names and "q_d2_target" in agent.modules()
    obs = torch.rand(50, 2)
    with torch.no_grad():
        feat = agent.q_d.encode(obs)
        q1, q2 = agent.q_d(obs), agent.q_d2(obs)
        assert not torch.equal(q1, q2)  # independent initialisations
        torch.testing.assert_close(agent.constraint_q(feat), torch.maximum(q1, q2))
    s0 = np.array([0.2, 0.7], np.float32)
    agent.begin_episode(s0)
    with torch.no_grad():
        t0 = torch.as_tensor(s0[None])
        q_max = torch.maximum(agent.q_d(t0), agent.q_d2(t0))
        d0 = float((agent.policy_target.probs(t0) * q_max).sum())
    want = (world.failure_budget - d0) / agent.q_t0
    assert agent.episode_slack() == pytest.approx(want, rel=1e-6)

    _fill_replay(agent, world, 300)
    before = {
        n: [p.detach().clone() for p in getattr(agent, n).parameters()] for n in ("q_d", "q_d2")
    }
    for _ in range(5):
        agent.learn()
    for n, old in before.items():
        assert any(
            not torch.equal(a, b) for a, b in zip(old, getattr(agent, n).parameters(), strict=True)
        )


@pytest.mark.slow
def test_twin_constraint_state_round_trip_continues_exactly():
    """A checkpoint of a twin agent (networks, targets, the shared optimiser) continues as the
    uninterrupted agent does."""
    world = make_world(budget=2)
    a = _agent(world, twin_constraint=True)
    _fill_replay(a, world, 200)
    for _ in range(3):
        a.learn()
    buffer = io.BytesIO()  # through a file, as a checkpoint goes (the state shares a's memory)
    torch.save(a.state_dict(), buffer)
    buffer.seek(0)
    b = _agent(world, twin_constraint=True)
    b.load_state_dict(torch.load(buffer, weights_only=True))
    for _ in range(3):
        a.learn()
        b.learn()
    for n, m in a.modules().items():
        other = b.modules()[n].state_dict()
        for k, v in m.state_dict().items():
            assert torch.equal(v, other[k]), (n, k)


def test_learning_rates_anneal_linearly_to_their_end_values_or_stay_constant():
    """policy_lr_end / q_lr_end: each update runs at the linear interpolation for the run's
    progress (every parameter group, the twins' included); null keeps the optimiser's rate
    untouched. The defaults anneal (policy to 1e-6,
    Q to 1e-5)."""
    defaults = resolve_training({"algo": "robust"})["robust"]
    assert (defaults["policy_lr_end"], defaults["q_lr_end"]) == (1e-6, 1e-5)
    world = make_world(budget=2)
    agent = _agent(world, policy_lr=1e-4, policy_lr_end=1e-6, q_lr=2e-4, q_lr_end=2e-5)
    agent.cfg["episodes"] = 10
    _fill_replay(agent, world, 200)
    for episode in (0, 5, 10):
        agent.episode = episode
        agent.learn()
        t = episode / 10
        assert agent.policy_opt.param_groups[0]["lr"] == pytest.approx(1e-4 + t * (1e-6 - 1e-4))
        assert len(agent.q_opt.param_groups) == 2  # Q_C + Q_D, and the second twin
        for group in agent.q_opt.param_groups:
            assert group["lr"] == pytest.approx(2e-4 + t * (2e-5 - 2e-4))

    constant = _agent(world, policy_lr=3e-4, policy_lr_end=None, q_lr_end=None)
    constant.cfg["episodes"] = 10
    _fill_replay(constant, world, 200)
    constant.episode = 7
    constant.learn()
    assert constant.policy_opt.param_groups[0]["lr"] == 3e-4
    assert all(g["lr"] == constant.cfg["robust"]["q_lr"] for g in constant.q_opt.param_groups)


@pytest.mark.slow
def test_dueling_explore_temperature_draws_boltzmann_over_q_and_anneals_to_argmax():
    """dueling.explore_temperature = tau draws the non-random actions from softmax(Q / tau),
    tau annealed linearly to 0 over epsilon_fraction: the frequencies match softmax(Q / tau)
    at the start and softmax(Q / (tau / 2)) halfway, the argmax once annealed, and tau = 0 (the
    default) is the argmax as before."""

    def boltzmann(q, tau):
        return np.exp(q / tau) / np.exp(q / tau).sum()

    world = make_world(failure=np.zeros((10, 10), np.uint8))
    dueling = {"hidden": [8], "replay_size": 100, "epsilon_start": 0.0, "epsilon_end": 0.0}
    cfg = resolve_training(
        {
            "algo": "dueling",
            "episodes": 100,
            "dueling": {**dueling, "epsilon_fraction": 0.4, "explore_temperature": 2.0},
        }
    )
    agent = make_agent(cfg, world, "cpu")
    obs = np.array([0.3, 0.6], dtype=np.float32)
    qs = np.array([-41.0, -40.2, -42.5, -40.0])  # gaps of a cost unit, as trained Q has
    agent.actor = lambda x: torch.tensor(qs[None], dtype=torch.float32)
    for episode, tau in ((0, 2.0), (20, 1.0), (40, 0.0), (90, 0.0)):
        agent.episode = episode
        assert agent.explore_temperature() == pytest.approx(tau)
        counts = np.bincount([agent.explore(obs, 0) for _ in range(4000)], minlength=4) / 4000
        expected = boltzmann(qs, tau) if tau else np.eye(4)[qs.argmax()]
        assert np.abs(counts - expected).max() < 0.03, episode
    assert np.abs(boltzmann(qs, 2.0) - np.eye(4)[qs.argmax()]).max() > 0.2  # cases differ
    plain = make_agent(resolve_training({"algo": "dueling", "dueling": dueling}), world, "cpu")
    assert plain.explore_temperature() == 0.0
    with torch.no_grad():
        best = int(plain.q(plain.tensor(obs[None])).argmax())
    assert {plain.explore(obs, 0) for _ in range(50)} == {best}
    with pytest.raises(BadInputError):
        resolve_training({"algo": "dueling", "dueling": {"explore_temperature": -1.0}})
    short = {**dueling, "explore_temperature": 2.0, "explore_temperature_fraction": 0.1}
    agent = make_agent(
        resolve_training({"algo": "dueling", "episodes": 100, "dueling": short}), world, "cpu"
    )
    for episode, tau in ((0, 2.0), (5, 1.0), (10, 0.0), (20, 0.0)):
        agent.episode = episode  # annealed over its own tenth, not epsilon's 40 %
        assert agent.explore_temperature() == pytest.approx(tau)
    with pytest.raises(BadInputError):
        resolve_training({"algo": "dueling", "dueling": {"explore_temperature_fraction": 1.5}})


def test_failure_cost_prices_each_failure_into_the_robust_cost():
    """robust.failure_cost = lambda stores c + lambda d as the cost Q_C learns; the constraint
    cost d itself is unchanged, and lambda = 0 (the paper) stores c alone."""
    from uavtl_cli.sim.core import UAVBatch

    failure = np.zeros((10, 10), np.uint8)
    failure[2:8, 2:8] = 1
    world = make_world(failure=failure, budget=2)
    stored = {}
    for lam in (0.0, 1.5):
        cfg = resolve_training(
            {
                **SMALL,
                "algo": "robust",
                "n_step": 1,
                "learning_starts": 10_000,
                "robust": {**SMALL["robust"], "failure_cost": lam},
            }
        )
        agent = make_agent(cfg, world, "cpu")
        rng = np.random.default_rng(3)
        batch = UAVBatch(world, 1)
        obs = batch.reset(np.array([[5.0, 5.0]]))[0]
        agent.begin_episode(obs)
        costs, fails = [], []
        while not batch.done[0]:
            o = batch.step(np.array([int(rng.integers(world.n_actions))]))
            nxt = o.observation[0].copy()
            agent.observe(
                obs, 0, o.cost[0], o.constraint_cost[0], o.reward[0], nxt,
                bool(o.terminated[0]), bool(o.truncated[0]),
            )  # fmt: skip
            costs.append(float(o.cost[0]))
            fails.append(float(o.constraint_cost[0]))
            obs = nxt
        n = agent.replay.size
        stored[lam] = (agent.replay.cost[:n].copy(), agent.replay.constraint[:n].copy())
        assert n == len(costs) and sum(fails) > 0  # the flight met failures
    np.testing.assert_allclose(stored[0.0][0], costs)
    np.testing.assert_allclose(stored[1.5][0], np.add(costs, 1.5 * np.asarray(fails)))
    np.testing.assert_array_equal(stored[1.5][1], stored[0.0][1])
    with pytest.raises(BadInputError):
        resolve_training({"robust": {"failure_cost": -1.0}})


def _lattice_moves_to_goal(world, pos_m):
    """Brute force: breadth-first search over the lattice in free space (clipped moves) from
    each move's target to the goal region; the moves needed (n, A)."""
    w = world
    in_goal = lambda q: (  # noqa: E731
        abs(q[0] - w.goal_m[0]) <= w.goal_half_width_m
        and abs(q[1] - w.goal_m[1]) <= w.goal_half_width_m
    )
    out = np.zeros((len(pos_m), len(w.moves)))
    for i, p in enumerate(pos_m):
        for a, move in enumerate(w.moves):
            start = tuple(np.clip(p + w.step_m * move, 0.0, w.area_m - 1e-6))
            frontier, seen, depth = [start], {start}, 0
            while not any(in_goal(q) for q in frontier):
                nxt = []
                for q in frontier:
                    for m in w.moves:
                        r = tuple(np.clip(np.add(q, w.step_m * m), 0.0, w.area_m - 1e-6))
                        if r not in seen:
                            seen.add(r)
                            nxt.append(r)
                frontier, depth = nxt, depth + 1
            out[i, a] = depth
    return out


def test_paper_networks_config_builds_the_papers_networks_and_starts():
    """benchmarks/paper_networks.yaml, the configuration the training-time target is measured
    on, must give the paper's computation per step: Q_C and one Q_D of 64-64-32, Q_C's targets
    uncut, uniform training starts; each of these differs from the shipped default, so a
    changed default cannot silently turn the timed run into the default's."""
    from pathlib import Path

    import yaml

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "paper_networks.yaml"
    paper = resolve_training({**yaml.safe_load(path.read_text()), "algo": "robust"})
    default = resolve_training({"algo": "robust"})
    for key in ("q_hidden", "twin_constraint", "cost_trace_cut"):
        assert paper["robust"][key] != default["robust"][key], key
    # the default is null: 0.3 for a robust run wherever the world holds long missions
    assert paper["long_start_share"] == 0.0 and default["long_start_share"] is None
    paper["robust"]["init_steps"] = 0  # the fit is not what is checked here
    agent = make_agent(paper, make_world(), "cpu")
    widths = [m.out_features for m in agent.q_c.modules() if isinstance(m, torch.nn.Linear)]
    assert widths[:-1] == [64, 64, 32] and widths[-1] == agent.n_actions
    assert agent.network_names == ("q_c", "q_d", "policy") and not hasattr(agent, "q_d2")
    assert agent.cost_trace_cut is None
