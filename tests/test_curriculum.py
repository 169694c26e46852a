"""The long-mission curriculum's defaults: per algorithm, relative to the world, explicit kept."""

from __future__ import annotations

import numpy as np
import pytest

from tests.worlds import make_world
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.training.curriculum import longest_mission, resolve_long_starts


def _brute_force_longest(world) -> int:
    """The most free-space moves from any point of a fine grid over the area, capped at N_max."""
    g = np.linspace(0.0, world.area_m, 201)
    pts = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    return int(min(world.max_steps, world.free_space_moves(pts).max()))


@pytest.mark.parametrize(
    "n, goal, max_steps, directions",
    [(10, (75.0, 75.0), 30, 4), (10, (75.0, 75.0), 8, 4), (20, (30.0, 160.0), 500, 8)],
)
def test_longest_mission_against_a_grid(n, goal, max_steps, directions):
    world = make_world(n=n, goal=goal, max_steps=max_steps, directions=directions)
    assert longest_mission(world) == _brute_force_longest(world)


def test_null_curriculum_resolves_per_algorithm_and_relative_to_the_world():
    # 100 m square, goal (75, 75) +- 10 m, 10 m steps, 4 moves: the corner (0, 0) is 14 moves
    # away, less than N_max = 30, so "far" is 0.7 x 14 = 10 moves
    world = make_world(max_steps=30)
    robust = resolve_long_starts(resolve_training({"algo": "robust"}), world)
    dueling = resolve_long_starts(resolve_training({"algo": "dueling"}), world)
    assert robust["long_start_share"] == 0.3
    assert dueling["long_start_share"] == 0.0
    assert robust["long_start_min_steps"] == dueling["long_start_min_steps"] == 10
    # N_max below the farthest corner: far is 0.7 x N_max
    short = resolve_long_starts(resolve_training({"algo": "robust"}), make_world(max_steps=10))
    assert short["long_start_min_steps"] == 7


def test_explicit_curriculum_and_legacy_configs_are_kept():
    world = make_world(max_steps=30)
    given = resolve_training({"algo": "robust", "long_start_share": 0.0, "long_start_min_steps": 3})
    out = resolve_long_starts(given, world)
    assert (out["long_start_share"], out["long_start_min_steps"]) == (0.0, 3)
    # a stored config of a run made before the keys existed has neither: migrated, it stays
    # uniform (config.migrate fills in the value such a run was trained with)
    from uavtl_cli.config.migrate import migrate

    legacy = {k: v for k, v in given.items() if not k.startswith("long_start")}
    migrated = migrate({"scenario": {}, "training": legacy, "band": "sub6"})["training"]
    assert resolve_long_starts(migrated, world)["long_start_share"] == 0.0
    # the caller's config is not changed
    null = resolve_training({"algo": "robust"})
    resolve_long_starts(null, world)
    assert null["long_start_share"] is None and null["long_start_min_steps"] is None


def test_explicit_threshold_beyond_n_max_refused():
    cfg = resolve_training({"algo": "robust", "long_start_min_steps": 31})
    with pytest.raises(BadInputError, match=r"long_start_min_steps \(31\) is more than N_max"):
        resolve_long_starts(cfg, make_world(max_steps=30))
    # with the curriculum off the threshold is never used, so it is not refused
    off = resolve_long_starts({**cfg, "long_start_share": 0.0}, make_world(max_steps=30))
    assert off["long_start_min_steps"] == 31
