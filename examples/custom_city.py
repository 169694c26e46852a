"""A city of your own: a scenario YAML -> its outage maps, built once and cached -> RL envs.

    python examples/custom_city.py                                  # examples/small_city.yaml
    python examples/custom_city.py --scenario my_city.yaml --band sub6 --workdir WORKDIR

The same steps as ``uavtl build-city --scenario my_city.yaml``: the file is validated against
the schema (docs/scenario-schema.md; a typo names the file and the key), the maps are built or
reused at ``WORKDIR/cities/<name>-seed<seed>.h5``, and the env is made from them. A second run
reuses the file, as does ``gym.make(..., scenario=...)`` with the same workdir.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import uavtl_cli  # noqa: F401  (registers uavtl/UAVPath-v0)
from uavtl_cli.config.scenario import load_scenario
from uavtl_cli.config.workdir import resolve_workdir
from uavtl_cli.maps.cache import default_map_path, ensure_city_map
from uavtl_cli.policies.yardsticks import greedy_actions
from uavtl_cli.sim.env import UAVPathEnv
from uavtl_cli.sim.world import world_from_city


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=Path(__file__).with_name("small_city.yaml"))
    ap.add_argument("--band", default="mmwave", choices=["sub6", "mmwave"])
    ap.add_argument("--workdir", help="where maps are cached (default: uavtl-work)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the episode starts")
    args = ap.parse_args()

    cfg = load_scenario(path=args.scenario)  # defaults filled in, every key checked
    path = default_map_path(resolve_workdir(args.workdir), cfg)
    city, how = ensure_city_map(cfg, path, ["sub6", "mmwave"])
    print(f"{cfg['name']}: map {how} at {path}")
    for band in city.bands:
        failing = world_from_city(city, band).failure.mean()
        threshold = cfg["map"]["outage_threshold"]
        print(f"  {band}: {failing:.1%} of the cells fail (P_out >= {threshold})")

    # An env straight from the map in memory ...
    world = world_from_city(city, args.band)
    env = UAVPathEnv(world=world)
    obs, info = env.reset(seed=args.seed)
    start = info["start_m"]
    total, done = 0.0, False
    while not done:  # fly straight at the goal (the greedy yardstick), blind to the radio
        pos = obs[None, :] * world.area_m
        obs, reward, terminated, truncated, info = env.step(int(greedy_actions(pos, world)[0]))
        total, done = total + reward, terminated or truncated
    print(
        f"  straight at the goal from {np.round(start)} m: return "
        f"{total:.1f}, failures {info['failures_so_far']}, success {info['is_success']}"
    )

    # ... or by id, from the cached file (reused, not rebuilt), one at a time or 16 at once.
    where = {"scenario": args.scenario, "band": args.band, "workdir": args.workdir}
    single = gym.make("uavtl/UAVPath-v0", **where)
    vec = gym.make_vec(
        "uavtl/UAVPath-v0",
        num_envs=16,
        vectorization_mode="vector_entry_point",
        **where,
    )
    assert np.array_equal(single.unwrapped.world.failure, world.failure)
    obs, _ = vec.reset(seed=args.seed)
    actions = np.random.default_rng(args.seed).integers(0, world.n_actions, vec.num_envs)
    obs, reward, *_ = vec.step(actions)
    print(f"  gym.make_vec, 16 sub-envs: observations {obs.shape}, rewards {reward.shape}")


if __name__ == "__main__":
    main()
