"""Small hand-made worlds for simulator, oracle and evaluation tests."""

from __future__ import annotations

import numpy as np

from uavtl_cli.sim.world import MOVES_4, MOVES_8, World

# A real city small enough to build in seconds: 200 m, one site, 200 samples per cell; the
# scenario of the tests that train, transfer and report from real run folders.
TINY_SCENARIO = {
    "name": "tiny",
    "area_m": 200.0,
    "city": {"alpha": 0.3, "beta": 300.0, "gamma_m": 15.0},
    "sites": {"positions_m": [[100.0, 100.0]], "height_m": 10.0},
    "map": {"samples": 200},
    "mission": {"goal_m": [150.0, 150.0], "goal_half_width_m": 20.0, "max_steps": 40},
    "evaluation": {"episodes": 40},
}


def make_world(
    failure=None,
    no_fly=None,
    n=10,
    cell=10.0,
    goal=(75.0, 75.0),
    half=10.0,
    max_steps=30,
    budget=2,
    directions=4,
    terminate_on_violation=False,
) -> World:
    failure = np.zeros((n, n), np.uint8) if failure is None else np.asarray(failure, np.uint8)
    no_fly = np.zeros_like(failure) if no_fly is None else np.asarray(no_fly, np.uint8)
    return World(
        "test",
        "sub6",
        failure,
        no_fly,
        n * cell,
        cell,
        goal,
        half,
        10.0,
        max_steps,
        budget,
        0.5,
        1.0,
        MOVES_8 if directions == 8 else MOVES_4,
        terminate_on_violation,
    )
