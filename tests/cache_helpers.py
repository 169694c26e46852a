"""The tiny city of the cache tests, its scenario files and the helpers both cache modules use.

The cities here are tiny (200 m x 200 m, 20 x 20 cells, one site, 200 samples) so that each
module runs in seconds. The fixtures built from them (small_cfg, small_city, map_file) are in
conftest.py.
"""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import numpy as np
import yaml

from tests.cli_helpers import URBAN_SITES, mission_fit

SMALL = {
    "area_m": 200.0,
    "map.samples": 200,
    "sites.positions_m": [[100.0, 100.0]],
    **{f"mission.{k}": v for k, v in mission_fit(200.0).get("mission", {}).items()},
}
SPEC_ROOT_ATTRS = (
    "format",
    "format_version",
    "uavtl_version",
    "config_sha256",
    "scenario_yaml",
    "env",
    "seed",
    "created_utc",
)
SPEC_GRID_ATTRS = ("cell_size_m", "nx", "ny", "altitude_m", "area_m")
SPEC_BAND_ATTRS = (
    "frequency_hz",
    "bandwidth_hz",
    "tx_power_dbm",
    "noise_dbm",
    "sinr_threshold_db",
    "outage_threshold",
    "samples",
    "path_loss",
    "fading",
    "array",
    "tilt_deg",
    "association",
)
ARRAYS = ("outage_probability", "failure", "mean_sinr_db", "los", "samples_used")


def scenario_yaml(name: str, area: float, samples: int, adaptive: bool = True, sites=None) -> str:
    """A scenario file for the CLI subprocesses (keys as in scenarios/urban.yaml)."""
    data = {
        "name": name,
        "description": "test city",
        "seed": 0,
        "area_m": area,
        "altitude_m": 100,
        "cell_size_m": 10,
        "city": {"alpha": 0.3, "beta": 500, "gamma_m": 15, "height_cap_m": 90},
        "sites": {"height_m": 25, "positions_m": sites or [[area / 2, area / 2]]},
        "map": {"samples": samples, "adaptive": adaptive},
    }
    data.update(mission_fit(area))
    return yaml.safe_dump(data, sort_keys=False)


SMALL_YAML = scenario_yaml("small", 200, 200)  # the same map config as SMALL
# The shipped urban layout (7 sites), J = 2000 without adaptive stopping: about 15 s on 2 cores
# (a few on a big machine) in ~20 kernel calls of under a second each, so a SIGINT is answered
# quickly. Always killed long before it finishes.
SLOW_YAML = scenario_yaml("slow", 1000, 2000, adaptive=False, sites=URBAN_SITES)


def temporaries(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if ".tmp-" in p.name)


def assert_same_maps(a, b) -> None:
    np.testing.assert_array_equal(a.buildings, b.buildings)
    np.testing.assert_array_equal(a.base_stations, b.base_stations)
    np.testing.assert_array_equal(a.no_fly, b.no_fly)
    assert sorted(a.bands) == sorted(b.bands)
    for name in a.bands:
        for ds in ARRAYS:
            x, y = getattr(a.bands[name], ds), getattr(b.bands[name], ds)
            assert x.dtype == y.dtype, (name, ds)
            np.testing.assert_array_equal(x, y, err_msg=f"{name}/{ds}")


def wait_for(predicate, timeout: float, proc: subprocess.Popen | None = None) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        if proc is not None and proc.poll() is not None:
            return bool(predicate())
        time.sleep(0.01)
    return False
