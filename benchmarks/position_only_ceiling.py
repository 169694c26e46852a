"""How much of the oracle's success can a policy that sees only its position reach at all?

The oracle (docs/model.md, section 7) plans each start on its own and tracks the failures it has
used, so two of its flights may cross the same cell and leave it in different directions. A trained
agent's greedy policy is a function of the position only: one action per place, whatever the start
and the failures so far. This builds such position-only policies from the map (yardsticks, never
seen by an agent) and scores them on the standard starts, as the oracle's normalised success
is scored:

- **Priced trees** (``uavtl_cli.policies.priced_tree``, the ``priced-tree`` yardstick of
  ``uavtl eval``): value iteration over the cells for the agents' own objective, moves plus
  lambda x failures (the simulator's per-move cost c, discount alpha), one table of actions
  per lambda; the best lambda of the grid on the fitting starts.
- **Repaired tables**: the best priced tree, then, for each fitting start that it fails and the
  oracle solves, the oracle's actions written along that start's oracle path, kept only where
  the fitting starts' successes rise. A greedy local search, so a lower bound on the best
  position-only table, not the best itself. Fitted on starts of their own stream and scored on
  the standard starts (what a policy that generalises could reach), and fitted on the standard
  starts themselves (an optimistic figure: the table has seen the test set).

Each table is flown by the simulator (``rollout``). Trained runs given as RUN (or RUN@best) are
scored on the same starts for comparison.

    python benchmarks/position_only_ceiling.py --workdir WORKDIR [--env highrise] [--band sub6]
        [--lambdas 0 0.25 0.5 1 2 4 8] [--fit-starts 2000] [--passes 4] [RUN ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from uavtl_cli.config.scenario import load_scenario
from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
from uavtl_cli.policies.oracle import OraclePolicy, oracle_steps
from uavtl_cli.policies.priced_tree import CellTablePolicy, priced_tree
from uavtl_cli.seeding import rng_for
from uavtl_cli.sim.env import load_world
from uavtl_cli.sim.world import World, sample_starts
from uavtl_cli.training.load import CHECKPOINTS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_runs, one_line_errors  # noqa: E402


def score(world: World, table: np.ndarray, starts: np.ndarray):
    """(success, failures, reached) of the table's flights from ``starts``, by the simulator."""
    eps = rollout(CellTablePolicy(table), world, starts)
    return eps.success, eps.failures, eps.reached_goal


def oracle_routes(world: World, starts: np.ndarray) -> list[tuple[np.ndarray, ...]]:
    """Per start, (iy, ix, action) of the cells the oracle's path acts from, in order, as the
    simulator flies it (empty where the oracle has no path)."""
    oracle, trail = OraclePolicy(), []
    rollout(oracle, world, starts, trajectory=trail)
    routes = []
    for k, plan in enumerate(oracle.plans):
        pos = np.array([trail[t][k] for t in range(len(plan))]).reshape(-1, 2)
        ix, iy = world.cell_of(pos[:, 0], pos[:, 1])
        routes.append((iy, ix, plan))
    return routes


def repair(world: World, table: np.ndarray, starts: np.ndarray, passes: int, seed: int):
    """Greedy local search: write a failed start's oracle route into the table where that
    raises the successes on ``starts``. Returns (table, successes after each pass)."""
    table = table.copy()
    solvable = oracle_steps(world, starts) >= 0
    routes = oracle_routes(world, starts)
    best = int(score(world, table, starts)[0].sum())
    history = [best]
    order_rng = rng_for(seed, "bench.position_only_ceiling.order")
    for _ in range(passes):
        ok = score(world, table, starts)[0]
        candidates = np.flatnonzero(solvable & ~ok)
        order_rng.shuffle(candidates)
        improved = False
        for k in candidates:
            iy, ix, act = routes[k]
            old = table[iy, ix].copy()
            table[iy, ix] = act
            now = int(score(world, table, starts)[0].sum())
            if now > best:
                best, improved = now, True
            else:
                table[iy, ix] = old
        history.append(best)
        if not improved:
            break
    return table, history


def summary(world: World, table: np.ndarray, starts: np.ndarray, oracle_ok: np.ndarray) -> str:
    ok, fails, reached = score(world, table, starts)
    violation = fails > world.failure_budget
    return (
        f"success {ok.mean():.3f}, normalised {ok.sum() / max(oracle_ok.sum(), 1):.3f}, "
        f"violations {violation.mean():.3f}, timeouts {(~reached).mean():.3f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", help="trained runs to score on the same starts (RUN@best)")
    ap.add_argument("--workdir", type=Path, default=Path("uavtl-work"))
    ap.add_argument("--env", default="highrise")
    ap.add_argument("--band", default="sub6")
    ap.add_argument("--checkpoint", default="latest", choices=CHECKPOINTS)
    ap.add_argument("--lambdas", type=float, nargs="+", default=[0, 0.25, 0.5, 1, 2, 4, 8])
    ap.add_argument("--discount", type=float, default=0.99)
    ap.add_argument("--fit-starts", type=int, default=2000)
    ap.add_argument("--passes", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if not 0.0 < args.discount <= 1.0:
        raise SystemExit("error: --discount must be in (0, 1]")
    if args.fit_starts < 1 or args.passes < 0:
        raise SystemExit("error: --fit-starts must be >= 1 and --passes >= 0")
    with one_line_errors():
        world = load_world(args.env, args.band, workdir=str(args.workdir))
        ev = load_scenario(args.env)["evaluation"]
    t0 = time.perf_counter()
    std = evaluation_starts(world, ev["episodes"], ev["seed"])
    fit = sample_starts(world, args.fit_starts, rng_for(args.seed, "bench.position_only_ceiling"))
    oracle_std = oracle_steps(world, std) >= 0
    oracle_fit = oracle_steps(world, fit) >= 0
    print(f"{args.env} / {args.band}, d_th {world.failure_budget}, N_max {world.max_steps}")
    print(
        f"oracle (start-aware): success {oracle_std.mean():.3f} on the {len(std)} standard starts"
    )
    print(f"priced trees (discount {args.discount}), fitting / standard starts:")
    trees = {}
    for lam in args.lambdas:
        trees[lam] = priced_tree(world, lam, args.discount)
        fit_ok = score(world, trees[lam], fit)[0]
        print(
            f"  lambda {lam:g}: fitting normalised {fit_ok.sum() / oracle_fit.sum():.3f}; "
            f"standard {summary(world, trees[lam], std, oracle_std)}"
        )
    best_lam = max(args.lambdas, key=lambda lam: score(world, trees[lam], fit)[0].sum())
    tree = trees[best_lam]
    print(f"best priced tree on the fitting starts: lambda {best_lam:g}")
    fitted, hist = repair(world, tree, fit, args.passes, args.seed)
    print(
        f"repaired on {len(fit)} fitting starts (successes per pass {hist}): "
        f"standard {summary(world, fitted, std, oracle_std)}"
    )
    seen, hist = repair(world, tree, std, args.passes, args.seed)
    print(
        f"repaired on the standard starts themselves (optimistic; {hist}): "
        f"{summary(world, seen, std, oracle_std)}"
    )
    for name, agent, run_world, _ in load_runs(args):
        if run_world.config_sha256 != world.config_sha256 or run_world.band != world.band:
            raise SystemExit(f"error: run {name} is not of {args.env} / {args.band}")
        eps = rollout(agent, world, std)
        print(
            f"{name}: success {eps.success.mean():.3f}, normalised "
            f"{eps.success.sum() / oracle_std.sum():.3f}, violations {eps.violation.mean():.3f}, "
            f"timeouts {eps.timeout.mean():.3f}"
        )
    print(f"({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
