"""N UAVs as one Gymnasium vector env: the batched kernel with the autoreset compiled in.

``gymnasium.make_vec("uavtl/UAVPath-v0", num_envs=N, vectorization_mode="vector_entry_point",
env="highrise", band="sub6")`` returns this class. It equals ``SyncVectorEnv`` over N
``UAVPathEnv`` in ``AutoresetMode.SAME_STEP`` step for step (observations, rewards, flags,
``info`` with its ``_key`` masks, ``final_obs`` and ``final_info``) for the same seeds, and
runs 5x (N = 1) to 300x (N = 1024) as fast (benchmarks/bench_sim.py).

SAME_STEP, not NEXT_STEP: every transition a step returns is real (the final one's next state
is ``info["final_obs"]``), so a replay buffer stores every step and needs no mask of reset
steps, as in SB3's VecEnv and CleanRL's DQN; and the reset runs inside the same compiled call.

The start of sub-env i is drawn from its own generator (``seed + i`` on ``reset(seed=seed)``,
as SyncVectorEnv seeds its envs) with the draws of ``sample_starts(world, 1, rng)``: the kernel
calls the generator's own C ``next_double`` through its ctypes address, so the streams stay
NumPy's, and a Python loop over the finished sub-envs is not needed.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba as nb
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from uavtl_cli.errors import BadInputError, EnvArgumentError
from uavtl_cli.sim.core import UAVBatch, _step_kernel
from uavtl_cli.sim.env import load_world, start_option
from uavtl_cli.sim.world import World

# sample_starts(world, 1, rng) draws 2 * 1 + 8 candidates per round; the kernel draws the same.
_CANDIDATES = 10


@intrinsic
def _next_double(typingctx, fn_addr, state_addr):
    """Call a NumPy bit generator's ``next_double(state)`` given both addresses as integers
    (an address, unlike a ctypes global, leaves the kernels cacheable)."""
    sig = types.float64(types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.DoubleType(), [ptr])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, [builder.inttoptr(args[1], ptr)])

    return sig, codegen


@nb.njit(cache=True)
def _draw_start(fn, state, area, cell, failure, no_fly, goal_x, goal_y, goal_w):
    """``sample_starts(world, 1, rng)[0]`` draw for draw: rounds of ten uniform candidates, the
    first one outside failure, no-fly and goal cells wins, the round is drawn in full."""
    ny, nx = failure.shape
    while True:
        found = False
        bx = 0.0
        by = 0.0
        for _ in range(_CANDIDATES):
            x = 0.0 + area * _next_double(fn, state)
            y = 0.0 + area * _next_double(fn, state)
            if found:
                continue
            ix = min(int(np.floor(x / cell)), nx - 1)
            iy = min(int(np.floor(y / cell)), ny - 1)
            in_goal = abs(x - goal_x) <= goal_w and abs(y - goal_y) <= goal_w
            if failure[iy, ix] == 0 and no_fly[iy, ix] == 0 and not in_goal:
                found = True
                bx = x
                by = y
        if found:
            return bx, by


# Rows of the blocks a step writes (fresh each step, so the arrays handed out are never reused).
# float64: reward, cost, constraint_cost, then final_info's cost and constraint_cost.
_F_REWARD, _F_COST, _F_CONSTRAINT, _F_FINAL_COST, _F_FINAL_CONSTRAINT = range(5)
# bool: terminated, truncated, the masks of cost and constraint_cost (not finished), the mask of
# failures_so_far (all), seven copies of the finished mask, final_info's is_success.
_B_TERM, _B_TRUNC, _B_COST, _B_CONSTRAINT, _B_ALL, _B_DONE = range(6)
_N_DONE_MASKS = 7
_B_SUCCESS = _B_DONE + _N_DONE_MASKS
# int64: failures_so_far (0 after a reset), final_info's failures_so_far.
_I_FAILURES, _I_FINAL_FAILURES = range(2)


@nb.njit(cache=True)
def _restart(k, x, y, x0, y0, off, steps, failures, done, reached, obs, start_m, area):
    x0[k] = x
    y0[k] = y
    off[k, 0] = 0
    off[k, 1] = 0
    steps[k] = 0
    failures[k] = 0
    done[k] = False
    reached[k] = False
    obs[k, 0] = x / area
    obs[k, 1] = y / area
    start_m[k, 0] = x
    start_m[k, 1] = y


@nb.njit(cache=True)
def _reset_kernel(
    mask, given, use_given, fn, states, x0, y0, off, steps, failures, done, reached, obs, start_m,
    area, cell, failure, no_fly, goal_x, goal_y, goal_w, step_m,
):  # fmt: skip
    """Restart the masked sub-envs at ``given`` starts or at starts drawn from their streams;
    the others keep flying and report where they are (as UAVBatch.observations)."""
    for k in range(x0.shape[0]):
        if not mask[k]:
            obs[k, 0] = (x0[k] + step_m * off[k, 0]) / area
            obs[k, 1] = (y0[k] + step_m * off[k, 1]) / area
            start_m[k, 0] = 0.0
            start_m[k, 1] = 0.0
        elif use_given:
            _restart(k, given[k, 0], given[k, 1], x0, y0, off, steps, failures, done, reached,
                     obs, start_m, area)  # fmt: skip
        else:
            x, y = _draw_start(fn, states[k], area, cell, failure, no_fly, goal_x, goal_y, goal_w)
            _restart(k, x, y, x0, y0, off, steps, failures, done, reached, obs, start_m, area)


@nb.njit(cache=True)
def _vec_step_kernel(
    x0, y0, off, steps, failures, done, reached, actions,
    moves, step_m, area, cell, failure, no_fly, goal_x, goal_y, goal_w, max_steps, budget,
    move_penalty, failure_penalty, terminate_on_violation,
    fn, states, fl, bo, it, obs, start_m, final_obs,
):  # fmt: skip
    """One step of every sub-env, then SAME_STEP autoreset of the finished ones, writing the
    blocks ``fl``, ``bo``, ``it`` (rows above) and ``obs``, ``start_m``, ``final_obs``. Returns
    the number finished, or -1 - k if action k is outside the move table (nothing is stepped)."""
    n_actions = moves.shape[0]
    for k in range(actions.shape[0]):
        if actions[k] < 0 or actions[k] >= n_actions:
            return -1 - k
    cost = fl[_F_COST]
    constraint = fl[_F_CONSTRAINT]
    terminated = bo[_B_TERM]
    truncated = bo[_B_TRUNC]
    _step_kernel(
        x0, y0, off, steps, failures, done, reached, actions,
        moves, step_m, area, cell, failure, no_fly, goal_x, goal_y, goal_w, max_steps, budget,
        move_penalty, failure_penalty, terminate_on_violation,
        fl[_F_REWARD], cost, constraint, terminated, truncated, obs,
    )  # fmt: skip
    n_done = 0
    for k in range(x0.shape[0]):
        fin = terminated[k] or truncated[k]
        bo[_B_COST, k] = not fin
        bo[_B_CONSTRAINT, k] = not fin
        bo[_B_ALL, k] = True
        for r in range(_B_DONE, _B_DONE + _N_DONE_MASKS):
            bo[r, k] = fin
        if not fin:
            fl[_F_FINAL_COST, k] = 0.0
            fl[_F_FINAL_CONSTRAINT, k] = 0.0
            bo[_B_SUCCESS, k] = False
            it[_I_FAILURES, k] = failures[k]
            it[_I_FINAL_FAILURES, k] = 0
            start_m[k, 0] = 0.0
            start_m[k, 1] = 0.0
            final_obs[k, 0] = 0.0
            final_obs[k, 1] = 0.0
            continue
        n_done += 1
        final_obs[k, 0] = obs[k, 0]
        final_obs[k, 1] = obs[k, 1]
        fl[_F_FINAL_COST, k] = cost[k]
        fl[_F_FINAL_CONSTRAINT, k] = constraint[k]
        cost[k] = 0.0  # as SyncVectorEnv: the reset's info has no cost
        constraint[k] = 0.0
        bo[_B_SUCCESS, k] = reached[k] and failures[k] <= budget
        it[_I_FINAL_FAILURES, k] = failures[k]
        it[_I_FAILURES, k] = 0
        x, y = _draw_start(fn, states[k], area, cell, failure, no_fly, goal_x, goal_y, goal_w)
        _restart(k, x, y, x0, y0, off, steps, failures, done, reached, obs, start_m, area)
    return n_done


def _next_double_address() -> int:
    """Address of PCG64's C ``next_double`` (the bit generator ``seeding.np_random`` makes)."""
    bitgen = np.random.PCG64(0)
    return ctypes.cast(bitgen.ctypes.next_double, ctypes.c_void_p).value


class UAVPathVectorEnv(VectorEnv):
    """``num_envs`` copies of ``UAVPathEnv`` in one world, stepped by one compiled call."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        env: str = "highrise",
        band: str = "sub6",
        seed: int | None = None,
        workdir: str | Path | None = None,
        world: World | None = None,
        scenario: str | Path | None = None,
        d_th: int | None = None,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise EnvArgumentError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if num_envs < 1:
            raise EnvArgumentError(f"num_envs must be >= 1, got {num_envs}")
        self.num_envs = n = int(num_envs)
        self.world = (
            world if world is not None else load_world(env, band, seed, workdir, scenario, d_th)
        )
        w = self.world
        self.single_observation_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        self.single_action_space = spaces.Discrete(w.n_actions)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)

        self._batch = b = UAVBatch(w, n)  # the flight state; its own output buffers go unused
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._states = np.zeros(n, dtype=np.uint64)  # each generator's bit-generator state
        self._fn = np.uint64(_next_double_address())
        self._started = False
        self._has_free_cell = not (w.failure.astype(bool) | w.no_fly.astype(bool)).all()
        # Pre-bound kernel arguments (as in UAVPathEnv): a step is one compiled call.
        self._state = (b.start[:, 0], b.start[:, 1], b.offset, b.steps, b.failures, b.done)
        self._state += (b.reached_goal,)
        self._step_const = (*b._const, self._fn, self._states)
        # the map's part of the batch's kernel arguments (area .. goal half width), then the step
        self._map_args = (*b._const[2:9], w.step_m)

    def _seed(self, seed: int | list[int | None] | None, mask: np.ndarray) -> None:
        """One generator per sub-env: ``seed + i`` for an int, a list's i-th entry, or (None,
        or never seeded) fresh entropy, as SyncVectorEnv's sub-envs get."""
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise EnvArgumentError(
                    f"a list of seeds must have num_envs={n} entries, got {len(seeds)}"
                )
        for i in np.flatnonzero(mask):
            if seeds[i] is not None or self._rngs[i] is None:
                rng, _ = seeding.np_random(seeds[i])
                self._rngs[i] = rng
                self._states[i] = rng.bit_generator.ctypes.state_address

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-env (or those of ``options["reset_mask"]``). ``options["start"]`` is
        one (x, y) start [m] for all of them or (num_envs, 2) rows, one each."""
        n = self.num_envs
        options = options or {}
        mask = np.ones(n, dtype=np.bool_)
        if "reset_mask" in options:
            mask = options["reset_mask"]
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,)):
                raise EnvArgumentError(
                    f"options['reset_mask'] must be a bool array of shape ({n},), got {mask!r}"
                )
            if not mask.any():
                raise EnvArgumentError("options['reset_mask'] must reset at least one sub-env")
        given = np.zeros((n, 2))
        use_given = "start" in options
        if use_given:
            given[:] = start_option(options["start"], n)
            area = self.world.area_m
            if not (np.isfinite(given).all() and (given >= 0.0).all() and (given <= area).all()):
                raise EnvArgumentError(f"options['start'] must lie inside the {area:g} m area")
        elif not self._has_free_cell:
            w = self.world
            raise BadInputError(f"{w.env}/{w.band}: no cell is free of radio failure")
        self._seed(seed, mask)
        obs = np.empty((n, 2), dtype=np.float32)
        start_m = np.empty((n, 2))
        _reset_kernel(
            mask, given, use_given, self._fn, self._states, *self._state, obs, start_m,
            *self._map_args,
        )  # fmt: skip
        self._started = True
        info = {
            "failures_so_far": np.zeros(n, dtype=np.int64),
            "_failures_so_far": mask.copy(),
            "start_m": start_m,
            "_start_m": mask.copy(),
        }
        return obs, info

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env; a finished one restarts in the same call (SAME_STEP), its last
        observation and info in ``info["final_obs"]`` and ``info["final_info"]``."""
        if not self._started:
            raise RuntimeError("step() called before reset()")
        n = self.num_envs
        a = actions
        if not (isinstance(a, np.ndarray) and a.dtype == np.int64):
            a = np.asarray(actions)
            if not np.issubdtype(a.dtype, np.integer):
                raise ValueError(f"actions must be integers, got dtype {a.dtype}")
            a = a.astype(np.int64)
        if a.shape != (n,):
            raise ValueError(f"actions must have shape ({n},), got {a.shape}")
        fl = np.empty((5, n))
        bo = np.empty((_B_SUCCESS + 1, n), dtype=np.bool_)
        it = np.empty((2, n), dtype=np.int64)
        obs = np.empty((n, 2), dtype=np.float32)
        start_m = np.empty((n, 2))
        final_obs = np.empty((n, 2), dtype=np.float32)
        n_done = _vec_step_kernel(
            *self._state, a, *self._step_const, fl, bo, it, obs, start_m, final_obs
        )
        if n_done < 0:
            k = -1 - n_done
            top = self.world.n_actions - 1
            raise ValueError(f"invalid action {int(a[k])} for sub-env {k} (must be in 0..{top})")
        info: dict[str, Any] = {}
        if n_done < n:  # as SyncVectorEnv: a key is there when some sub-env has it
            info["cost"] = fl[_F_COST]
            info["_cost"] = bo[_B_COST]
            info["constraint_cost"] = fl[_F_CONSTRAINT]
            info["_constraint_cost"] = bo[_B_CONSTRAINT]
        info["failures_so_far"] = it[_I_FAILURES]
        info["_failures_so_far"] = bo[_B_ALL]
        if n_done:
            d = _B_DONE
            info["start_m"] = start_m
            info["_start_m"] = bo[d]
            objs = np.empty(n, dtype=object)  # None where the sub-env did not finish
            for k in np.flatnonzero(bo[d]):
                objs[k] = final_obs[k]
            info["final_obs"] = objs
            info["_final_obs"] = bo[d + 1]
            info["final_info"] = {
                "cost": fl[_F_FINAL_COST],
                "_cost": bo[d + 2],
                "constraint_cost": fl[_F_FINAL_CONSTRAINT],
                "_constraint_cost": bo[d + 3],
                "failures_so_far": it[_I_FINAL_FAILURES],
                "_failures_so_far": bo[d + 4],
                "is_success": bo[_B_SUCCESS],
                "_is_success": bo[d + 5],
            }
            info["_final_info"] = bo[d + 6]
        return obs, fl[_F_REWARD], bo[_B_TERM], bo[_B_TRUNC], info


def first_episode_success(
    act: Callable[[np.ndarray], np.ndarray], world: World, starts: np.ndarray
) -> float:
    """Share of ``starts`` from which ``act`` (observations -> actions) succeeds: one sub-env
    per start, each one's first episode counted (the vector env restarts it after that)."""
    vec = UAVPathVectorEnv(num_envs=len(starts), world=world)
    obs, _ = vec.reset(seed=0, options={"start": starts})
    success = np.full(len(starts), -1)
    while (success < 0).any():
        obs, _, _, _, info = vec.step(act(obs))
        if "final_info" in info:
            first = info["_final_info"] & (success < 0)
            success[first] = info["final_info"]["is_success"][first]
    return float(success.mean())
