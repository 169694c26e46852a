"""How much of the oracle's success needs the last failures of the budget?

Normalised success divides a policy's successes by the oracle's, and the oracle plans with the
exact map, so it may spend every one of the d_th failures the budget allows. A map-blind agent
that keeps its violations near zero cannot: it learns expected failures, so it needs a margin.
This solves the oracle on each city's standard starts with smaller budgets (d_th - k failures,
the same N_max) and prints the share of the full-budget oracle's successes it keeps: the
ceiling of normalised success for an agent that never spends the last k failures, with the
mission lengths (the oracle's fewest steps at the full budget) of the starts it loses.

    python benchmarks/oracle_margin.py --workdir WORKDIR [--envs urban dense_urban highrise]
        [--band sub6] [--margins 0 1 2 3 4 5]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from uavtl_cli.config.scenario import load_scenario
from uavtl_cli.evaluation.rollout import evaluation_starts
from uavtl_cli.policies.oracle import oracle_steps
from uavtl_cli.sim.env import load_world

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import one_line_errors  # noqa: E402


def margin_rows(env: str, band: str, workdir: str, margins: list[int]) -> list[dict]:
    """One row per margin k: the oracle's successes with d_th - k failures, on the standard
    starts, against its successes with d_th."""
    ev = load_scenario(env)["evaluation"]
    world = load_world(env, band, workdir=workdir)
    starts = evaluation_starts(world, ev["episodes"], ev["seed"])
    full = oracle_steps(world, starts)
    solvable = full >= 0
    rows = []
    for k in margins:
        budget = world.failure_budget - k
        if budget < 0:
            continue
        smaller = replace(world, failure_budget=budget)  # the map is read once
        steps = full if k == 0 else oracle_steps(smaller, starts)
        lost = solvable & (steps < 0)
        long_kept = (full >= 80) & (steps >= 0)
        rows.append(
            {
                "env": env,
                "budget": budget,
                "solved": int((steps >= 0).sum()),
                "kept": float((steps >= 0).sum() / solvable.sum()),
                "lost_long": int((lost & (full >= 80)).sum()),
                "lost_short": int((lost & (full < 80)).sum()),
                "extra_long": float((steps - full)[long_kept].mean()) if long_kept.any() else 0.0,
                "starts": len(starts),
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", required=True)
    ap.add_argument("--envs", nargs="+", default=["urban", "dense_urban", "highrise"])
    ap.add_argument("--band", default="sub6")
    ap.add_argument("--margins", nargs="+", type=int, default=[0, 1, 2, 3, 4, 5])
    args = ap.parse_args()
    with one_line_errors():
        print(
            "env          budget  solved  kept of full  lost: 80+ steps / under 80  "
            "extra steps on the kept 80+"
        )
        for env in args.envs:
            for r in margin_rows(env, args.band, args.workdir, args.margins):
                print(
                    f"{r['env']:12s} {r['budget']:6d}  {r['solved']:6d}  {r['kept']:12.3f}  "
                    f"{r['lost_long']:4d} / {r['lost_short']:<8d}  {r['extra_long']:.2f}"
                )


if __name__ == "__main__":
    main()
