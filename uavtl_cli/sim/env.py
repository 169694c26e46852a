"""The Gymnasium view of the simulator (docs/model.md, section 6): one UAV of a batch of size one.

``gymnasium.make("uavtl/UAVPath-v0", env="highrise", band="sub6", seed=0, workdir=...)`` builds
(or reuses) the city and returns this environment. ``info`` carries ``cost`` (c),
``constraint_cost`` (d = F(q')), ``failures_so_far`` and, at the end, ``is_success``; the reward
-(c + lambda_d d) is for unconstrained agents. ``gymnasium.make_vec`` with the same id gives
the native vector env (``sim/vector_env.py``); docs/environment.md describes both.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uavtl_cli.config.workdir import resolve_workdir
from uavtl_cli.errors import BadInputError, EnvArgumentError
from uavtl_cli.sim.core import UAVBatch, _step_kernel
from uavtl_cli.sim.world import World, sample_starts, world_from_city

ENV_ID = "uavtl/UAVPath-v0"


def load_world(
    env: str = "highrise",
    band: str = "sub6",
    seed: int | None = None,
    workdir: str | Path | None = None,
    scenario: str | Path | None = None,
    d_th: int | None = None,
    samples: int | None = None,
) -> World:
    """Build or reuse the city map in ``workdir`` and return one band's world. A bad band,
    scenario or ``d_th`` is an EnvArgumentError (a ValueError with a one-line message); a
    damaged map file stays the cache's own error."""
    from uavtl_cli.config.scenario import load_scenario, with_overrides
    from uavtl_cli.maps.builder import BANDS
    from uavtl_cli.maps.cache import default_map_path, ensure_city_map

    if band not in BANDS:
        raise EnvArgumentError(f"unknown band {band!r} (choose from {', '.join(BANDS)})")
    try:
        cfg = load_scenario(None if scenario else env, scenario)
        overrides = {k: v for k, v in (("seed", seed), ("map.samples", samples)) if v is not None}
        if overrides:
            cfg = with_overrides(cfg, overrides)
    except BadInputError as exc:
        raise EnvArgumentError(str(exc)) from None
    path = default_map_path(resolve_workdir(workdir), cfg)
    city, _ = ensure_city_map(cfg, path, ["sub6", "mmwave"])
    try:
        return world_from_city(city, band, d_th)
    except BadInputError as exc:
        raise EnvArgumentError(str(exc)) from None


def start_option(value, n: int | None = None) -> np.ndarray:
    """``options["start"]`` as float64: an (x, y) pair, or for ``n`` sub-envs also (n, 2) rows.
    Anything else is a one-line EnvArgumentError, not a reshape error from NumPy."""
    shapes = "(2,)" if n is None else f"(2,) or ({n}, 2)"
    try:
        start = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise EnvArgumentError(
            f"options['start'] must be numbers of shape {shapes} [m], got {value!r}"
        ) from None
    if start.shape != (2,) and (n is None or start.shape != (n, 2)):
        raise EnvArgumentError(
            f"options['start'] must have shape {shapes} [m], got shape {start.shape}"
        )
    return start


class UAVPathEnv(gym.Env):
    """Fly from a random start to the goal; the map is hidden, the position is observed."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        env: str = "highrise",
        band: str = "sub6",
        seed: int | None = None,
        workdir: str | Path | None = None,
        world: World | None = None,
        scenario: str | Path | None = None,
        d_th: int | None = None,
    ):
        self.world = (
            world if world is not None else load_world(env, band, seed, workdir, scenario, d_th)
        )
        self._batch = UAVBatch(self.world, 1)
        self._actions = np.zeros(1, dtype=np.int64)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Discrete(self.world.n_actions)
        b = self._batch
        # Pre-bound kernel arguments: a step is one compiled call and a few scalar reads.
        self._args = (
            b.start[:, 0],
            b.start[:, 1],
            b.offset,
            b.steps,
            b.failures,
            b.done,
            b.reached_goal,
            self._actions,
            *b._const,
            *vars(b._out).values(),
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options and "start" in options:
            start = start_option(options["start"]).reshape(1, 2)
        else:
            start = sample_starts(self.world, 1, self.np_random)
        obs = self._batch.reset(start)[0]
        # start_m is an array so that vector envs batch it as (n, 2), not as an object array
        return obs, {"failures_so_far": 0, "start_m": start[0].copy()}

    def step(self, action):
        if self._batch.done[0]:
            raise RuntimeError("step() called after the episode ended; call reset()")
        if not self.action_space.contains(action):  # the kernel would read past its table
            raise ValueError(f"invalid action {action!r} for {self.action_space}")
        self._actions[0] = action
        _step_kernel(*self._args)
        out, b = self._batch._out, self._batch
        obs = out.observation[0].copy()
        terminated, truncated = bool(out.terminated[0]), bool(out.truncated[0])
        failures = int(b.failures[0])
        info = {
            "cost": out.cost.item(),
            "constraint_cost": out.constraint_cost.item(),
            "failures_so_far": failures,
        }
        if terminated or truncated:
            info["is_success"] = bool(b.reached_goal[0]) and failures <= self.world.failure_budget
        return obs, out.reward.item(), terminated, truncated, info
