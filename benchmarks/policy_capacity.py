"""Can the robust agent's policy network hold a near-optimal position-only policy at all?

``position_only_ceiling.py`` finds that one action per cell, the optimum of the agents' own
priced objective (moves plus lambda x failures), reaches nearly all of the oracle's success. A
trained agent acts by the argmax of its policy network pi_hat (Fourier position features and
the widths of the training defaults). This fits that network to the priced tree by plain
supervision, cross-entropy on positions drawn uniformly over the area with the tree's action
as label and Adam with a cosine-annealed rate, and scores its greedy policy on the standard
starts as training goes: what the architecture can represent when the labels are exact, which
no reinforcement learner gets. A figure well above a trained agent's means the shortfall is in
the learning (the labels the agent derives from its Q estimates), not in the network.

    python benchmarks/policy_capacity.py --workdir WORKDIR [--env highrise] [--band sub6]
        [--failure-price 1] [--octaves 6] [--steps 20000] [--batch 256] [--lr 1e-3] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

from uavtl_cli.agents.networks import PolicyNetwork
from uavtl_cli.config.scenario import load_scenario
from uavtl_cli.config.training import resolve_training
from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
from uavtl_cli.policies.base import Policy
from uavtl_cli.policies.oracle import oracle_steps
from uavtl_cli.policies.priced_tree import CellTablePolicy, priced_tree
from uavtl_cli.seeding import rng_for
from uavtl_cli.sim.env import load_world

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import one_line_errors  # noqa: E402


class NetworkPolicy(Policy):
    """The argmax of a policy network, as a trained robust agent evaluates."""

    name = "fitted pi_hat"

    def __init__(self, net: PolicyNetwork):
        self.net = net

    def act(self, obs: np.ndarray, batch) -> np.ndarray:
        with torch.no_grad():
            return self.net(torch.as_tensor(obs)).argmax(dim=1).numpy()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", type=Path, default=Path("uavtl-work"))
    ap.add_argument("--env", default="highrise")
    ap.add_argument("--band", default="sub6")
    ap.add_argument("--failure-price", type=float, default=1.0)
    ap.add_argument("--discount", type=float, default=0.99)
    ap.add_argument("--octaves", type=int, default=None, help="default: the training default")
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--reports", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if args.steps < 1 or args.batch < 1 or args.reports < 1 or args.lr <= 0:
        raise SystemExit("error: --steps, --batch, --reports and --lr must be positive")
    cfg = resolve_training(None)
    octaves = cfg["position_octaves"] if args.octaves is None else args.octaves
    if not 0 <= octaves <= 12:
        raise SystemExit("error: --octaves must be in 0..12")
    with one_line_errors():
        world = load_world(args.env, args.band, workdir=str(args.workdir))
        ev = load_scenario(args.env)["evaluation"]
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    std = evaluation_starts(world, ev["episodes"], ev["seed"])
    solvable = oracle_steps(world, std) >= 0
    tree = priced_tree(world, args.failure_price, args.discount)
    tree_ok = rollout(CellTablePolicy(tree), world, std).success
    print(
        f"{args.env} / {args.band}: priced tree (lambda {args.failure_price:g}) normalised "
        f"{tree_ok.sum() / solvable.sum():.3f}; fitting pi_hat "
        f"{cfg['robust']['policy_hidden']}, {octaves} octaves, batch {args.batch}, "
        f"lr {args.lr:g} cosine to 1e-5"
    )
    net = PolicyNetwork(2, world.n_actions, cfg["robust"]["policy_hidden"], octaves)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, args.steps, eta_min=1e-5)
    labels = torch.as_tensor(tree.ravel())
    rng = rng_for(args.seed, "bench.policy_capacity")
    nx = world.failure.shape[1]
    every = max(args.steps // args.reports, 1)
    t0 = time.perf_counter()
    for step in range(1, args.steps + 1):
        pos = rng.uniform(0.0, world.area_m, size=(args.batch, 2))
        ix, iy = world.cell_of(pos[:, 0], pos[:, 1])
        obs = torch.as_tensor(pos / world.area_m, dtype=torch.float32)
        loss = torch.nn.functional.cross_entropy(net(obs), labels[iy * nx + ix])
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % every == 0 or step == args.steps:
            eps = rollout(NetworkPolicy(net), world, std)
            print(
                f"  step {step}: loss {loss.item():.4f}, normalised "
                f"{eps.success.sum() / solvable.sum():.3f}, violations {eps.violation.mean():.3f}, "
                f"timeouts {eps.timeout.mean():.3f} ({time.perf_counter() - t0:.0f} s)",
                flush=True,
            )


if __name__ == "__main__":
    main()
