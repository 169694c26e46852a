"""Where a trained policy fails, by mission length: its failures on the standard starts grouped by
the oracle's fewest steps, as timeouts and violations.

Why: with N_max = 100 moves of 10 m, a start whose shortest budget-respecting path takes 90
steps leaves the agent a 10 % detour; an agent that sees only its position cannot tell that the
limit is near. This tells failures of long missions (the time limit) from short ones (the
budget). With several runs of one city and band (seeds, say) it also counts the solvable
starts that every run fails and those only some fail: failures shared by all seeds are hard
starts (the method's limit), failures of one seed only are that seed's accident. Each pair of
runs of one city and band gets the starts only one of them solves and McNemar's exact p-value,
the test that says whether two configurations differ on the same starts.

    python benchmarks/mission_length.py --workdir WORKDIR RUN[@best] [RUN ...] [--checkpoint best]
"""

from __future__ import annotations

import sys
from itertools import combinations
from pathlib import Path

import numpy as np

from uavtl_cli.evaluation.metrics import paired_success_test
from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
from uavtl_cli.policies.oracle import oracle_steps

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_runs, runs_parser  # noqa: E402

BINS = ((0, 59), (60, 79), (80, 89), (90, 100))


def by_mission_length(agent, world, starts: np.ndarray, seed: int) -> tuple[list[dict], np.ndarray]:
    """One row per band of the oracle's fewest steps, and one for the starts it cannot solve;
    and the per-start successes."""
    best = oracle_steps(world, starts)
    e = rollout(agent, world, starts, seed)
    rows = []
    bands = [(f"{lo}-{hi}", (best >= lo) & (best <= hi)) for lo, hi in BINS]
    for label, m in [*bands, ("unsolvable", best < 0)]:
        rows.append(
            {
                "oracle steps": label,
                "starts": int(m.sum()),
                "successes": int((m & e.success).sum()),
                "timeouts": int((m & e.timeout).sum()),
                "violations": int((m & e.violation).sum()),
            }
        )
    return rows, e.success


def main() -> None:
    args = runs_parser(__doc__).parse_args()
    successes: dict[tuple[str, str], list[tuple[str, np.ndarray]]] = {}
    solvable_of: dict[tuple[str, str], np.ndarray] = {}
    for name, agent, world, config in load_runs(args):
        ev = config["scenario"]["evaluation"]
        starts = evaluation_starts(world, ev["episodes"], ev["seed"])
        rows, success_mask = by_mission_length(agent, world, starts, ev["seed"])
        key = (world.env, world.band)
        successes.setdefault(key, []).append((name, success_mask))
        solvable_of[key] = oracle_steps(world, starts) >= 0
        print(f"{name}, {world.env}/{world.band}, {len(starts)} standard starts")
        print("  oracle steps  starts  successes  timeouts  violations")
        for r in rows:
            print(
                f"  {r['oracle steps']:>12s}  {r['starts']:6d}  {r['successes']:9d}  "
                f"{r['timeouts']:8d}  {r['violations']:10d}"
            )
        solvable = sum(r["starts"] for r in rows[:-1])
        success = sum(r["successes"] for r in rows)
        print(f"  normalised success {success / solvable:.3f}")
    for (env, band), runs in successes.items():
        if len(runs) > 1:
            masks = [mask for _, mask in runs]
            ok, solvable = np.array(masks), solvable_of[(env, band)]
            every, some = (~ok).all(0) & solvable, (~ok).any(0) & solvable
            print(
                f"{env}/{band}, {len(masks)} runs: solvable starts failed by every run "
                f"{every.sum()}, by some but not all {(some & ~every).sum()}; normalised success "
                f"if each start took its best run {1 - every.sum() / solvable.sum():.3f}"
            )
            for (a, mask_a), (b, mask_b) in combinations(runs, 2):
                only_a, only_b, p = paired_success_test(mask_a, mask_b)
                print(f"  {a} vs {b}: only {a} {only_a}, only {b} {only_b}, McNemar p {p:.3f}")


if __name__ == "__main__":
    main()
