"""How much of a robust run's replay is off the cost-greedy policy inside its n-step windows?

An n-step target values a move followed by the behaviour's next N1 - 1 moves. This reads a
run's replay (its latest checkpoint) and, with the run's own online Q_C, finds in every stored
window the first move after the first that costs more than a tolerance above the cost-greedy
one (``uavtl_cli.agents.trace_cut``, what ``robust.cost_trace_cut`` cuts). Per tolerance it
prints the share of windows that would be cut, the mean number of moves kept before the cut
(N1 in an uncut window) and the mean per-sample change of the cost target the cut makes,
y_cut - y_uncut, both bootstrapped with the cost-greedy move of the target network (negative:
the uncut target is higher, valuing the behaviour's continuation above the greedy one's).

    python benchmarks/trace_cut_share.py --workdir WORKDIR RUN [RUN ...] [--tolerances 0 0.5 1]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from uavtl_cli.agents.trace_cut import find_cost_cuts

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_runs, one_line_errors, runs_parser  # noqa: E402


def greedy_value(agent, obs: np.ndarray) -> np.ndarray:
    """Q_C^-(s, argmin_a Q_C(s, a)): the double-Q value of the cost-greedy move."""
    return agent.target_cost_of(obs, agent.cost_greedy_moves(obs)).double().numpy()


def main() -> None:
    ap = runs_parser(__doc__)
    ap.add_argument("--tolerances", type=float, nargs="+", default=[0.0, 0.25, 0.5, 1.0, 2.0])
    ap.add_argument("--rows", type=int, default=20000, help="replayed rows sampled uniformly")
    args = ap.parse_args()
    with one_line_errors():
        for name, agent, _world, _config in load_runs(args):
            replay = agent.replay
            if agent.algo != "robust" or replay.size == 0:
                raise SystemExit(f"error: {name} has no robust replay in its checkpoint")
            rng = np.random.default_rng(0)
            idx = rng.choice(replay.size, size=min(args.rows, replay.size), replace=False)
            cont = replay.continuations(idx)
            gamma, n = agent.cfg["discount"], replay.n_step
            keep = replay.discount[idx] * (1.0 - replay.done[idx])
            uncut = replay.cost[idx] + keep * greedy_value(agent, replay.next_obs[idx])
            print(
                f"{name} (episode {agent.episode}, {replay.size} stored, N1 = {n}): "
                f"{cont.valid.all(axis=1).mean():.3f} of the windows fully visible"
            )
            print("tolerance | windows cut | moves kept (cut / all) | y_cut - y_uncut (cut rows)")
            for tol in args.tolerances:
                cut = find_cost_cuts(cont, agent.cost_values, tol, gamma)
                kept = np.full(len(idx), float(n))
                kept[cut.rows] = cut.steps
                y_cut = cut.cost + gamma**cut.steps * greedy_value(agent, cut.obs)
                change = y_cut - uncut[cut.rows] if cut.rows.size else np.zeros(1)
                print(
                    f"{tol:9.2f} | {cut.rows.size / len(idx):11.3f} | "
                    f"{cut.steps.mean() if cut.rows.size else float('nan'):5.2f} / "
                    f"{kept.mean():5.2f}      | mean {change.mean():+.3f}, "
                    f"median {np.median(change):+.3f}"
                )


if __name__ == "__main__":
    main()
