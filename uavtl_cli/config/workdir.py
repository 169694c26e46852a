"""Where uavtl keeps its cities and runs when no folder is named: one place for the CLI and the
library, so ``gym.make`` and ``uavtl build-city`` find the same maps."""

from __future__ import annotations

import os
from pathlib import Path

DEFAULT_WORKDIR = "uavtl-work"


def resolve_workdir(workdir: str | Path | None = None) -> Path:
    """``workdir`` if given, else ``$UAVTL_WORKDIR``, else ``uavtl-work`` (as the CLI)."""
    return Path(workdir or os.environ.get("UAVTL_WORKDIR") or DEFAULT_WORKDIR)
