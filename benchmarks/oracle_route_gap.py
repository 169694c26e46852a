"""On the long missions a robust run fails, how does its route differ from the oracle's?

The oracle flies the fewest steps that keep the failures within the budget, so on a long mission
it spends the budget where that saves moves. A robust agent with the failures priced in Q_C
(``robust.failure_cost``) trades failures against moves, and an agent that sees only its
position cannot tell that the time limit is near. On the solvable standard starts of at least
``--min-steps`` oracle steps that the run fails, this prints the failures of both, how often the
run's first move is the oracle's, the discounted cost (moves plus lambda x failures, the run's
own objective) each flight really pays, and how far the run's Q_C overrates the oracle's route
(Q_C of the oracle's move minus the cost-to-go the oracle then pays, over the first half of its
path): a run that overrates the oracle's route by more than the two routes differ has never
learnt what that route costs, which is a matter of exploration, not of the objective.

    python benchmarks/oracle_route_gap.py --workdir WORKDIR --run RUN [--min-steps 80]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

from uavtl_cli.evaluation.rollout import evaluation_starts
from uavtl_cli.policies.oracle import OraclePolicy, oracle_steps
from uavtl_cli.seeding import rng_for
from uavtl_cli.sim.core import UAVBatch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_run, run_parser  # noqa: E402


def fly(policy, world, starts: np.ndarray, failure_cost: float):
    """The batch after the flights, positions (T + 1, n, 2), costs c + lambda d and actions
    (T, n; -1 once done) of every step."""
    batch = UAVBatch(world, len(starts))
    obs = batch.reset(starts)
    policy.reset(world, starts, rng_for(0, "bench.oracle_route_gap"))
    positions, costs, actions = [batch.positions().copy()], [], []
    while not batch.done.all():
        alive = ~batch.done
        a = policy.act(obs, batch)
        out = batch.step(a)
        costs.append(np.where(alive, out.cost + failure_cost * out.constraint_cost, 0.0))
        actions.append(np.where(alive, a, -1))
        positions.append(batch.positions().copy())
        obs = out.observation
    return batch, np.array(positions), np.array(costs), np.array(actions)


def main() -> None:
    ap = run_parser(__doc__)
    ap.add_argument("--min-steps", type=int, default=80)
    args = ap.parse_args()
    agent, world, config = load_run(args, robust=True)
    ev = config["scenario"]["evaluation"]
    starts = evaluation_starts(world, ev["episodes"], ev["seed"])
    best = oracle_steps(world, starts)
    gamma, lam = agent.cfg["discount"], agent.switches.failure_cost
    run_b, _, run_c, run_a = fly(agent, world, starts, lam)
    orc_b, orc_p, orc_c, orc_a = fly(OraclePolicy(), world, starts, lam)
    long = best >= args.min_steps
    failed = np.flatnonzero(long & ~run_b.success)
    print(
        f"{args.run} ({args.checkpoint}): {world.env}/{world.band}, lambda = {lam:g}; "
        f"{len(failed)} of the {long.sum()} solvable standard starts of >= {args.min_steps} "
        "oracle steps failed"
    )
    if not len(failed):
        return
    disc = gamma ** np.arange(run_c.shape[0])[:, None]
    paid_run = (run_c * disc).sum(0)
    paid_orc = (orc_c * gamma ** np.arange(orc_c.shape[0])[:, None]).sum(0)
    with torch.no_grad():
        q0 = agent.cost_q(agent.tensor(agent.features(starts / world.area_m, 0))).numpy()
    overrate = []
    for i in failed:
        n = orc_b.steps[i]
        o = agent.tensor(agent.features(orc_p[:n, i] / world.area_m, np.arange(n)))
        with torch.no_grad():
            q = agent.cost_q(o).numpy()[np.arange(n), orc_a[:n, i]]
        to_go = np.array([(orc_c[t:n, i] * gamma ** np.arange(n - t)).sum() for t in range(n)])
        overrate.append((q - to_go)[: max(n // 2, 1)].mean())
    f = failed
    print(
        f"  failures: run {run_b.failures[f].mean():.2f} (timeouts "
        f"{(~run_b.reached_goal[f]).mean():.2f}), oracle {orc_b.failures[f].mean():.2f} "
        f"of the budget {world.failure_budget}"
    )
    print(f"  first move the oracle's: {(run_a[0, f] == orc_a[0, f]).mean():.2f}")
    print(
        f"  Q_C at the start: the run's move {q0[f, run_a[0, f]].mean():.1f}, the oracle's "
        f"{q0[f, orc_a[0, f]].mean():.1f}; discounted cost paid: run {paid_run[f].mean():.1f} "
        f"(cut off at the time limit), oracle {paid_orc[f].mean():.1f}"
    )
    print(f"  Q_C overrates the oracle's route by {np.mean(overrate):.1f} (first half of its path)")


if __name__ == "__main__":
    main()
