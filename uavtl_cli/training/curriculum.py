"""The training curriculum of long missions: resolving its defaults for one algorithm and world.

A share of the robust agent's training episodes starts far from the goal (docs/training.md,
"The pair"): with wider Q networks it was better than or level with uniform starts on seven
runs of the three cities and safer in training on six. The dueling agent's epsilon-greedy flights
broke the budget twice as often with it, so its default stays uniform. "Far" is relative to the
world: a share of the longest mission it can hold (N_max, or the farthest point of the area if
that is nearer), so one default serves the paper's worlds (70 of 100 moves, the value measured)
and a small test map alike.
"""

from __future__ import annotations

import numpy as np

from uavtl_cli.sim.world import World, check_far_starts

# long_start_share: null resolves to this per algorithm
DEFAULT_LONG_START_SHARE = {"robust": 0.3, "dueling": 0.0}
# long_start_min_steps: null resolves to this share of the longest mission the world holds
LONG_START_FRACTION = 0.7


def longest_mission(world: World) -> int:
    """Free-space moves of the longest mission that fits: N_max, or fewer where every point of
    the area is nearer the goal (the farthest point of a square from a square is a corner)."""
    a = world.area_m
    corners = np.array([[0.0, 0.0], [a, 0.0], [0.0, a], [a, a]])
    return int(min(world.max_steps, world.free_space_moves(corners).max()))


def resolve_long_starts(tcfg: dict, world: World) -> dict:
    """``tcfg`` with ``long_start_share`` and ``long_start_min_steps`` set (a null is the
    default for ``tcfg['algo']`` and ``world``), checked against the world before a run folder
    is written. Explicit values are kept."""
    out = dict(tcfg)
    if out["long_start_share"] is None:
        out["long_start_share"] = DEFAULT_LONG_START_SHARE[out["algo"]]
    if out["long_start_min_steps"] is None:
        out["long_start_min_steps"] = max(1, round(LONG_START_FRACTION * longest_mission(world)))
    if out["long_start_share"] > 0.0:
        check_far_starts(world, out["long_start_min_steps"])
    return out


__all__ = [
    "DEFAULT_LONG_START_SHARE",
    "LONG_START_FRACTION",
    "longest_mission",
    "resolve_long_starts",
]
