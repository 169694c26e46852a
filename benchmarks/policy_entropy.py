"""How much does a trained policy explore, and how much would it at a temperature T?

A robust learner explores by drawing its actions from pi_hat. A scratch learner starts from the
distance-seeking policy, which spreads its draws; a transferred learner starts from the teacher's
pi_hat, which is nearly deterministic after 5000 episodes, so it flies the teacher's routes and
little else. This prints, for each run, the mean probability of pi_hat's best action and its mean
entropy over random positions of the run's city, at each temperature T (pi_hat = softmax(logits
/ T), what `uavtl transfer --policy-temperature T` starts the learner from), and the same for
a fresh agent of the first run's config (the distance-seeking start of a scratch learner), so a
temperature can be chosen to match it.

    python benchmarks/policy_entropy.py --workdir WORKDIR RUN ... [--temperatures 1 2 5 10 20]
        [--positions 4000]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

from uavtl_cli.seeding import rng_for
from uavtl_cli.sim.world import sample_starts

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_runs, runs_parser  # noqa: E402


def spread(logits: torch.Tensor) -> tuple[float, float]:
    """(mean probability of the best action, mean entropy in nats) of softmax(logits)."""
    log_p = torch.log_softmax(logits.double(), dim=1)
    p = log_p.exp()
    return float(p.max(1).values.mean()), float(-(p * log_p).sum(1).mean())


def positions_logits(agent, world, n: int) -> torch.Tensor:
    """pi_hat's logits (robust) or Q (dueling) at ``n`` random positions of the city."""
    pts = sample_starts(world, n, rng_for(1, "bench.policy_entropy"))
    net = agent.policy if agent.algo == "robust" else agent.q
    with torch.no_grad():
        return net(agent.tensor(agent.features(pts / world.area_m, 0)))


def main() -> None:
    ap = runs_parser(__doc__)
    ap.add_argument("--temperatures", type=float, nargs="+", default=[1, 2, 5, 10, 20])
    ap.add_argument("--positions", type=int, default=4000)
    args = ap.parse_args()
    fresh = None
    print("run                               T    best-action probability   entropy [nats]")
    for name, agent, world, config in load_runs(args):
        logits = positions_logits(agent, world, args.positions)
        for t in args.temperatures:
            best, ent = spread(logits / t)
            print(f"{name:32s} {t:4g}   {best:22.3f}   {ent:14.3f}")
        if fresh is None and agent.algo == "robust":
            fresh = fresh_spread(config, world, args.positions)
            label = f"fresh agent ({name}'s config)"
    uniform = np.log(agent.n_actions)
    if fresh is not None:
        best, ent = fresh
        print(f"{label:32s} {1:4g}   {best:22.3f}   {ent:14.3f}   (uniform: {uniform:.3f} nats)")
    else:
        print(f"uniform (a fresh dueling agent at epsilon 1): {uniform:.3f} nats")


def fresh_spread(config: dict, world, n: int) -> tuple[float, float]:
    """The spread of a new agent's policy: the distance-seeking start of a scratch learner
    (a transfer run's config skips that initialisation, so the default's step count is used)."""
    from uavtl_cli.config.training import resolve_training
    from uavtl_cli.training.loop import make_agent

    tcfg = dict(config["training"])
    steps = tcfg["robust"]["init_steps"] or resolve_training({})["robust"]["init_steps"]
    tcfg["robust"] = {**tcfg["robust"], "init_steps": steps}
    return spread(positions_logits(make_agent(tcfg, world, "cpu"), world, n))


if __name__ == "__main__":
    main()
