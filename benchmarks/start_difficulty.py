"""How hard is each stretch of a seed's training start sequence?

Training starts come from their own random stream (``train.starts``, keyed by the seed only), so
every run with a seed sees the same starts in the same order, whatever its config. When two
configs of one seed dip at the same episodes, this tells whether those starts are harder: per
block of starts, the greedy yardstick's failures and violations, the oracle's fewest steps and
unsolvable share, and a trained run's own greedy policy on the same starts.

    python benchmarks/start_difficulty.py --workdir WORKDIR --run RUN [--block 250]
        [--checkpoint latest|best]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from uavtl_cli.evaluation.rollout import rollout
from uavtl_cli.policies.oracle import oracle_steps
from uavtl_cli.policies.yardsticks import GreedyPolicy
from uavtl_cli.seeding import rng_for
from uavtl_cli.sim.world import sample_starts

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_run, run_parser  # noqa: E402


def training_starts(world, seed: int, episodes: int) -> np.ndarray:
    """The starts the training loop draws, one per episode, in order (``TrainingLoop``)."""
    rng = rng_for(seed, "train.starts")
    return np.concatenate([sample_starts(world, 1, rng) for _ in range(episodes)])


def main() -> None:
    ap = run_parser(__doc__)
    ap.add_argument("--block", type=int, default=250)
    args = ap.parse_args()
    agent, world, config = load_run(args)
    tcfg = config["training"]
    starts = training_starts(world, tcfg["seed"], tcfg["episodes"])
    best = oracle_steps(world, starts)
    greedy = rollout(GreedyPolicy(), world, starts)
    own = rollout(agent, world, starts)
    print(f"{args.run}: {world.env}/{world.band}, seed {tcfg['seed']}, {len(starts)} starts")
    print("episodes     greedy: failures viol | oracle: steps unsolvable | run: failures viol")
    for i in range(0, len(starts), args.block):
        s = slice(i, i + args.block)
        ok = best[s] >= 0
        steps = best[s][ok].mean() if ok.any() else float("nan")
        print(
            f"{i:5d}-{min(i + args.block, len(starts)) - 1:<5d} "
            f"{greedy.failures[s].mean():16.2f} {greedy.violation[s].mean():4.2f} | "
            f"{steps:13.1f} {1 - ok.mean():10.2f} | "
            f"{own.failures[s].mean():13.2f} {own.violation[s].mean():4.2f}"
        )


if __name__ == "__main__":
    main()
