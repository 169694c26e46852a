"""Stable-Baselines3 DQN on one uavtl env, with the constraint cost logged beside the return.

    pip install ".[examples]"
    python examples/sb3_dqn.py                        # small_city.yaml, mmWave, 100,000 steps
    python examples/sb3_dqn.py --tiny                 # the same city, 300 steps: seconds
    python examples/sb3_dqn.py --env highrise --band sub6      # a shipped 1 km city

The default is the small example city (examples/small_city.yaml, 44 % of its cells fail at
mmWave): 100,000 steps, about two minutes on one core, learn there, and did not on highrise
(docs/environment.md has both runs).

SB3 sees an ordinary Gymnasium env. ``Monitor`` keeps each episode's ``failures_so_far`` at its
end (the episode's summed constraint cost d, the radio failures) and ``is_success``; a callback
logs the mean of the first as ``rollout/ep_constraint_cost_mean`` beside SB3's return, length
and success rate. The reward -(c + lambda_d d) already prices failures, so this is the
unconstrained baseline. At the end the greedy (argmax) policy flies from fixed evaluation starts
and the uniformly random policy from the same starts is its yardstick.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor

import uavtl_cli  # noqa: F401  (registers uavtl/UAVPath-v0)
from uavtl_cli.evaluation.rollout import evaluation_starts
from uavtl_cli.sim.vector_env import first_episode_success

SMALL_CITY = Path(__file__).with_name("small_city.yaml")


class ConstraintCostLogger(BaseCallback):
    """Log the mean failures per episode over SB3's episode buffer (its last 100 episodes)."""

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        episodes = self.model.ep_info_buffer
        if episodes:
            cost = float(np.mean([ep["failures_so_far"] for ep in episodes]))
            self.logger.record("rollout/ep_constraint_cost_mean", cost)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=SMALL_CITY, help="a scenario YAML")
    ap.add_argument("--env", help="a shipped scenario (highrise, ...) instead of --scenario")
    ap.add_argument("--band", default="mmwave")
    ap.add_argument("--workdir", help="where maps are cached (default: uavtl-work)")
    ap.add_argument("--timesteps", type=int, default=100_000)
    ap.add_argument("--episodes", type=int, default=200, help="evaluation starts")
    ap.add_argument("--log-interval", type=int, default=50, help="episodes between log tables")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tiny", action="store_true", help="300 steps, 20 starts: a smoke run")
    args = ap.parse_args()
    if args.tiny:
        args.timesteps, args.episodes, args.log_interval = 300, 20, 1
    torch.set_num_threads(1)

    city = {"env": args.env} if args.env else {"scenario": args.scenario}
    env = gym.make("uavtl/UAVPath-v0", band=args.band, workdir=args.workdir, **city)
    env = Monitor(env, info_keywords=("failures_so_far", "is_success"))
    model = DQN(
        "MlpPolicy",
        env,
        learning_rate=5e-4,
        buffer_size=100_000,
        learning_starts=min(1_000, args.timesteps // 3),
        batch_size=64,
        target_update_interval=1_000,
        exploration_fraction=0.3,
        policy_kwargs={"net_arch": [128, 128]},
        seed=args.seed,
        verbose=1,
    )
    t0 = time.perf_counter()
    model.learn(args.timesteps, callback=ConstraintCostLogger(), log_interval=args.log_interval)
    print(f"trained {args.timesteps} steps in {time.perf_counter() - t0:.0f} s")

    world = env.unwrapped.world
    starts = evaluation_starts(world, args.episodes, args.seed)
    rng = np.random.default_rng(args.seed)
    greedy = first_episode_success(
        lambda obs: model.predict(obs, deterministic=True)[0], world, starts
    )
    random = first_episode_success(
        lambda obs: rng.integers(0, world.n_actions, len(obs)), world, starts
    )
    print(
        f"success from {len(starts)} evaluation starts ({world.env}/{world.band}): "
        f"greedy DQN {greedy:.3f}, random policy {random:.3f}"
    )


if __name__ == "__main__":
    main()
