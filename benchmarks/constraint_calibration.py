"""Is the robust agent's constraint estimate right, and does it bound what the budget counts?

For a trained robust run: Q_D(s0) under the baseline policy pi_B (what eps' is computed from)
against the failures the agent's own rollouts really collect from the same starts, discounted as
Q_D discounts them and undiscounted as the per-episode budget d_th counts them.

Why: the 5000-episode robust runs broke the budget in 30-45 % of the evaluation episodes while
eps' stayed positive (the agent believed it had slack). This tells an estimation error in Q_D
(the two Q_D columns disagree) from a constraint that bounds the wrong quantity (Q_D matches
the discounted sum, but the undiscounted count is larger).

It groups the starts by the agent's own Q_D(s0) (which starts break the budget: those near
it, or those Q_D underrates), and dissects the greedy policy's timeouts: how many end in a
two-cell oscillation, and in what share of their steps the safe-policy LP is infeasible (so
the fallback argmin_a Q_D acts).

With ``--reference RUN`` (another run of the same city and band, e.g. a scratch learner next
to a transferred one) it also flies the reference's greedy policy from the starts where the
run breaks the budget: a run whose Q_D(s0) there already exceeds the budget, while the
reference flies them within it, is calibrated but locked into a route (it knows its route
breaks the budget and has not found the other), not misled by its estimate.

    python benchmarks/constraint_calibration.py --workdir WORKDIR --run RUN [--starts 400]
        [--checkpoint latest|best] [--reference RUN] [--band sub6|mmwave]
"""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import numpy as np
import torch
from scipy.stats import spearmanr

from uavtl_cli.agents.safe_policy import solve_safe_policy
from uavtl_cli.seeding import rng_for
from uavtl_cli.sim.core import UAVBatch
from uavtl_cli.sim.world import sample_starts

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_run, loop_share, run_parser  # noqa: E402


def rollout_failures(agent, world, starts, gamma_d: float, sample: bool, rng) -> dict:
    """Failures per episode of the agent's policy (greedy or sampled), discounted and not."""
    batch = UAVBatch(world, len(starts))
    obs = batch.reset(starts)
    discounted = np.zeros(len(starts))
    t = 0
    while not batch.done.all():
        with torch.no_grad():
            x = torch.as_tensor(agent.features(obs, batch.steps), dtype=torch.float32)
            p = agent.policy.probs(x).double().numpy()
        if sample:
            u = rng.random((len(p), 1))
            action = np.minimum((u > p.cumsum(1)).sum(1), p.shape[1] - 1)
        else:
            action = p.argmax(1)
        alive = ~batch.done
        out = batch.step(action)
        discounted += alive * gamma_d**t * out.constraint_cost
        obs = out.observation
        t += 1
    return {
        "per_start": batch.failures.astype(float),
        "per_start_violation": batch.failures > world.failure_budget,
        "discounted": discounted.mean(),
        "counted": batch.failures.mean(),
        "violations": float((batch.failures > world.failure_budget).mean()),
        "success": float(batch.success.mean()),
    }


def dissect_timeouts(agent, world, starts, eps: np.ndarray) -> dict:
    """Greedy rollouts: timeouts, two-cell oscillations among them, infeasible-LP step shares."""
    batch = UAVBatch(world, len(starts))
    obs = batch.reset(starts)
    eps_t = torch.as_tensor(eps, dtype=torch.float64)
    infeasible = np.zeros(len(starts))
    recent = [batch.positions().copy()]
    while not batch.done.all():
        o = torch.as_tensor(agent.features(obs, batch.steps), dtype=torch.float32)
        with torch.no_grad():
            pi_b = agent.policy_target.probs(o).double()
            _, feasible = solve_safe_policy(
                agent.cost_q(o).double(),
                agent.constraint_q(agent.q_d.encode(o)).double(),
                pi_b,
                eps_t,
            )
            action = agent.policy(o).argmax(1).numpy()
        infeasible += ~batch.done * ~feasible.numpy()
        obs = batch.step(action).observation
        recent = [*recent[-39:], batch.positions().copy()]
    timeout = ~batch.reached_goal
    steps = batch.steps.astype(float)
    return {
        "timeouts": float(timeout.mean()),
        "oscillating": loop_share(np.array(recent)[:, timeout], world.step_m),
        "infeasible_timeout": infeasible[timeout].sum() / max(steps[timeout].sum(), 1.0),
        "infeasible_reached": infeasible[~timeout].sum() / max(steps[~timeout].sum(), 1.0),
        "negative_eps": float((eps < 0).mean()),
    }


def main() -> None:
    ap = run_parser(__doc__)
    ap.add_argument("--starts", type=int, default=400)
    ap.add_argument("--seed", type=int, default=123)
    ap.add_argument("--reference", default=None, help="a run to fly the violated starts too")
    ap.add_argument(
        "--band",
        default=None,
        choices=["sub6", "mmwave"],
        help="fly the run in this band's world (default: its own): a sub6 teacher's estimate "
        "at mmWave is what a transferred learner starts from",
    )
    args = ap.parse_args()
    agent, world, config = load_run(args, robust=True, band=args.band)
    rng = rng_for(args.seed, "calibration")
    starts = sample_starts(world, args.starts, rng)
    gamma_d = agent.constraint_discount()
    d0_t = agent.baseline_failures(agent.tensor(agent.features(starts / world.area_m, 0)))
    eps, d0 = agent.start_eps(d0_t).numpy(), d0_t.numpy()
    budget = agent.cfg["robust"]["budget_scale"] * world.failure_budget
    print(
        f"{args.run}: {world.env}/{world.band}, d_th = {world.failure_budget}, constraint "
        f"budget {budget:g}, failure discount {gamma_d}, {args.starts} random starts"
    )
    print(f"Q_D(s0) under pi_B: {d0.mean():.2f}   eps' mean {eps.mean():.4f}")
    print("policy    realised discounted  counted (budget's view)  violations  success")
    for sample in (False, True):
        r = rollout_failures(agent, world, starts, gamma_d, sample, rng)
        print(
            f"{'sampled' if sample else 'greedy':8s}  {r['discounted']:19.2f}  "
            f"{r['counted']:23.2f}  {r['violations']:10.3f}  {r['success']:7.3f}"
        )
        if not sample:
            greedy = r
    rho = spearmanr(d0, greedy["per_start"]).statistic
    print(
        f"rank correlation of Q_D(s0) with the greedy flight's failures per start (Spearman): "
        f"{rho:+.3f}"
    )
    print("greedy rollouts by the agent's own Q_D(s0): share of starts, failures, violations")
    for lo, hi in ((0, 2), (2, 5), (5, 8), (8, budget), (budget, np.inf)):
        m = (d0 >= lo) & (d0 < hi)
        if m.any():
            print(
                f"  Q_D(s0) in [{lo:g}, {hi:g}): {m.mean():.2f}  "
                f"{greedy['per_start'][m].mean():6.2f}  "
                f"{greedy['per_start_violation'][m].mean():.3f}"
            )
    t = dissect_timeouts(agent, world, starts, eps)
    print(
        f"greedy timeouts {t['timeouts']:.3f}, of which two-cell oscillations "
        f"{t['oscillating']:.2f}; infeasible LP in {t['infeasible_timeout']:.2f} of the steps of "
        f"timed-out episodes ({t['infeasible_reached']:.2f} of the others); starts with eps' < 0: "
        f"{t['negative_eps']:.2f}"
    )
    if args.reference:
        compare_reference(args, world, starts, greedy, d0, budget, rng)


def compare_reference(args, world, starts, greedy: dict, d0: np.ndarray, budget, rng) -> None:
    """The reference run's greedy failures on the starts where the run breaks the budget."""
    ref_args = copy.copy(args)
    ref_args.run = args.reference
    ref, ref_world, _ = load_run(ref_args, robust=True, band=args.band)
    if (ref_world.env, ref_world.band) != (world.env, world.band):
        raise SystemExit(f"error: the reference run is {ref_world.env}/{ref_world.band}")
    bad = greedy["per_start_violation"]
    if not bad.any():
        print(f"reference {args.reference}: the run breaks the budget on no start")
        return
    r = rollout_failures(ref, world, starts[bad], ref.constraint_discount(), False, rng)
    print(
        f"the {bad.sum()} starts the run breaks the budget on: its Q_D(s0) mean "
        f"{d0[bad].mean():.2f} (above the budget {budget:g} on {(d0[bad] > budget).mean():.2f} "
        f"of them), its failures {greedy['per_start'][bad].mean():.2f}; reference "
        f"{args.reference}: failures {r['per_start'].mean():.2f}, within the budget on "
        f"{1.0 - r['violations']:.2f} of them, success {r['success']:.2f}"
    )


if __name__ == "__main__":
    main()
