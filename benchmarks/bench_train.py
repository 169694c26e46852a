"""Training speed: gradient updates per second per algorithm, the cost of one training step,
where the time goes, and peak memory.

    python benchmarks/bench_train.py [--env highrise] [--updates 300] [--profile] [--threads 1]
        [--replay 5000] [--samples J] [--init-steps N]

Target (docs/performance.md): a paper-setting robust DDQN run at sub6 (5000 episodes) in <= 20
minutes on this 2-core machine, peak memory <= 2 GiB; "paper-setting" is
benchmarks/paper_networks.yaml (the paper's Q widths, one Q_D, uncut targets, uniform starts), which
the default exceeds. The reference is one Adam update of a plain 512-256-128-128 MLP on a batch of
32, in the same process.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="highrise")
    ap.add_argument("--updates", type=int, default=300)
    ap.add_argument("--workdir", default="uavtl-work")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument(
        "--replay", type=int, default=5000, help="transitions in each agent's replay before timing"
    )
    ap.add_argument("--samples", type=int, help="J of the map build [default: the scenario's]")
    ap.add_argument(
        "--init-steps", type=int, help="robust.init_steps of the robust variants (a quick look)"
    )
    ap.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch intra-op threads (training uses 1: two were slower, docs/performance.md)",
    )
    args = ap.parse_args()

    from _common import machine, peak_rss_mib

    from uavtl_cli.config.training import resolve_training
    from uavtl_cli.sim.core import UAVBatch
    from uavtl_cli.sim.env import load_world

    torch.set_num_threads(args.threads)
    torch.set_flush_denormal(True)
    world = load_world(args.env, "sub6", workdir=args.workdir, samples=args.samples)
    print(f"machine: {machine()}, torch {torch.__version__} ({args.threads} thread(s))")

    net = torch.nn.Sequential(
        torch.nn.Linear(2, 512),
        torch.nn.ReLU(),
        torch.nn.Linear(512, 256),
        torch.nn.ReLU(),
        torch.nn.Linear(256, 128),
        torch.nn.ReLU(),
        torch.nn.Linear(128, 128),
        torch.nn.ReLU(),
        torch.nn.Linear(128, 4),
    )
    opt = torch.optim.Adam(net.parameters(), foreach=True)
    x = torch.rand(32, 2)
    for _ in range(20):
        opt.zero_grad()
        net(x).pow(2).mean().backward()
        opt.step()
    t0 = time.perf_counter()
    for _ in range(args.updates):
        opt.zero_grad()
        net(x).pow(2).mean().backward()
        opt.step()
    ref = (time.perf_counter() - t0) / args.updates
    print(f"reference MLP update: {ref * 1e3:.2f} ms")

    off = {"policy_process": False}
    variants = (
        ("robust", {"algo": "robust", **off}),
        ("robust, policy process", {"algo": "robust", "policy_process": True}),
        ("robust, one Q_D", {"algo": "robust", "robust": {"twin_constraint": False}, **off}),
        # the paper's Q widths (the default is twice as wide since 2026-12-22, docs/training.md)
        ("robust, paper Q", {"algo": "robust", "robust": {"q_hidden": [64, 64, 32]}, **off}),
        # Q_C's targets uncut (robust.cost_trace_cut, the default 0.5 since 2026-12-23)
        ("robust, uncut", {"algo": "robust", "robust": {"cost_trace_cut": None}, **off}),
        # the training-time target's configuration: the paper's Q widths, one Q_D, uncut targets,
        # uniform starts (benchmarks/paper_networks.yaml), with the policy process like the default
        ("robust, paper", {**paper_networks(), "algo": "robust", "policy_process": True}),
        ("dueling", {"algo": "dueling"}),
    )
    if args.init_steps is not None:
        variants = tuple((label, with_init_steps(cfg, args.init_steps)) for label, cfg in variants)
    trainers = {
        label: filled_trainer(
            world, resolve_training({**cfg, "torch_threads": args.threads}), args.replay
        )
        for label, cfg in variants
    }
    agents = {label: trainer.agent for label, trainer in trainers.items()}
    # Rounds alternate the variants, so that a load change on the shared machine hits them all
    # alike (the twin / one-Q_D ratio is a 10 % effect); the median round is reported.
    rounds = {label: [] for label in agents}
    prof = cProfile.Profile() if args.profile else None
    for _ in range(4):
        for label, agent in agents.items():
            if prof:
                prof.enable()
            t0 = time.perf_counter()
            for _ in range(max(1, args.updates // 4)):
                agent.learn()
            rounds[label].append((time.perf_counter() - t0) / max(1, args.updates // 4))
            if prof:
                prof.disable()
    if prof:
        pstats.Stats(prof).sort_stats("tottime").print_stats(12)
    # Whole training steps (act, simulate, store, learn) as the training loop runs them: inside
    # an episode the policy process acts ahead and overlaps its step with the parent's acting
    # and sampling, which ``learn`` alone does not show.
    batch = UAVBatch(world, 1)
    step_rounds = {label: [] for label in agents}
    for _ in range(4):
        for label, trainer in trainers.items():
            step_rounds[label].append(seconds_per_step(trainer, batch, max(1, args.updates // 4)))
    rng = np.random.default_rng(1)
    obs = rng.uniform(0.0, 1.0, 2).astype(np.float32)
    for label, agent in agents.items():
        learn = float(np.median(rounds[label]))
        t0 = time.perf_counter()
        for _ in range(args.updates):
            agent.explore(obs, 0)
        act = (time.perf_counter() - t0) / args.updates
        if label == "robust":
            part = policy_part_ms(agent, args.updates)
            print(
                f"robust   policy network alone (pi_B at s and s', distillation forward, backward "
                f"and Adam): {part:.2f} ms = {part / (learn * 1e3):.0%} of the update"
            )
        steps = 5000 * 63  # 5000 episodes of about 63 steps (highrise runs: 315,471)
        step = float(np.median(step_rounds[label]))
        print(
            f"{label:<15} {1 / learn:7.0f} updates/s ({learn * 1e3:.2f} ms, {learn / ref:.1f}x the "
            f"reference) + acting {act * 1e3:.2f} ms; a whole training step {step * 1e3:.2f} ms "
            f"-> a 5000-episode run of ~{steps} steps needs about {steps * step / 60:.0f} min"
        )
    twin = [a / b for a, b in zip(rounds["robust"], rounds["robust, one Q_D"], strict=True)]
    print(f"twin Q_D (the default) / one Q_D per update: {', '.join(f'{r:.2f}' for r in twin)}")
    split = [a / b for a, b in zip(rounds["robust"], rounds["robust, policy process"], strict=True)]
    print(
        "in-process / policy process (the default on 2+ cores) per update: "
        f"{', '.join(f'{r:.2f}' for r in split)}"
    )
    wide = [a / b for a, b in zip(rounds["robust"], rounds["robust, paper Q"], strict=True)]
    print(
        "the default's Q (128-128-64) / the paper's 64-64-32 per update: "
        f"{', '.join(f'{r:.2f}' for r in wide)}"
    )
    cut = [a / b for a, b in zip(rounds["robust"], rounds["robust, uncut"], strict=True)]
    print(
        "the default's trace cut (cost_trace_cut 0.5) / uncut targets per update: "
        f"{', '.join(f'{r:.2f}' for r in cut)}"
    )
    paper = step_rounds["robust, policy process"], step_rounds["robust, paper"]
    print(
        "the default / the paper's settings (both with the policy process) per whole training "
        f"step: {', '.join(f'{a / b:.2f}' for a, b in zip(*paper, strict=True))}"
    )
    whole = step_rounds["robust"], step_rounds["robust, policy process"]
    print(
        "in-process / policy process per whole training step: "
        f"{', '.join(f'{a / b:.2f}' for a, b in zip(*whole, strict=True))}"
    )
    for agent in agents.values():
        agent.close()
    print(f"peak RSS {peak_rss_mib():.0f} MiB")


def paper_networks() -> dict:
    """The keys of benchmarks/paper_networks.yaml, the timing target's configuration."""
    import yaml

    return yaml.safe_load((Path(__file__).resolve().parent / "paper_networks.yaml").read_text())


def with_init_steps(cfg: dict, steps: int) -> dict:
    """``cfg`` with ``robust.init_steps`` set, for a robust variant (a dueling one as it is)."""
    if cfg.get("algo") != "robust":
        return cfg
    return {**cfg, "robust": {**cfg.get("robust", {}), "init_steps": steps}}


def filled_trainer(world, cfg: dict, transitions: int = 5000):
    """A ``Trainer`` (its folder is never written) whose agent's replay holds ``transitions``
    real transitions of its behaviour policy, stored by the training loop's own episodes, warmed
    up by 20 updates."""
    from uavtl_cli.sim.core import UAVBatch
    from uavtl_cli.training.curriculum import resolve_long_starts
    from uavtl_cli.training.loop import Trainer
    from uavtl_cli.training.runs import RunDir

    cfg = resolve_long_starts(cfg, world)  # the curriculum's nulls, as run_training does
    unused = RunDir(Path(tempfile.gettempdir()) / "uavtl-bench-unused-run")
    trainer = Trainer(unused, {**cfg, "learning_starts": 10**9}, world, {"episodes": 40, "seed": 1})
    agent, batch = trainer.agent, UAVBatch(world, 1)
    while agent.replay.size < transitions:
        trainer.run_episode(batch)
        agent.end_episode()
    agent.cfg = trainer.cfg = cfg  # learning from here on
    for _ in range(20):
        agent.learn()
    return trainer


def seconds_per_step(trainer, batch, steps: int) -> float:
    """Whole episodes of the training loop (act, simulate, store, learn), at least ``steps``
    steps: inside an episode the policy process overlaps its step with the acting."""
    t0, done = time.perf_counter(), 0
    while done < steps:
        done += trainer.run_episode(batch)["steps"]
        trainer.agent.end_episode()
    return (time.perf_counter() - t0) / done


def policy_part_ms(agent, updates: int) -> float:
    """The robust update's share that the paper's 7-layer policy network costs by itself: the
    baseline pi_B at s and s' (2B rows, no grad) and one distillation step on B rows."""
    import torch.nn.functional as F

    rows = agent.cfg["batch_size"]
    feat = agent.policy.encode(torch.rand(2 * rows, 2))
    target = torch.softmax(torch.rand(rows, agent.n_actions), dim=1)

    def step() -> None:
        with torch.no_grad():
            agent.policy_target.head(feat)
        loss = F.cross_entropy(agent.policy.head(feat[:rows]), target)
        agent.policy_opt.zero_grad()
        loss.backward()
        agent.policy_opt.step()

    for _ in range(20):
        step()
    t0 = time.perf_counter()
    for _ in range(updates):
        step()
    return (time.perf_counter() - t0) / updates * 1e3


if __name__ == "__main__":
    main()
