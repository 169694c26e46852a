"""The per-state safe policy of the Lyapunov method, solved exactly and batched in torch.

    pi*(.|s) = argmin_pi  pi^T q_c   s.t.  (pi - pi_B)^T q_l <= eps',  pi in the simplex

is a linear program with one inequality over the simplex, so an optimum sits on a vertex of
{simplex} cut by one half-space: either a single action a with q_l[a] <= b, or a mix of two
actions i, j with q_l[i] <= b < q_l[j] that meets the constraint with equality, where
b = eps' + pi_B^T q_l. Enumerating all singletons and pairs (16 for 4 actions) gives the exact
optimum. When no action satisfies q_l[a] <= b the program is infeasible and the fallback is the
one-hot policy on argmin_a q_l (spec 9).
"""

from __future__ import annotations

import torch


def solve_safe_policy(
    q_c: torch.Tensor, q_l: torch.Tensor, pi_b: torch.Tensor, eps: torch.Tensor | float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Batched exact solution. Shapes: q_c, q_l, pi_b (B, A); eps scalar or (B,).

    Returns (pi_star (B, A), feasible (B,) bool)."""
    eps = torch.as_tensor(eps, dtype=q_c.dtype, device=q_c.device)
    if eps.dim() == 0:
        eps = eps.expand(q_c.shape[0])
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
