"""Is the robust agent's constraint estimate right, and does it bound what the budget counts?

For a trained robust run: Q_D(s0) under the baseline policy pi_B (what eps' is computed from)
against the failures the agent's own rollouts really collect from the same starts, discounted as
Q_D discounts them and undiscounted as the per-episode budget d_th counts them.

Why: the 5000-episode robust runs broke the budget in 30-45 % of the evaluation episodes while
eps' stayed positive (the agent believed it had slack). This tells an estimation error in Q_D
(the two Q_D columns disagree) from a constraint that bounds the wrong quantity (Q_D matches
the discounted sum, but the undiscounted count is larger).

    python benchmarks/constraint_calibration.py --workdir WORKDIR --run RUN [--starts 400]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from uavtl_cli.seeding import rng_for
from uavtl_cli.sim.core import UAVBatch
from uavtl_cli.sim.world import sample_starts
from uavtl_cli.training.load import find_run, load_trained


def rollout_failures(agent, world, starts, gamma_d: float, sample: bool, rng) -> dict:
    """Failures per episode of the agent's policy (greedy or sampled), discounted and not."""
    batch = UAVBatch(world, len(starts))
    obs = batch.reset(starts)
    discounted = np.zeros(len(starts))
    t = 0
    while not batch.done.all():
        with torch.no_grad():
            p = agent.policy.probs(torch.as_tensor(obs, dtype=torch.float32)).double().numpy()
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
        "discounted": discounted.mean(),
        "counted": batch.failures.mean(),
        "violations": float((batch.failures > world.failure_budget).mean()),
        "success": float(batch.success.mean()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", type=Path, default=Path("uavtl-work"))
    ap.add_argument("--run", required=True)
    ap.add_argument("--starts", type=int, default=400)
    ap.add_argument("--seed", type=int, default=123)
    args = ap.parse_args()
    torch.set_num_threads(1)
    agent, world, config = load_trained(find_run(args.workdir, args.run), args.workdir)
    if agent.algo != "robust":
        raise SystemExit("error: the run is not a robust DDQN")
    rng = rng_for(args.seed, "calibration")
    starts = sample_starts(world, args.starts, rng)
    gamma_d = agent.constraint_discount()
    s0 = agent.tensor(starts / world.area_m)
    with torch.no_grad():
        d0 = (agent.policy_target.probs(s0) * agent.q_d(s0)).sum(1).numpy()
    budget = agent.cfg["robust"]["budget_scale"] * world.failure_budget
    eps = (budget - d0) / agent.q_t0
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


if __name__ == "__main__":
    main()
