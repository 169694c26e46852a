"""Which transferred networks help: a transfer whose named networks start fresh, for a while.

Why: at mmWave a sub6 teacher's constraint critic Q_D may carry nothing about the new band
(`constraint_calibration.py --band mmwave`: in dense_urban its Q_D(s0) does not rank the
starts by the failures its routes collect there), so the learner may start from a wrong
estimate where a scratch learner starts from none. This runs `uavtl transfer`'s learner
exactly as the command would (the run's config is the default's, at 5000 episodes, so every
schedule is the default's), but with the networks named by ``--fresh`` (e.g. q_d,q_d2) reset
to the initial weights a fresh learner of the same seed has, and stops after ``--stop``
episodes, to compare the first episodes with the default transfer's and scratch's logs. A
fresh agent is built whether or not ``--fresh`` names anything, so ``--fresh none`` is the
control that must repeat the default transfer's first episodes to the digit.

    UAVTL_POLICY_PROCESS=0 python benchmarks/transfer_parts.py --workdir WORKDIR
        --teacher RUN --seed S --fresh q_d,q_d2 --stop 500 --name zz-probe [--compare TL SCRATCH]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import episode_log, one_line_errors  # noqa: E402


def main() -> None:
    from uavtl_cli.io import atomic_write_text
    from uavtl_cli.training.api import prepare_run
    from uavtl_cli.training.load import find_run
    from uavtl_cli.training.loop import make_agent
    from uavtl_cli.transfer import api
    from uavtl_cli.transfer.advice import AdvisedTrainer
    from uavtl_cli.transfer.defaults import DEFAULT_TRANSFER

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", type=Path, default=Path("uavtl-work"))
    ap.add_argument("--teacher", required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=5000, help="the run's length (schedules)")
    ap.add_argument("--stop", type=int, default=500, help="episodes to train before stopping")
    ap.add_argument("--fresh", default="q_d,q_d2", help="networks to reset, or 'none'")
    ap.add_argument("--name", required=True, help="the probe's run folder (replaced)")
    ap.add_argument("--compare", nargs="*", default=[], help="runs whose first episodes to show")
    args = ap.parse_args()
    fresh = () if args.fresh == "none" else tuple(args.fresh.split(","))

    class FreshParts(AdvisedTrainer):
        def __init__(self, run, tcfg, world, eval_cfg, device="cpu", **kw):
            super().__init__(run, tcfg, world, eval_cfg, device, **kw)
            # the run says it is a probe, so `uavtl report` keeps it apart from full transfers
            config = yaml.safe_load(run.config.read_text(encoding="utf-8"))
            config["probe"] = f"transfer_parts, fresh {args.fresh}, stopped at {args.stop}"
            atomic_write_text(
                run.config, yaml.safe_dump(config, sort_keys=False, default_flow_style=None)
            )
            state = torch.get_rng_state()
            initial = make_agent(tcfg, world, device)  # the same seed: a fresh learner's weights
            torch.set_rng_state(state)
            for name in fresh:
                if name not in self.agent.network_names:
                    raise SystemExit(f"error: no network {name!r} ({self.agent.network_names})")
                getattr(self.agent, name).load_state_dict(getattr(initial, name).state_dict())
                target = getattr(self.agent, f"{name}_target", None)
                if target is not None:
                    target.load_state_dict(getattr(initial, name).state_dict())

        def train(self, on_episode=None, stop_after=None):
            return super().train(on_episode, args.stop)

    with one_line_errors():
        teacher = find_run(args.workdir, args.teacher)
        tcfg = api.learner_config(
            teacher.read_config()["training"], {"episodes": args.episodes, "seed": args.seed}, True
        )
        run = prepare_run(args.workdir, args.name, resume=False, force=True)
        api.AdvisedTrainer = FreshParts  # run_transfer builds its trainer from this name
        api.run_transfer(run, teacher, tcfg, dict(DEFAULT_TRANSFER), quiet=True)
    print(f"fresh networks: {', '.join(fresh) or 'none'}; first {args.stop} episodes")
    print("run | over budget per 50 episodes | total | success | greedy evaluations")
    for name in [args.name, *args.compare]:
        log = episode_log(args.workdir, name)
        over = log["violation"][: args.stop]
        bins = [int(over[i : i + 50].sum()) for i in range(0, len(over), 50)]
        evals = np.genfromtxt(find_run(args.workdir, name).evals_csv, delimiter=",", names=True)
        columns = (np.atleast_1d(evals[k]) for k in ("episode", "success_rate", "violation_rate"))
        curve = [
            f"{int(e)}: {s:.2f}/{v:.2f}" for e, s, v in zip(*columns, strict=True) if e <= args.stop
        ]
        print(
            f"{name} | {bins} | {int(over.sum())} | {log['success'][: args.stop].mean():.3f} | "
            + ", ".join(curve)
        )


if __name__ == "__main__":
    main()
