"""What a written figure must be: a PNG of a useful size that is not an empty canvas."""

from __future__ import annotations

from pathlib import Path


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from the PNG header; fails unless the file is a PNG."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    assert data[12:16] == b"IHDR"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def assert_figure(path: Path) -> None:
    w, h = png_size(path)
    assert w >= 500 and h >= 350, (path, w, h)
    assert path.stat().st_size > 15_000, path  # an empty canvas is a few kB
