"""Cost targets cut where the behaviour left the cost-greedy policy (``robust.cost_trace_cut``).

An n-step target sums the costs of the moves the behaviour made after the first one, so it
values the first move followed by the behaviour's continuation, not by the policy being
learnt (Sutton and Barto 2018, section 7.3; the uncorrected n-step returns of Rainbow). Where
the behaviour keeps to an old route, a better first move is valued with the old route after
it, which is what the small map's analysis found holding a detour back
(docs/experiments/small-map.md). Watkins's Q(lambda) cuts the return at the first move that is not
the greedy one and bootstraps there; this does the same for Q_C within each stored window: at the
first place s_{t+k} (1 <= k < N1) where the move made costs more than ``tolerance`` above the
cheapest by the online Q_C, the target becomes

    y_c = sum_{i<k} alpha^i c_{t+i} + alpha^k Q_C^-(s_{t+k}, argmin_a Q_C(s_{t+k}, a)),

the online network choosing and the target network valuing the move, as the double-Q
bootstrap does at the window's end. The tolerance keeps ties (two moves of one free-space
cost, north or east) from cutting. Q_D keeps its whole window: it values what is flown, and
shorter Q_D targets learnt the budget too late (docs/training.md, three-step targets).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from uavtl_cli.agents.replay import Continuations


@dataclass
class CostCut:
    """The rows whose cost target is cut, and what their target is made of."""

    rows: np.ndarray  # indices into the batch
    steps: np.ndarray  # k, the moves summed before the bootstrap
    cost: np.ndarray  # sum_{i<k} alpha^i c_{t+i}
    obs: np.ndarray  # s_{t+k}, where the target bootstraps
    action: np.ndarray  # argmin_a Q_C(s_{t+k}, a), the online network's choice


def find_cost_cuts(
    cont: Continuations,
    cost_q: Callable[[np.ndarray], torch.Tensor],
    tolerance: float,
    discount: float,
) -> CostCut:
    """The first move of each window (after its first) that is more than ``tolerance`` worse
    than the cost-greedy one by ``cost_q`` (the online Q_C at observations), and the cut
    target's parts. Rows with no such move keep their stored n-step target."""
    valid = cont.valid
    if not valid.any():
        return _no_cut()
    with torch.no_grad():
        q = cost_q(cont.obs[valid]).double().cpu().numpy()
    taken = q[np.arange(len(q)), cont.action[valid]]
    worse = np.zeros(valid.shape, dtype=bool)
    worse[valid] = taken - q.min(axis=1) > tolerance
    greedy = np.zeros(valid.shape, dtype=np.int64)
    greedy[valid] = q.argmin(axis=1)
    rows = np.flatnonzero(worse.any(axis=1))
    if rows.size == 0:
        return _no_cut()
    slot = worse[rows].argmax(axis=1)  # the first worse move: offset slot + 1 = k
    steps = slot + 1
    n_after = valid.shape[1]
    powers = discount ** np.arange(1, n_after + 1)  # alpha^i for i = 1 .. N1 - 1
    before = np.arange(n_after)[None, :] < slot[:, None]  # the moves t+1 .. t+k-1
    cost = cont.first_cost[rows] + (before * powers[None, :] * cont.cost[rows]).sum(axis=1)
    return CostCut(
        rows=rows,
        steps=steps,
        cost=cost,
        obs=cont.obs[rows, slot],
        action=greedy[rows, slot],
    )


def _no_cut() -> CostCut:
    empty = np.zeros(0, np.int64)
    return CostCut(empty, empty, np.zeros(0), np.zeros((0, 0), np.float32), empty)
