"""Simulator speed: batched stepping, a single Gymnasium step, the oracle on 500 starts.

    python benchmarks/bench_sim.py [--env highrise] [--band mmwave]

Targets (issue 3, 2-core machine): >= 1,000,000 UAV-steps/s with 1,000 UAVs; a single
Gymnasium step <= 10 us; the oracle for the 500 evaluation starts <= 1 s. Each figure comes with
a reference measured in the same process (NumPy stepping, gymnasium's CartPole step, the
pure-Python exhaustive BFS of the tests), since the machine is noisy.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def numpy_step(world, x0, off, steps, failures, actions):
    """The same transition written with NumPy array operations (the reference)."""
    cand = off + world.moves[actions]
    pos = x0 + world.step_m * cand
    inside = (pos >= 0).all(1) & (pos < world.area_m).all(1)
    ix, iy = world.cell_of(pos[:, 0], pos[:, 1])
    ok = inside & (world.no_fly[iy, ix] == 0)
    off[ok] = cand[ok]
    pos = x0 + world.step_m * off
    ix, iy = world.cell_of(pos[:, 0], pos[:, 1])
    d = world.failure[iy, ix]
    steps += 1
    failures += d
    cost = (
        world.move_penalty
        + np.hypot(pos[:, 0] - world.goal_m[0], pos[:, 1] - world.goal_m[1]) / world.area_m
    )
    return -(cost + world.failure_penalty * d), world.in_goal(pos[:, 0], pos[:, 1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="highrise")
    ap.add_argument("--band", default="mmwave")
    ap.add_argument("--workdir", default="uavtl-work")
    args = ap.parse_args()

    import gymnasium as gym
    from _common import machine, peak_rss_mib

    from tests.test_oracle import plain_bfs
    from uavtl_cli.evaluation.rollout import evaluation_starts
    from uavtl_cli.policies.oracle import oracle_steps
    from uavtl_cli.sim.core import UAVBatch
    from uavtl_cli.sim.env import UAVPathEnv, load_world

    world = load_world(args.env, args.band, workdir=args.workdir)
    print(f"machine: {machine()}; {args.env}/{args.band}")

    n, reps = 1000, 2000
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 4, (reps, n))
    starts = evaluation_starts(world, n, 1)
    batch = UAVBatch(world, n)
    batch.reset(starts)
    batch.step(actions[0])  # compile / load cache
    t0 = time.perf_counter()
    for r in range(reps):
        if r % 100 == 0:  # keep every UAV flying: restart before N_max
            batch.reset(starts)
        batch.step(actions[r])
    numba_rate = n * reps / (time.perf_counter() - t0)
    off = np.zeros((n, 2), dtype=np.int64)
    st, fa = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    t0 = time.perf_counter()
    for r in range(reps // 10):
        numpy_step(world, starts, off, st, fa, actions[r])
    numpy_rate = n * (reps // 10) / (time.perf_counter() - t0)
    print(
        f"batched stepping, {n} UAVs: {numba_rate / 1e6:.1f} M UAV-steps/s "
        f"(NumPy reference {numpy_rate / 1e6:.2f} M/s, ratio {numba_rate / numpy_rate:.1f}x)"
    )

    env = UAVPathEnv(world=world)
    env.reset(seed=0)
    k = 200_000
    acts = rng.integers(0, 4, k).tolist()
    t0 = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    ours = (time.perf_counter() - t0) / k * 1e6
    cart = gym.make("CartPole-v1").unwrapped
    cart.reset(seed=0)
    t0 = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = cart.step(a % 2)
        if term or trunc:
            cart.reset()
    ref = (time.perf_counter() - t0) / k * 1e6
    print(
        f"single Gymnasium step (incl. resets): {ours:.2f} us "
        f"(CartPole-v1 step {ref:.2f} us, ratio {ours / ref:.2f})"
    )

    eval_starts = evaluation_starts(world, 500, 20220501)
    oracle_steps(world, eval_starts[:2])  # compile / load cache
    t0 = time.perf_counter()
    best = oracle_steps(world, eval_starts)
    t_oracle = time.perf_counter() - t0
    t0 = time.perf_counter()
    plain = [plain_bfs(world, s) for s in eval_starts[:5]]
    t_plain = (time.perf_counter() - t0) / 5 * 500
    assert plain == best[:5].tolist()
    print(
        f"oracle, 500 starts: {t_oracle:.3f} s, success {np.mean(best >= 0):.3f} "
        f"(plain Python BFS, extrapolated from 5 starts: {t_plain:.1f} s, "
        f"ratio {t_plain / t_oracle:.0f}x)"
    )
    print(f"peak RSS {peak_rss_mib():.0f} MiB")


if __name__ == "__main__":
    main()
