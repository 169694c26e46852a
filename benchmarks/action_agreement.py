"""Where does a robust run's greedy policy leave the optimum of its own objective?

A robust agent learns Q_C of c + lambda x d (``robust.failure_cost``), solves the safe policy
pi* from Q_C and Q_D, distils pi* into pi_hat and flies argmax pi_hat. On the cells it visits
from the standard starts this compares three actions with the exact optimum of the priced
objective (value iteration over the cells, ``uavtl_cli.policies.priced_tree``; at lambda = 1 that
optimum alone reaches about all of the oracle's success and keeps the budget in every city,
so the constraint should have nothing to correct): argmax pi_hat (what it flies), argmin Q_C
(what its cost estimate prefers) and the optimum. Per group of flights (solvable starts it
fails, starts it solves), the share of visited cells where each agrees with the optimum, and
the same on the decisive cells (where the second-best action costs at least one move more),
and the regret of each, Q*(a) - V*, in units of the per-move cost, summed over a flight. pi_hat
far from argmin Q_C where Q_C is right points at the distillation or the constraint; Q_C
wrong points at the cost estimate. On the decisive cells it then tells the cells where argmin
Q_C is right from those where it is wrong by how often the run's replay holds the place and
the optimum's action there, and by Q_C's error at that action: a wrong choice where the optimal
move has seldom or never been tried is a matter of exploration.

    python benchmarks/action_agreement.py --workdir WORKDIR RUN[@best] [RUN ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
from uavtl_cli.policies.oracle import oracle_steps
from uavtl_cli.policies.priced_tree import priced_q

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_runs, runs_parser  # noqa: E402


def visited(trail: list[np.ndarray], steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(positions (m, 2), flight index (m,)) of every position a flight acted from."""
    pos = np.stack(trail[:-1])  # (T, n, 2): where each action was taken
    t = np.arange(len(pos))[:, None]
    acted = t < steps[None, :]
    flight = np.broadcast_to(np.arange(pos.shape[1])[None, :], acted.shape)
    return pos[acted], flight[acted]


def replay_visits(agent, world) -> np.ndarray | None:
    """(A, cells) how often the run's replay (the latest checkpoint's) holds each action taken
    from each cell; None for best.pt, which keeps no replay."""
    size = agent.replay.size
    if size == 0:
        return None
    pos = agent.replay.obs[:size, :2].astype(np.float64) * world.area_m
    ix, iy = world.cell_of(pos[:, 0], pos[:, 1])
    visits = np.zeros((world.n_actions, world.failure.size), dtype=np.int64)
    np.add.at(visits, (agent.replay.action[:size], iy * world.failure.shape[1] + ix), 1)
    return visits


def main() -> None:
    args = runs_parser(__doc__).parse_args()
    for name, agent, world, config in load_runs(args):
        if agent.algo != "robust":
            raise SystemExit(f"error: {name} is not a robust DDQN")
        tc = agent.cfg  # the run's resolved training config
        if tc["observe_time"]:
            raise SystemExit(f"error: {name} sees its clock; this compares position-only policies")
        ev = config["scenario"]["evaluation"]
        starts = evaluation_starts(world, ev["episodes"], ev["seed"])
        solvable = oracle_steps(world, starts) >= 0
        price = float(tc["robust"].get("failure_cost", 0.0))
        q_star = priced_q(world, price, float(tc["discount"]))
        trail: list[np.ndarray] = []
        eps = rollout(agent, world, starts, trajectory=trail)
        pos, flight = visited(trail, eps.steps)
        obs = torch.as_tensor(pos / world.area_m, dtype=torch.float32)
        with torch.no_grad():
            a_pi = agent.policy(obs).argmax(1).numpy()
            q_c_all = agent.cost_q(obs).numpy()
        a_qc = q_c_all.argmin(1)
        ix, iy = world.cell_of(pos[:, 0], pos[:, 1])
        cell = iy * world.failure.shape[1] + ix
        q = q_star[:, cell].T  # (m, A)
        best = q.min(axis=1)
        a_opt = q.argmin(axis=1)
        regret_pi = q[np.arange(len(q)), a_pi] - best
        regret_qc = q[np.arange(len(q)), a_qc] - best
        ordered = np.sort(q, axis=1)
        decisive = ordered[:, 1] - ordered[:, 0] >= world.move_penalty  # a wrong move costs 1+
        unit = world.move_penalty
        visits = replay_visits(agent, world)
        q_c = q_c_all[np.arange(len(q)), a_opt] - best  # Q_C's error at the optimum's action
        print(
            f"{name}: lambda {price:g}; normalised {eps.success.sum() / solvable.sum():.3f}, "
            f"violations {eps.violation.mean():.3f}, timeouts {eps.timeout.mean():.3f}"
        )
        groups = (
            ("solvable starts it fails", solvable & ~eps.success),
            ("starts it solves", eps.success),
        )
        for label, mask in groups:
            cells = mask[flight]
            if not cells.any():
                continue
            n_flights = int(mask.sum())
            print(
                f"  {label} ({n_flights} flights, {int(cells.sum())} moves): "
                f"pi_hat = optimum {np.mean(a_pi[cells] == a_opt[cells]):.3f}, "
                f"argmin Q_C = optimum {np.mean(a_qc[cells] == a_opt[cells]):.3f}, "
                f"pi_hat = argmin Q_C {np.mean(a_pi[cells] == a_qc[cells]):.3f}; where a wrong "
                f"move costs a move or more ({int((cells & decisive).sum())}): pi_hat "
                f"{np.mean(a_pi[cells & decisive] == a_opt[cells & decisive]):.3f}, Q_C "
                f"{np.mean(a_qc[cells & decisive] == a_opt[cells & decisive]):.3f}; regret per "
                f"flight (moves): pi_hat {regret_pi[cells].sum() / unit / n_flights:.2f}, "
                f"argmin Q_C {regret_qc[cells].sum() / unit / n_flights:.2f}"
            )
            if visits is None:
                continue
            for verdict, right in (("right", True), ("wrong", False)):
                m = cells & decisive & ((a_qc == a_opt) == right)
                if m.any():
                    print(
                        f"    decisive, Q_C {verdict} ({int(m.sum())}): replay visits of the "
                        f"place {np.median(visits[:, cell[m]].sum(0)):.0f}, of the optimum's "
                        f"action {np.median(visits[a_opt[m], cell[m]]):.0f} (never: "
                        f"{np.mean(visits[a_opt[m], cell[m]] == 0):.2f}); Q_C - Q* there "
                        f"{np.median(q_c[m]):+.2f} (medians)"
                    )


if __name__ == "__main__":
    main()
