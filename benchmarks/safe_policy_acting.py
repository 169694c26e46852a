"""Does the robust agent break the budget because its policy network lags the safe policy?

The robust agent acts greedily with its distilled policy pi_hat. Chow et al.'s SDQN acts with
the safe policy pi* itself, solved at every state from Q_C and Q_D. This evaluates a trained run
on the standard starts both ways, and with pi* under tighter budgets (budget_scale x d_th in
eps' at evaluation only): if the violations came from distillation lag, pi* would cut them; if
they came from Q_D rating risky paths as safe, neither acting with pi* nor a tighter budget
helps much. It also splits the violations into starts the oracle can solve within the budget
and starts it cannot, and acts with pi_hat drawn rather than argmax (``--draws`` seeds); the
timeouts column counts the timed-out flights that revisit a cell.

    python benchmarks/safe_policy_acting.py --workdir WORKDIR --run RUN [--checkpoint latest|best]
        [--scales 1.0 0.85 0.7 0.5] [--draws 2]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

from uavtl_cli.agents.safe_policy import solve_safe_policy
from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
from uavtl_cli.policies.base import Policy
from uavtl_cli.policies.oracle import oracle_steps

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_run, run_parser  # noqa: E402


class SafePolicyGreedy(Policy):
    """argmax_a pi*(a|s), with the episode's eps' from pi_B and Q_D at the start (as in
    training) and the budget scaled by ``budget_scale``."""

    def __init__(self, agent, budget_scale: float) -> None:
        self.agent, self.budget_scale = agent, budget_scale
        self.name = f"pi* x{budget_scale:g}"
        self.eps = torch.zeros(0, dtype=torch.float64)

    def reset(self, world, starts: np.ndarray, rng: np.random.Generator) -> None:
        a = self.agent
        d0 = a.baseline_failures(a.tensor(a.features(starts / world.area_m, 0)))
        self.eps = a.start_eps(d0, self.budget_scale)

    def act(self, obs: np.ndarray, batch) -> np.ndarray:
        a = self.agent
        o = a.tensor(a.features(obs, batch.steps))
        with torch.no_grad():
            pi, _ = solve_safe_policy(
                a.cost_q(o).double(),
                a.constraint_q(a.q_d.encode(o)).double(),
                a.policy_target.probs(o).double(),
                self.eps,
            )
        return pi.argmax(1).numpy()


class SampledPiHat(Policy):
    """Actions drawn from pi_hat (the training behaviour) with a seeded generator, against
    the greedy argmax: tells whether the timeouts come from the greedy extraction."""

    def __init__(self, agent, seed: int) -> None:
        self.agent, self.seed = agent, seed
        self.name = f"pi_hat drawn ({seed})"
        self.rng = np.random.default_rng(seed)

    def reset(self, world, starts: np.ndarray, rng: np.random.Generator) -> None:
        self.rng = np.random.default_rng(self.seed)

    def act(self, obs: np.ndarray, batch) -> np.ndarray:
        a = self.agent
        with torch.no_grad():
            p = a.policy.probs(a.tensor(a.features(obs, batch.steps))).double().numpy()
        u = self.rng.random((len(p), 1))
        return np.minimum((p.cumsum(axis=1) < u).sum(axis=1), p.shape[1] - 1)


def cycling(trajectory: list[np.ndarray], timeout: np.ndarray, step_m: float) -> int:
    """Timeouts whose flight revisits a lattice cell (for a deterministic position-only policy
    that is a cycle it never leaves) rather than 100 moves along distinct cells."""
    cells = np.round(np.array(trajectory) / step_m).astype(np.int64)  # (T + 1, n, 2)
    return sum(
        len({tuple(c) for c in cells[:, i]}) < cells.shape[0] for i in np.flatnonzero(timeout)
    )


def main() -> None:
    ap = run_parser(__doc__)
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0, 0.85, 0.7, 0.5])
    ap.add_argument("--draws", type=int, default=2, help="seeds of pi_hat drawn, not argmax")
    args = ap.parse_args()
    agent, world, config = load_run(args, robust=True)
    ev = config["scenario"]["evaluation"]
    starts = evaluation_starts(world, ev["episodes"], ev["seed"])
    solvable = oracle_steps(world, starts) >= 0
    oracle_rate = solvable.mean()
    where = f"{world.env}/{world.band}, {len(starts)} standard starts"
    print(f"{args.run} ({args.checkpoint}): {where}")
    print(
        "policy              normalised  violations  timeouts (revisiting a cell)  "
        "violations on solvable / unsolvable"
    )
    policies = [agent] + [SafePolicyGreedy(agent, s) for s in args.scales]
    policies += [SampledPiHat(agent, seed) for seed in range(args.draws)]
    for policy in policies:
        trajectory: list[np.ndarray] = []
        e = rollout(policy, world, starts, ev["seed"], trajectory=trajectory)
        label = "pi_hat" if policy is agent else policy.name
        print(
            f"{label:18s}  {e.success.mean() / oracle_rate:10.3f}  {e.violation.mean():10.3f}  "
            f"{e.timeout.mean():8.3f} ({cycling(trajectory, e.timeout, world.step_m):3d})"
            f"{'':15s}  {e.violation[solvable].sum():4d} / {e.violation[~solvable].sum():d}"
        )


if __name__ == "__main__":
    main()
