"""A sub6 teacher flown at another band before any training, against flying straight there.

Why: the transfer target's jumpstart point (docs/results.md) (normalised success >= 0.5 at the
learner's first evaluation) is read from the periodic evaluation's first 100 starts, and what the
teacher brings is what it does better than a policy that knows nothing of the radio. This flies each
run's greedy policy (RUN@best: its best.pt) and the greedy yardstick (straight at the destination)
on the scenario's standard starts at ``--band``, with the same oracle, and reports both on all the
starts and on the first ``--first`` (the periodic evaluation's subset, ``eval_starts``), with
95 % Wilson intervals and McNemar's test of the paired successes (teacher against straight).

    python benchmarks/zero_shot.py --workdir WORKDIR RUN[@best] [RUN ...] [--band mmwave]
        [--first 100]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from uavtl_cli.evaluation.metrics import normalized_interval, paired_success_test
from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
from uavtl_cli.policies.oracle import oracle_steps
from uavtl_cli.policies.yardsticks import GreedyPolicy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_runs, runs_parser  # noqa: E402


def normalised(success: np.ndarray, solvable: int) -> str:
    """Normalised success with its 95 % interval (``metrics.normalized_interval``)."""
    n = len(success)
    low, high = normalized_interval(int(success.sum()), n, solvable / n)
    return f"{success.sum() / solvable:.3f} [{low:.3f}, {high:.3f}]"


def main() -> None:
    ap = runs_parser(__doc__)
    ap.add_argument("--band", default="mmwave", choices=["sub6", "mmwave"])
    ap.add_argument("--first", type=int, default=100, help="the periodic evaluation's starts")
    args = ap.parse_args()
    print(
        "run | starts | normalised [95 % CI]: run / straight | violations: run / straight | "
        "failures per flight: run / straight | only run / only straight, McNemar p | "
        "first N: run / straight"
    )
    for name, agent, world, config in load_runs(args, band=args.band):
        ev = config["scenario"]["evaluation"]
        starts = evaluation_starts(world, ev["episodes"], ev["seed"])
        solvable_start = oracle_steps(world, starts) >= 0
        run = rollout(agent, world, starts, ev["seed"])
        straight = rollout(GreedyPolicy(), world, starts, ev["seed"])
        only_run, only_straight, p = paired_success_test(run.success, straight.success)
        k = min(args.first, len(starts))
        head = int(solvable_start[:k].sum())
        print(
            f"{name} ({world.env}/{world.band}) | {len(starts)} | "
            f"{normalised(run.success, int(solvable_start.sum()))} / "
            f"{normalised(straight.success, int(solvable_start.sum()))} | "
            f"{run.violation.mean():.3f} / {straight.violation.mean():.3f} | "
            f"{run.failures.mean():.2f} / {straight.failures.mean():.2f} | "
            f"{only_run} / {only_straight}, p {p:.3g} | "
            f"{normalised(run.success[:k], head)} / {normalised(straight.success[:k], head)}"
        )


if __name__ == "__main__":
    main()
