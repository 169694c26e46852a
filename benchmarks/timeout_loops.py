"""How a trained policy times out: the share of greedy timeouts that end in a loop over one or
two cells (a greedy Q policy whose argmax points back and forth) against wandering.

Why: the transferred dueling learners end with more timeouts than the scratch ones; this tells
a policy stuck between two cells from one that wanders.

    python benchmarks/timeout_loops.py --workdir WORKDIR RUN [RUN ...] [--starts 300]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from uavtl_cli.seeding import rng_for
from uavtl_cli.sim.core import UAVBatch
from uavtl_cli.sim.world import sample_starts

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_runs, loop_share, runs_parser  # noqa: E402


def timeout_loops(agent, world, starts: np.ndarray, last: int = 20) -> dict:
    """Greedy rollouts from ``starts``; a timeout 'loops' if its last ``last`` positions cover at
    most two lattice cells."""
    batch = UAVBatch(world, len(starts))
    obs = batch.reset(starts)
    agent.reset(world, starts, rng_for(0, "timeout_loops"))
    trail = [batch.positions().copy()]
    while not batch.done.all():
        obs = batch.step(agent.act(obs, batch)).observation
        trail.append(batch.positions().copy())
    timeout = ~batch.reached_goal
    return {
        "timeouts": float(timeout.mean()),
        "looping": loop_share(np.array(trail)[-last:, timeout], world.step_m),
    }


def main() -> None:
    ap = runs_parser(__doc__)
    ap.add_argument("--starts", type=int, default=300)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    print("run  timeouts  of them ending in a 1-2 cell loop")
    for name, agent, world, _ in load_runs(args):
        starts = sample_starts(world, args.starts, rng_for(args.seed, "timeout_loops.starts"))
        r = timeout_loops(agent, world, starts)
        print(f"{name}  {r['timeouts']:.3f}  {r['looping']:.2f}")


if __name__ == "__main__":
    main()
