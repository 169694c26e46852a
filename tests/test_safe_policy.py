"""The closed-form safe-policy solver against scipy.optimize.linprog."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.optimize import linprog

from uavtl_cli.agents.safe_policy import (
    solve_safe_policy,
    solve_safe_policy_torch,
    stopping_time_value,
)


def _linprog(q_c, q_l, pi_b, eps):
    a = len(q_c)
    res = linprog(
        q_c,
        A_ub=q_l[None, :],
        b_ub=[eps + pi_b @ q_l],
        A_eq=np.ones((1, a)),
        b_eq=[1.0],
        bounds=[(0, None)] * a,
        method="highs",
    )
    return res


def _instances(rng, n, kind):
    a = 4
    q_c = rng.normal(size=(n, a))
    q_l = rng.normal(size=(n, a))
    pi_b = rng.dirichlet(np.ones(a), size=n)
    if kind == "feasible":
        eps = rng.uniform(0.0, 1.0, n)
    elif kind == "tight":
        eps = np.zeros(n)
    elif kind == "infeasible":
        eps = (q_l.min(1) - (pi_b * q_l).sum(1)) - rng.uniform(0.01, 1.0, n)
    elif kind == "ties":
        q_c = rng.integers(-2, 3, (n, a)).astype(float)
        q_l = rng.integers(-2, 3, (n, a)).astype(float)
        eps = rng.integers(-1, 2, n).astype(float) * 0.5
    else:  # mixed signs and scales
        eps = rng.normal(scale=0.5, size=n)
        q_l *= rng.uniform(0.1, 10, (n, 1))
    return q_c, q_l, pi_b, eps


KINDS = ["feasible", "tight", "infeasible", "ties", "mixed"]
# float64 on the CPU takes the compiled row loop; the tensor form serves other devices.
SOLVERS = {"compiled": solve_safe_policy, "tensor": solve_safe_policy_torch}


def _t(x):
    return torch.tensor(x, dtype=torch.float64)


@pytest.mark.slow
@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("kind", KINDS)
def test_against_linprog(kind, solver):
    rng = np.random.default_rng(hash(kind) % 2**32)
    q_c, q_l, pi_b, eps = _instances(rng, 800, kind)
    pi, feasible = SOLVERS[solver](_t(q_c), _t(q_l), _t(pi_b), _t(eps))
    pi, feasible = pi.numpy(), feasible.numpy()
    assert np.allclose(pi.sum(1), 1.0) and (pi >= -1e-12).all()
    n_feasible = 0
    for k in range(len(q_c)):
        res = _linprog(q_c[k], q_l[k], pi_b[k], eps[k])
        assert feasible[k] == (res.status == 0), k
        if res.status == 0:
            n_feasible += 1
            b = eps[k] + pi_b[k] @ q_l[k]
            assert pi[k] @ q_l[k] <= b + 1e-9  # meets the constraint
            assert pi[k] @ q_c[k] == pytest.approx(res.fun, abs=1e-8)  # and is optimal
            assert (pi[k] > 1e-12).sum() <= 2  # mixes at most two actions
        else:
            assert pi[k].argmax() == q_l[k].argmin() and pi[k].max() == 1.0
    if kind == "infeasible":
        assert n_feasible == 0
    elif kind in ("feasible", "tight"):
        assert n_feasible == len(q_c)  # pi_B itself is feasible when eps >= 0


@pytest.mark.parametrize("kind", KINDS)
def test_compiled_and_tensor_forms_agree_exactly(kind):
    """Training's numbers must not depend on the device's solver: the same policy bit for bit,
    ties included (the same enumeration order)."""
    rng = np.random.default_rng(1 + hash(kind) % 2**31)
    q_c, q_l, pi_b, eps = (_t(x) for x in _instances(rng, 2000, kind))
    pi_a, ok_a = solve_safe_policy(q_c, q_l, pi_b, eps)
    pi_b_, ok_b = solve_safe_policy_torch(q_c, q_l, pi_b, eps)
    assert torch.equal(ok_a, ok_b)
    assert torch.equal(pi_a, pi_b_)


def test_single_instance_and_scalar_eps():
    q_c = torch.tensor([[1.0, 0.0, 2.0, 3.0]])
    q_l = torch.tensor([[0.0, 5.0, 0.0, 0.0]])
    pi_b = torch.tensor([[0.25, 0.25, 0.25, 0.25]])
    pi, ok = solve_safe_policy(q_c, q_l, pi_b, 0.0)  # b = 1.25: action 1 may get weight 0.25
    assert ok.item()
    np.testing.assert_allclose(pi.numpy(), [[0.75, 0.25, 0.0, 0.0]])


def test_stopping_time_value():
    q = stopping_time_value(torch.tensor([0, 99, 100, 50]), 100, 0.99).numpy()
    want = [sum(0.99**t for t in range(100 - n)) for n in (0, 99, 100, 50)]
    np.testing.assert_allclose(q, want)
    assert stopping_time_value(3, 10, 1.0).item() == 7.0
