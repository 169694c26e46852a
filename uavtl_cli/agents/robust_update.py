"""The robust DDQN update as the paper writes it (section III-C, appendix A; Chow et al. 2018).

Per training step:

1. act by sampling from pi_hat(.|s);
2. store (s, a, c, d, s') in the n-step window; the episode's eps' travels with it:
       eps' = (d_th - pi_B(.|s0)^T Q_D(s0, .)) / Q_T(0),   Q_T(n) = sum_{t=0}^{N_max-n-1} alpha^t;
3. from a prioritised minibatch, bootstrap under the safe policy at s' (online nets choose,
   target nets evaluate, as in double Q-learning):
       pi*(.|s') = argmin_pi pi^T Q_C(s')  s.t. (pi - pi_B(.|s'))^T Q_L(s') <= eps',
       Q_L = Q_D + eps' Q_T  (Q_T does not depend on the action, so it cancels in the constraint),
       y_c = c_{n:n+N1} + alpha^k pi*(s')^T Q_C^-(s'),  y_d likewise with d and Q_D^-;
4. minimise the importance-weighted squared TD errors of Q_C and Q_D; the new priority of a
   sample is |delta_c| + |delta_d|, windowed by the replay (eta max + (1 - eta) mean);
5. distil pi*(.|s) into pi_hat by cross-entropy, KL(pi* || pi_hat) (the paper's reverse KL is
   infinite where pi* is zero).

Each function is one equation, on tensors of a minibatch, with no state, cited by its label in
the paper's LaTeX source (section III-C): the agent
(``robust.py``) draws the batch, runs the networks and calls these in order. Notation: c and d
are the stored n-step sums of the cost and of the failures, ``keep`` is alpha^k (1 - done) of the
row (the discount of its bootstrap, 0 where the flight ended), eps' is the episode's slack.
"""

from __future__ import annotations

import torch

from uavtl_cli.agents.safe_policy import solve_safe_policy


def safe_policy(
    q_cost: torch.Tensor, q_constraint: torch.Tensor, baseline: torch.Tensor, slack: torch.Tensor
) -> torch.Tensor:
    """pi*(.|s) = argmin_pi pi^T Q_C(s) s.t. (pi - pi_B(.|s))^T Q_L(s) <= eps' (``eq:LP_Lyap``),
    with Q_L = Q_D + eps' Q_T (``eq:stateActionLyapunovfunction``); Q_T does not depend on the
    action, so it cancels and the constraint is solved on Q_D. Exact, row by row, in float64;
    an infeasible row falls back to argmin_a Q_D."""
    pi, _ = solve_safe_policy(q_cost.double(), q_constraint.double(), baseline, slack)
    return pi


def bootstrap_targets(
    cost: torch.Tensor,
    constraint: torch.Tensor,
    keep_cost: torch.Tensor,
    keep_constraint: torch.Tensor,
    pi_next: torch.Tensor,
    q_cost_next_target: torch.Tensor,
    q_constraint_next_target: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """y_c = c_{n:n+N1} + alpha^k pi*(s')^T Q_C^-(s') (``eq:targetValue``) and y_d likewise with
    d and Q_D^- (``eq:targetValue_constraint``), c and d the stored n-step sums (``eq:C_Nstep``,
    ``eq:D_Nstep``): the safe policy at s' from the online networks, valued by the target
    networks, as in double Q-learning (``eq:actionEvaluation``)."""
    y_cost = cost + keep_cost * (pi_next * q_cost_next_target).sum(1)
    y_constraint = constraint + keep_constraint * (pi_next * q_constraint_next_target).sum(1)
    return y_cost, y_constraint


def td_error(target: torch.Tensor, q: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """delta = y - Q(s, a) for the taken actions."""
    return target - q.gather(1, action[:, None])[:, 0]


def q_loss(
    weight: torch.Tensor, delta_cost: torch.Tensor, deltas_constraint: tuple[torch.Tensor, ...]
) -> torch.Tensor:
    """mean_i w_i (delta_c,i^2 + sum_j delta_d,i^(j)2): the prioritised squared Bellman residuals
    of Q_C and of each Q_D network (one, or the twins) in one loss (``eq:LossQ_C`` +
    ``eq:LossQ_D``), with Schaul et al.'s importance weights w for the priorities' bias."""
    squared = deltas_constraint[0] ** 2
    for delta in deltas_constraint[1:]:
        squared = squared + delta**2
    return (weight * (delta_cost**2 + squared)).mean()


def priorities(
    delta_cost: torch.Tensor, deltas_constraint: tuple[torch.Tensor, ...]
) -> torch.Tensor:
    """|delta_c| + |delta_d| per row, the twins' |delta_d| averaged: the replay's new TD errors,
    which it windows into the sampling priority eta max + (1 - eta) mean (``eq:priority``)."""
    td_constraint = deltas_constraint[0].abs()
    if len(deltas_constraint) == 2:
        td_constraint = 0.5 * (td_constraint + deltas_constraint[1].abs())
    return (delta_cost.abs() + td_constraint).detach()
