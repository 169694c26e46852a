"""Running the real ``uavtl`` command in a subprocess, as a user would."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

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


def cli_env(workdir: Path) -> dict:
    return {**os.environ, "UAVTL_WORKDIR": str(workdir), "UAVTL_NO_PROGRESS": "1"}


def run_uavtl(*args: str, workdir: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    """``python -m uavtl_cli ARGS`` with its own work directory; output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", "uavtl_cli", *args],
        capture_output=True,
        text=True,
        env=cli_env(workdir),
        timeout=timeout,
    )
