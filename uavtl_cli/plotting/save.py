"""Atomic PNG writes with a one-line error when the target cannot be written."""

from __future__ import annotations

from pathlib import Path

from uavtl_cli.errors import BadInputError
from uavtl_cli.io import atomic_path


def save_figure(fig, path: str | Path, dpi: int = 110) -> Path:
    """Save ``fig`` atomically (``io.atomic_path``) and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        with atomic_path(path, suffix=".tmp.png") as tmp:  # savefig reads the format off it
            fig.savefig(tmp, dpi=dpi)
    except OSError as exc:
        raise BadInputError(f"cannot write {path} ({exc.strerror or exc})") from None
    finally:
        plt.close(fig)
    return path
