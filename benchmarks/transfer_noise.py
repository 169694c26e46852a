"""Jumpstart against the weight-noise level sigma: a trained sub6 teacher's weights plus
N(0, sigma^2) per parameter, evaluated greedily at mmWave on the standard starts.

Why: the paper sets sigma = 0.1 per parameter, while the networks' weights are of order
1/sqrt(fan_in) (0.04-0.09 for the 128-512 wide layers); this measures what each sigma leaves of
the teacher's policy. Also prints each network's weight scale.

    python benchmarks/transfer_noise.py --workdir WORKDIR --teacher RUN [--sigmas 0,0.01,0.1]
        [--checkpoint latest|best]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from uavtl_cli.evaluation.evaluate import evaluate
from uavtl_cli.training.load import CHECKPOINTS, find_run, load_trained
from uavtl_cli.transfer.weights import transfer_weights


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", type=Path, default=Path("uavtl-work"))
    ap.add_argument("--teacher", required=True)
    ap.add_argument("--sigmas", default="0,0.003,0.01,0.03,0.1")
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=3, help="noise draws per sigma")
    ap.add_argument("--checkpoint", choices=CHECKPOINTS, default="latest")
    args = ap.parse_args()
    torch.set_num_threads(1)
    run = find_run(args.workdir, args.teacher)
    teacher, world, config = load_trained(
        run, args.workdir, band="mmwave", checkpoint=args.checkpoint
    )
    seed = config["scenario"]["evaluation"]["seed"]
    for name in teacher.network_names:
        weights = [p for n, p in getattr(teacher, name).named_parameters() if n.endswith("weight")]
        stds = ", ".join(f"{float(w.detach().std()):.3f}" for w in weights)
        print(f"{name}: weight std per layer {stds}")
    print(f"teacher {args.teacher} at mmwave, {args.episodes} standard starts")
    print("sigma  success  normalised  violations  (mean over draws)")
    for sigma in (float(s) for s in args.sigmas.split(",")):
        rows = []
        for draw in range(args.repeats if sigma > 0 else 1):
            learner, _, _ = load_trained(
                run, args.workdir, band="mmwave", checkpoint=args.checkpoint
            )
            transfer_weights(teacher, learner, sigma, torch.Generator().manual_seed(draw))
            learner.name = f"sigma={sigma}"
            rows += evaluate(world, [learner], args.episodes, seed)
        mean = {k: sum(r[k] for r in rows) / len(rows) for k in rows[0] if k in KEYS}
        print(
            f"{sigma:<6} {mean['success_rate']:.3f}    {mean['normalized_success']:.3f}"
            f"       {mean['violation_rate']:.3f}"
        )


KEYS = ("success_rate", "normalized_success", "violation_rate")

if __name__ == "__main__":
    from _common import one_line_errors

    with one_line_errors():
        main()
