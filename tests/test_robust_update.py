"""One robust DDQN update against its definition (docs/model.md, section 9), with the safe policy
from ``scipy.optimize.linprog`` rather than the agent's closed-form solver.

For a fixed minibatch: pi*(.|s') = argmin_pi pi^T Q_C(s') s.t. (pi - pi_B(.|s'))^T Q_D(s') <=
eps', the online networks choosing; y_c = c + alpha^k (1 - done) pi*(s')^T Q_C^-(s'), y_d
likewise with d, Q_D^- and alpha_d^k; the Q loss is the importance-weighted sum of the two
squared TD errors; the new priority is |delta_c| + |delta_d|; and the policy is distilled
towards pi*(.|s) by cross-entropy.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.optimize import linprog

from tests.worlds import make_world
from uavtl_cli.agents.replay import Batch
from uavtl_cli.config.training import resolve_training
from uavtl_cli.training.loop import make_agent


def _agent():
    cfg = resolve_training(
        {
            "algo": "robust",
            "batch_size": 6,
            "policy_process": False,
            "position_octaves": 1,
            "robust": {
                "q_hidden": [16, 8],
                "policy_hidden": [16, 8],
                "init_steps": 0,
                "replay_size": 100,
                "q_c_residual": False,  # Q_C is the network alone
                "cost_trace_cut": None,  # the stored n-step targets, uncut
                "twin_constraint": False,  # one Q_D
                "q_lr": 1e-3,
                "policy_lr": 1e-3,
            },
        }
    )
    agent = make_agent(cfg, make_world(), "cpu")
    with torch.no_grad():  # target networks that differ from the online ones
        for net in (agent.q_c_target, agent.q_d_target, agent.policy_target):
            for p in net.parameters():
                p.add_(0.3 * torch.randn_like(p))
    return agent


def _batch(rng) -> Batch:
    n = 6
    return Batch(
        idx=np.arange(n),
        obs=rng.random((n, 2)).astype(np.float32),
        action=np.array([0, 1, 2, 3, 1, 2]),
        cost=rng.uniform(1.0, 5.0, n),
        constraint=rng.integers(0, 3, n).astype(float),
        reward=np.zeros(n),
        next_obs=rng.random((n, 2)).astype(np.float32),
        done=np.array([0.0, 1.0, 0.0, 0.0, 1.0, 0.0]),  # rows 1 and 4 reached the goal
        discount=0.99 ** np.array([10, 3, 10, 7, 1, 10], dtype=float),
        slack=np.array([0.0, 0.02, 0.05, 0.1, 0.5, 0.01]),
        weight=np.array([1.0, 0.5, 0.25, 1.0, 0.8, 0.6]),
        discount_d=np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0]),
    )


def _safe_policy_by_lp(q_c, q_d, pi_b, eps):
    """The LP itself, row by row (rows are feasible: eps >= 0 admits pi = pi_B)."""
    out = np.empty_like(q_c)
    for i in range(len(q_c)):
        res = linprog(
            q_c[i],
            A_ub=q_d[i][None],
            b_ub=[eps[i] + pi_b[i] @ q_d[i]],
            A_eq=np.ones((1, q_c.shape[1])),
            b_eq=[1.0],
            bounds=[(0, None)] * q_c.shape[1],
            method="highs",
        )
        assert res.status == 0
        out[i] = res.x
    return out


def test_one_update_matches_the_definition_with_an_lp_safe_policy():
    torch.manual_seed(4)
    agent = _agent()
    b = _batch(np.random.default_rng(5))
    s, s2 = torch.as_tensor(b.obs), torch.as_tensor(b.next_obs)
    with torch.no_grad():
        q_c_s, q_d_s = agent.q_c(s).double().numpy(), agent.q_d(s).double().numpy()
        q_c_s2, q_d_s2 = agent.q_c(s2).double().numpy(), agent.q_d(s2).double().numpy()
        q_c_tgt, q_d_tgt = agent.q_c_target(s2).double().numpy(), agent.q_d_target(s2).double()
        pi_b_s = agent.policy_target.probs(s).double().numpy()
        pi_b_s2 = agent.policy_target.probs(s2).double().numpy()
        logp_s = torch.log_softmax(agent.policy(s), 1).double().numpy()
    pi_next = _safe_policy_by_lp(q_c_s2, q_d_s2, pi_b_s2, b.slack)
    pi_here = _safe_policy_by_lp(q_c_s, q_d_s, pi_b_s, b.slack)
    # the LP is not the baseline everywhere: the test can tell pi* from pi_B
    assert np.abs(pi_next - pi_b_s2).max() > 0.1
    rows = np.arange(6)
    keep = b.discount * (1.0 - b.done)
    y_c = b.cost + keep * (pi_next * q_c_tgt).sum(1)
    y_d = b.constraint + b.discount_d * (1.0 - b.done) * (pi_next * q_d_tgt.numpy()).sum(1)
    delta_c = y_c - q_c_s[rows, b.action]
    delta_d = y_d - q_d_s[rows, b.action]
    want_loss = np.mean(b.weight * (delta_c**2 + delta_d**2))
    want_distillation = -np.mean((pi_here * logp_s).sum(1))

    seen = {}
    agent.replay.sample = lambda *args: b
    agent.replay.update_td = lambda idx, td: seen.update(idx=idx, td=td)
    out = agent.learn()
    assert out["q_loss"] == pytest.approx(want_loss, rel=1e-5)
    np.testing.assert_array_equal(seen["idx"], b.idx)
    np.testing.assert_allclose(seen["td"], np.abs(delta_c) + np.abs(delta_d), rtol=1e-5)
    # the policy step's loss: the cross-entropy of pi_hat(.|s) against pi*(.|s)
    assert agent.latest_policy_loss() == pytest.approx(want_distillation, rel=1e-4)
