"""Simulator speed: batched stepping, a single Gymnasium step, the vector env, the oracle.

    python benchmarks/bench_sim.py [--env highrise] [--band mmwave] [--quick]

Targets (docs/performance.md, 2-core machine): >= 1,000,000 UAV-steps/s with 1,000 UAVs; a single
Gymnasium step <= 10 us; the oracle for the 500 evaluation starts <= 1 s. The vector env
(``gym.make_vec``'s vector entry point): >= 10 M steps/s at N = 1024 through ``step(actions)``,
and >= 50x gymnasium's SyncVectorEnv over single envs at the same N. Each figure comes with a
reference measured in the same process (NumPy stepping, gymnasium's CartPole step and CartPole
vector env, SyncVectorEnv, the pure-Python exhaustive BFS of the tests), since the machine is
noisy. ``--quick`` runs a tenth of the steps (a look in seconds, not a measurement).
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


def vector_steps_per_s(vec, actions: np.ndarray) -> float:
    """Sub-env steps per second of ``vec.step`` over pre-drawn actions (reps, N), after one
    warm-up step (compilation or cache load) and a seeded reset."""
    vec.reset(seed=0)
    vec.step(actions[0])
    t0 = time.perf_counter()
    for a in actions:
        vec.step(a)
    return actions.size / (time.perf_counter() - t0)


def vector_table(world, scale: float) -> None:
    """The native vector env against SyncVectorEnv over UAVPathEnv (same autoreset mode) and
    CartPole-v1's own vector env, at N = 1, 64, 1024."""
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    from uavtl_cli.sim.env import UAVPathEnv
    from uavtl_cli.sim.vector_env import UAVPathVectorEnv

    rng = np.random.default_rng(1)
    print("vector env, steps/s over all sub-envs (random actions pre-drawn):")
    print("     N |  uavtl vector | SyncVectorEnv (steps) |  ratio | CartPole-v1 vector |  ratio")
    # steps per N: about a second each for ours and CartPole's; SyncVectorEnv is ~100x slower
    for n, reps, sync_reps in ((1, 20_000, 5_000), (64, 10_000, 200), (1024, 3_000, 30)):
        reps, sync_reps = max(int(reps * scale), 2), max(int(sync_reps * scale), 2)
        acts = rng.integers(0, world.n_actions, (reps, n))
        ours = vector_steps_per_s(UAVPathVectorEnv(num_envs=n, world=world), acts)
        sync = SyncVectorEnv(
            [lambda: UAVPathEnv(world=world) for _ in range(n)],
            autoreset_mode=AutoresetMode.SAME_STEP,
        )
        theirs = vector_steps_per_s(sync, acts[:sync_reps])
        cart = gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")
        cart_rate = vector_steps_per_s(cart, acts % 2)
        print(
            f"{n:6d} | {ours / 1e6:8.2f} M/s | {theirs / 1e6:9.3f} M/s ({sync_reps:5d}) | "
            f"{ours / theirs:5.0f}x | {cart_rate / 1e6:14.2f} M/s | {ours / cart_rate:5.2f}x"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="highrise")
    ap.add_argument("--band", default="mmwave")
    ap.add_argument("--workdir", default="uavtl-work")
    ap.add_argument("--quick", action="store_true", help="a tenth of the steps, for a look")
    args = ap.parse_args()
    scale = 0.1 if args.quick else 1.0

    import gymnasium as gym
    from _common import machine, peak_rss_mib

    from tests.test_oracle import plain_bfs
    from uavtl_cli.evaluation.rollout import evaluation_starts
    from uavtl_cli.policies.oracle import oracle_steps
    from uavtl_cli.sim.core import UAVBatch
    from uavtl_cli.sim.env import UAVPathEnv, load_world

    world = load_world(args.env, args.band, workdir=args.workdir)
    print(f"machine: {machine()}; {args.env}/{args.band}")

    n, reps = 1000, int(2000 * scale)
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
    k = int(200_000 * scale)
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

    vector_table(world, scale)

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
