"""What the machine lets this process use."""

from __future__ import annotations

import os


def usable_cores() -> int:
    """The cores this process may use: the affinity mask where the OS has one (Linux), else
    the host's count (macOS and Windows have no ``os.sched_getaffinity``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)
