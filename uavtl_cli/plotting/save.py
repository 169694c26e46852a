"""Atomic PNG writes with a one-line error when the target cannot be written."""

from __future__ import annotations

import os
from pathlib import Path

from uavtl_cli.errors import BadInputError


def save_figure(fig, path: str | Path, dpi: int = 110) -> Path:
    """Save ``fig`` to a temporary file beside ``path``, then ``os.replace``; close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}.png"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(tmp, dpi=dpi)
        os.replace(tmp, path)
    except OSError as exc:
        raise BadInputError(f"cannot write {path} ({exc.strerror or exc})") from None
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
    return path
