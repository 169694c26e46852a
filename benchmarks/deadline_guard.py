"""A deadline guard on a trained policy: near N_max, only moves that keep the goal reachable.

Why: in highrise most of the robust agent's failures are timeouts on long missions ("Failures
by mission length", docs/training.md). A move after which the free-space moves to the goal
(what the geometry alone says, ``World.free_space_moves``) exceed the steps left makes the
flight fail for certain, so a guard that masks such moves (the agent's own clock and the goal's
position, no map) can only turn a doomed flight into a success or a violation, never a success
into a failure. This measures which of the two it buys: the policy's greedy actions with and
without the guard on the standard starts, and McNemar's test of the paired successes. With
``--release-margin M`` the guard lets go once a flight has used d_th - M failures, so a flight
near its budget goes back to the learned (radio-aware) policy.

    python benchmarks/deadline_guard.py --workdir WORKDIR RUN[@best] [RUN ...] [--checkpoint best]
        [--release-margin M]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

from uavtl_cli.evaluation.metrics import paired_success_test
from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
from uavtl_cli.policies.base import Policy
from uavtl_cli.policies.oracle import oracle_steps

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_runs, runs_parser  # noqa: E402


class DeadlineGuard(Policy):
    """The agent's greedy action among the moves that keep the goal within the steps left
    (all moves where none does, or once the flight has used ``release_at`` failures)."""

    def __init__(self, agent, world, release_at: int | None = None):
        self.agent, self.world, self.release_at = agent, world, release_at
        self.name, self.run = agent.name, f"{agent.run}+guard"

    def act(self, obs: np.ndarray, batch) -> np.ndarray:
        agent, world = self.agent, self.world
        with torch.no_grad():
            feats = agent.tensor(agent.features(obs, batch.steps))
            scores = agent.greedy_scores(feats).cpu().numpy().astype(np.float64)
        after = batch.positions()[:, None, :] + world.step_m * world.moves[None, :, :]
        steps_left = world.max_steps - batch.steps - 1
        keeps_goal = world.free_space_moves(after) <= steps_left[:, None]
        keeps_goal[~keeps_goal.any(axis=1)] = True
        if self.release_at is not None:
            keeps_goal[batch.failures >= self.release_at] = True
        return np.where(keeps_goal, scores, -np.inf).argmax(axis=1)


def summary(e, solvable: int) -> str:
    return (
        f"success {e.success.mean():.3f}, normalised {e.success.sum() / solvable:.3f}, "
        f"violations {e.violation.mean():.3f}, timeouts {e.timeout.mean():.3f}"
    )


def main() -> None:
    ap = runs_parser(__doc__)
    ap.add_argument("--release-margin", type=int, default=None)
    args = ap.parse_args()
    for name, agent, world, config in load_runs(args):
        ev = config["scenario"]["evaluation"]
        starts = evaluation_starts(world, ev["episodes"], ev["seed"])
        solvable_start = oracle_steps(world, starts) >= 0
        solvable = int(solvable_start.sum())
        release = None
        if args.release_margin is not None:
            release = world.failure_budget - args.release_margin
        plain = rollout(agent, world, starts, ev["seed"])
        guarded = rollout(DeadlineGuard(agent, world, release), world, starts, ev["seed"])
        only_plain, only_guarded, p = paired_success_test(plain.success, guarded.success)
        turned = plain.timeout & ~plain.violation & solvable_start
        print(f"{name}, {world.env}/{world.band}, {len(starts)} starts")
        print(f"  plain:   {summary(plain, solvable)}")
        print(f"  guarded: {summary(guarded, solvable)} (release at {release} failures)")
        print(
            f"  successes only plain {only_plain}, only guarded {only_guarded}, McNemar p "
            f"{p:.3f}; of the plain policy's {turned.sum()} safe timeouts on solvable starts "
            f"the guard turned {(turned & guarded.success).sum()} into successes and "
            f"{(turned & guarded.violation).sum()} into violations"
        )


if __name__ == "__main__":
    main()
