"""What the prioritised replay of a run's last checkpoint feeds the updates: |TD| by the episode
a transition came from, and the mean importance weight of a sampled transition per beta.

Why: beta is annealed to 1, which makes the update uniform over the replay in expectation; this
shows where the large errors sit (recent episodes or old) when that happens.

    python benchmarks/replay_weights.py --workdir WORKDIR --run RUN [--bands 500]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from uavtl_cli.training.load import find_run
from uavtl_cli.training.loop import load_checkpoint


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", type=Path, default=Path("uavtl-work"))
    ap.add_argument("--run", required=True)
    ap.add_argument("--bands", type=int, default=500, help="episodes per row")
    args = ap.parse_args()
    run = find_run(args.workdir, args.run)
    replay = load_checkpoint(run.checkpoint)["agent"]["replay"]
    size = int(replay["size"])
    td, episode = np.asarray(replay["td"])[:size], np.asarray(replay["episode"])[:size]
    print(f"{args.run}: {size} transitions, largest |TD| {float(replay['max_td']):.3f}")
    for lo in range(0, int(episode.max()) + 1, args.bands):
        m = (episode >= lo) & (episode < lo + args.bands)
        if m.any():
            print(f"  episodes {lo}-{lo + args.bands}: mean |TD| {td[m].mean():.3f}")
    tree = np.asarray(replay["tree"])
    leaves = tree[len(tree) // 2 :][:size]
    p = leaves / leaves.sum()
    p_min = leaves[leaves > 0].min() / leaves.sum()
    for beta in (0.4, 0.7, 0.9, 1.0):
        mean_w = float((p * (p_min / np.maximum(p, 1e-300)) ** beta).sum())
        print(f"  beta {beta}: mean weight of a sampled transition {mean_w:.4f}")


if __name__ == "__main__":
    from _common import one_line_errors

    with one_line_errors():
        main()
