"""Running the real ``uavtl`` command in a subprocess, as a user would, on a tiny test city.

The small city is 200 m x 200 m, 20 x 20 cells, one site, 200 samples."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import yaml

from uavtl_cli.config.schema import SCHEMA

# The 7-site hexagonal cluster of the first scenarios (inter-site distance 400 m).
URBAN_SITES = [
    [500, 500],
    [846.4, 700],
    [500, 900],
    [153.6, 700],
    [153.6, 300],
    [500, 100],
    [846.4, 300],
]


def run_uavtl(*args: str, workdir: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    """``python -m uavtl_cli ARGS`` with its own work directory; output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", "uavtl_cli", *args],
        capture_output=True,
        text=True,
        env=cli_env(workdir),
        timeout=timeout,
    )


def mission_fit(area: float) -> dict:
    """A mission goal inside the area, where the schema has one (its default lies at 700-800 m)."""
    if "goal_m" in SCHEMA.get("mission", {}):
        return {"mission": {"goal_m": [0.7 * area, 0.8 * area]}}
    return {}


def small_scenario(**changes) -> dict:
    """The small test city as scenario-file data (keys as in scenarios/urban.yaml)."""
    data = {
        "name": "small",
        "description": "tiny test city",
        "seed": 0,
        "area_m": 200,
        "altitude_m": 100,
        "cell_size_m": 10,
        "city": {"alpha": 0.3, "beta": 500, "gamma_m": 15, "height_cap_m": 90},
        "sites": {"height_m": 25, "positions_m": [[100, 100]]},
        "map": {"samples": 200},
        **mission_fit(200),
    }
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    return data


def write_scenario(folder: Path, name: str = "small.yaml", **changes) -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(small_scenario(**changes), sort_keys=False))
    return path


def cli_env(workdir: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("UAVTL_DEBUG", "UAVTL_WORKDIR")}
    # wide, plain output so that table headers are not wrapped
    env.update(UAVTL_WORKDIR=str(workdir), UAVTL_NO_PROGRESS="1", COLUMNS="200")
    return env


def uavtl(workdir: Path, *args: str, cwd: Path | None = None, timeout: float = 180):
    """Run `python -m uavtl_cli ARGS` as a user would; returns the CompletedProcess."""
    return subprocess.run(
        [sys.executable, "-m", "uavtl_cli", *map(str, args)],
        capture_output=True,
        text=True,
        env=cli_env(workdir),
        cwd=cwd or workdir.parent,
        timeout=timeout,
    )


def assert_one_line_error(res, code: int = 2, *needles: str) -> str:
    """Exit ``code``, stderr exactly one line starting with 'error:', no traceback."""
    detail = f"rc={res.returncode}\nstdout={res.stdout!r}\nstderr={res.stderr!r}"
    assert res.returncode == code, detail
    assert "Traceback" not in res.stderr, detail
    lines = res.stderr.splitlines()
    assert len(lines) == 1, detail
    line = lines[0]
    assert line.startswith("error: "), detail
    for needle in needles:
        assert needle in line, (needle, line)
    return line
