"""The per-state safe policy of the Lyapunov method, solved exactly and batched in torch.

    pi*(.|s) = argmin_pi  pi^T q_c   s.t.  (pi - pi_B)^T q_l <= eps',  pi in the simplex

is a linear program with one inequality over the simplex, so an optimum sits on a vertex of
{simplex} cut by one half-space: either a single action a with q_l[a] <= b, or a mix of two
actions i, j with q_l[i] <= b < q_l[j] that meets the constraint with equality, where
b = eps' + pi_B^T q_l. Enumerating all singletons and pairs (16 for 4 actions) gives the exact
optimum. When no action satisfies q_l[a] <= b the program is infeasible and the fallback is the
one-hot policy on argmin_a q_l (docs/model.md, section 9).
"""

from __future__ import annotations

import numba
import numpy as np
import torch


def solve_safe_policy(
    q_c: torch.Tensor, q_l: torch.Tensor, pi_b: torch.Tensor, eps: torch.Tensor | float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Batched exact solution. Shapes: q_c, q_l, pi_b (B, A); eps scalar or (B,).

    Returns (pi_star (B, A), feasible (B,) bool). On the CPU the rows are solved by a compiled
    loop (one call instead of some 40 small tensor operations: a robust update solves 64 rows
    per step), elsewhere by the batched tensor form; both give the same policy."""
    eps = torch.as_tensor(eps, dtype=q_c.dtype, device=q_c.device)
    if eps.dim() == 0:
        eps = eps.expand(q_c.shape[0])
    if q_c.device.type == "cpu" and q_c.dtype == torch.float64:
        pi, feasible = _solve_rows(_as_f64(q_c), _as_f64(q_l), _as_f64(pi_b), _as_f64(eps))
        return torch.from_numpy(pi), torch.from_numpy(feasible)
    return solve_safe_policy_torch(q_c, q_l, pi_b, eps)


def _as_f64(t: torch.Tensor) -> np.ndarray:
    return np.ascontiguousarray(t.detach().numpy(), dtype=np.float64)


@numba.njit(cache=True)
def _solve_rows(
    q_c: np.ndarray, q_l: np.ndarray, pi_b: np.ndarray, eps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Row by row, the same enumeration (and the same tie order) as the tensor form."""
    n_rows, n_act = q_c.shape
    pi = np.zeros((n_rows, n_act))
    feasible = np.zeros(n_rows, dtype=np.bool_)
    slack = np.empty(n_act)
    ok = np.empty(n_act, dtype=np.bool_)
    for r in range(n_rows):
        b = eps[r]
        acc = 0.0
        for a in range(n_act):
            acc += pi_b[r, a] * q_l[r, a]
        b += acc
        tol = 1e-9 * (1.0 + abs(b))
        any_ok = False
        for a in range(n_act):
            slack[a] = b - q_l[r, a]
            ok[a] = slack[a] >= -tol
            any_ok = any_ok or ok[a]
        feasible[r] = any_ok
        if not any_ok:  # the fallback of docs/model.md, section 9: argmin_a q_l (first minimum)
            best = 0
            for a in range(1, n_act):
                if q_l[r, a] < q_l[r, best]:
                    best = a
            pi[r, best] = 1.0
            continue
        best_single, a_single = np.inf, 0
        for a in range(n_act):
            if ok[a] and q_c[r, a] < best_single:
                best_single, a_single = q_c[r, a], a
        best_pair, p_i, p_j, p_w = np.inf, 0, 0, 0.0
        for i in range(n_act):
            if not ok[i]:
                continue
            for j in range(n_act):
                if ok[j]:
                    continue
                w = max(slack[i], 0.0) / max(q_l[r, j] - q_l[r, i], 1e-12)
                w = min(max(w, 0.0), 1.0)
                val = q_c[r, i] + w * (q_c[r, j] - q_c[r, i])
                if val < best_pair:
                    best_pair, p_i, p_j, p_w = val, i, j, w
        if best_pair < best_single:
            pi[r, p_i] = 1.0 - p_w
            pi[r, p_j] += p_w
        else:
            pi[r, a_single] = 1.0
    return pi, feasible


def solve_safe_policy_torch(
    q_c: torch.Tensor, q_l: torch.Tensor, pi_b: torch.Tensor, eps: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The batched tensor form (any device); ``eps`` of shape (B,)."""
    b = eps + (pi_b * q_l).sum(dim=1)  # (B,)
    slack = b[:, None] - q_l  # >= 0 where an action alone is feasible
    # A feasibility tolerance like an LP solver's, so ties at the boundary count as feasible.
    tol = 1e-9 * (1.0 + b.abs())[:, None]
    ok = slack >= -tol  # (B, A)
    feasible = ok.any(dim=1)
    n_act = q_c.shape[1]
    inf = torch.tensor(float("inf"), dtype=q_c.dtype, device=q_c.device)

    # Singletons: value q_c[a] where feasible.
    single = torch.where(ok, q_c, inf)  # (B, A)
    # Pairs (i feasible, j infeasible): weight on j makes the constraint tight.
    qi, qj = q_l[:, :, None], q_l[:, None, :]
    w_j = torch.where(
        ok[:, :, None] & ~ok[:, None, :],
        slack[:, :, None].clamp_min(0.0) / (qj - qi).clamp_min(1e-12),
        torch.zeros((), dtype=q_c.dtype),
    )
    w_j = w_j.clamp(0.0, 1.0)
    pair_val = q_c[:, :, None] + w_j * (q_c[:, None, :] - q_c[:, :, None])
    pair_val = torch.where(ok[:, :, None] & ~ok[:, None, :], pair_val, inf)  # (B, A, A)

    best_single, a_single = single.min(dim=1)
    best_pair, flat = pair_val.reshape(q_c.shape[0], -1).min(dim=1)
    use_pair = best_pair < best_single
    pi_i, pi_j = flat // n_act, flat % n_act
    rows = torch.arange(q_c.shape[0], device=q_c.device)

    pi = torch.zeros_like(q_c)
    pi[rows, a_single] = 1.0
    w = w_j.reshape(q_c.shape[0], -1)[rows, flat]
    pair_pi = torch.zeros_like(q_c)
    pair_pi[rows, pi_i] = 1.0 - w
    pair_pi[rows, pi_j] += w
    pi = torch.where(use_pair[:, None], pair_pi, pi)

    fallback = torch.zeros_like(q_c)
    fallback[rows, q_l.argmin(dim=1)] = 1.0
    pi = torch.where(feasible[:, None], pi, fallback)
    return pi, feasible


def stopping_time_value(step: torch.Tensor | int, max_steps: int, discount: float) -> torch.Tensor:
    """Q_T(n) = sum_{t=0}^{N_max - n - 1} alpha^t = (1 - alpha^(N_max - n)) / (1 - alpha)."""
    remaining = (max_steps - torch.as_tensor(step, dtype=torch.float64)).clamp_min(0.0)
    if discount == 1.0:
        return remaining
    return (1.0 - discount**remaining) / (1.0 - discount)
