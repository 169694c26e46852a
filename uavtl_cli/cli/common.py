"""Pieces shared by the CLI commands: the work directory, the console, progress bars."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import click

DEFAULT_WORKDIR = "uavtl-work"

workdir_option = click.option(
    "--workdir",
    type=click.Path(file_okay=False, path_type=Path),
    envvar="UAVTL_WORKDIR",
    default=DEFAULT_WORKDIR,
    show_default=True,
    help="Work directory with cities/ and runs/ (env UAVTL_WORKDIR).",
)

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
