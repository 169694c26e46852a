"""The rich console and progress bars shared by the library's long loops and the CLI."""

from __future__ import annotations

import os
from collections.abc import Callable

_console = None


def console():
    """The rich console for results (stdout)."""
    global _console
    if _console is None:
        from rich.console import Console

        _console = Console(highlight=False)
        if not _console.is_terminal:  # pipes and logs: wide enough for the result tables
            _console = Console(highlight=False, width=200)
    return _console


def progress_bar(quiet: bool, columns: tuple | None = None):
    """One rich Progress for a long loop; silent when quiet or when stdout is not a terminal."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    disable = quiet or not console().is_terminal or bool(os.environ.get("UAVTL_NO_PROGRESS"))
    columns = columns or (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    return Progress(*columns, console=console(), disable=disable, transient=False)


def band_progress(progress) -> Callable[[str, int, int], None]:
    """A ``(band, done, total)`` callback that keeps one task per band on ``progress``."""
    tasks: dict[str, int] = {}

    def update(band: str, done: int, total: int) -> None:
        if band not in tasks:
            tasks[band] = progress.add_task(f"{band} outage map", total=total)
        progress.update(tasks[band], completed=done)

    return update
