"""The robust agent on the small map of ``tests/test_learning.py``, with config overrides.

The learning test asserts that the robust agent keeps the failure budget of a 200 m x 200 m map
with one outage block across the diagonal. This trains the test's robust agent (its
``ROBUST_CONFIG``, or the shared ``CONFIG`` with ``--shared``) with any overrides, per seed,
and says where the violations come from: pi_hat's greedy flights (the test's figure), pi*
acted greedily, and pi*'s violations from the two strips beside the block, which need opposite
first moves (east from the strip south of it, north from the strip west of it). ``--maps``
prints pi_hat's greedy move and argmin Q_D on every cell (top row first).

    python benchmarks/small_map.py [--overrides JSON] [--seeds 0,1,2] [--episodes 200]
        [--shared] [--maps]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

from uavtl_cli.config.scenario import merge_validated
from uavtl_cli.config.training import TRAIN_SCHEMA, resolve_training
from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
from uavtl_cli.training.loop import Trainer
from uavtl_cli.training.runs import RunDir

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from safe_policy_acting import SafePolicyGreedy  # noqa: E402

from tests.test_learning import CONFIG, ROBUST_CONFIG, block_world  # noqa: E402

MOVE_SYMBOLS = np.array(list("><^v"))  # east, west, north, south: the order of world.moves


def strips(starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the starts in the 50 m strips south and west of the block."""
    x, y = starts[:, 0], starts[:, 1]
    south = (y < 50) & (x >= 50) & (x < 150)
    west = (x < 50) & (y >= 50) & (y < 150)
    return south, west


def print_maps(agent, world) -> None:
    centres = (np.arange(20) + 0.5) * 10.0
    grid = np.array([[x, y] for y in centres[::-1] for x in centres])
    obs = agent.tensor(grid / world.area_m)
    with torch.no_grad():
        q_d = agent.constraint_q(agent.q_d.encode(obs)).numpy()
        probs = agent.policy.probs(obs).numpy()
    print("  pi_hat's greedy move | argmin Q_D (top row y = 195 m)")
    for row in range(20):
        cells = slice(20 * row, 20 * (row + 1))
        policy_row = "".join(MOVE_SYMBOLS[probs[cells].argmax(1)])
        q_d_row = "".join(MOVE_SYMBOLS[q_d[cells].argmin(1)])
        print(f"  {policy_row}   {q_d_row}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--overrides", default="{}", help="JSON merged into the config")
    parser.add_argument("--seeds", default="0", help="comma-separated training seeds")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument(
        "--shared", action="store_true", help="start from CONFIG, not ROBUST_CONFIG"
    )
    parser.add_argument("--maps", action="store_true")
    args = parser.parse_args()
    base = CONFIG if args.shared else ROBUST_CONFIG
    world = block_world()
    starts = evaluation_starts(world, 200, 1)  # the test's final evaluation: 200 episodes, seed 1
    south, west = strips(starts)
    print(f"starts: {south.mean():.3f} south of the block, {west.mean():.3f} west of it")
    for seed in (int(s) for s in args.seeds.split(",")):
        overrides = {**json.loads(args.overrides), "seed": seed, "episodes": args.episodes}
        cfg = resolve_training({**base, "algo": "robust"})
        merge_validated(TRAIN_SCHEMA, cfg, overrides, "--overrides")  # sections merged, checked
        cfg = resolve_training(cfg)  # and the cross-key rules
        with tempfile.TemporaryDirectory() as folder:
            trainer = Trainer(RunDir(Path(folder)), cfg, world, {"episodes": 200, "seed": 1})
            result = trainer.train()
            agent = trainer.agent
            safe = rollout(SafePolicyGreedy(agent, 1.0), world, starts, 1)
            print(
                f"seed {seed}: pi_hat success {result['success_rate']:.3f} violations "
                f"{result['violation_rate']:.3f} | pi* success {safe.success.mean():.3f} "
                f"violations {safe.violation.mean():.3f}, from the south strip "
                f"{safe.violation[south].mean():.2f}, the west strip "
                f"{safe.violation[west].mean():.2f}",
                flush=True,
            )
            if args.maps:
                print_maps(agent, world)


if __name__ == "__main__":
    main()
