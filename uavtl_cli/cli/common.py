"""Pieces shared by the CLI commands: the work directory option (the console and progress
bars live in ``uavtl_cli.progress``)."""

from __future__ import annotations

from pathlib import Path

import click

from uavtl_cli.progress import band_progress, console, progress_bar  # noqa: F401 - re-exported

DEFAULT_WORKDIR = "uavtl-work"

workdir_option = click.option(
    "--workdir",
    type=click.Path(file_okay=False, path_type=Path),
    envvar="UAVTL_WORKDIR",
    default=DEFAULT_WORKDIR,
    show_default=True,
    help="Work directory with cities/ and runs/ (env UAVTL_WORKDIR).",
)


def options_given(names) -> list[str]:
    """The options among ``names`` (parameter names) that the user set, on the command line
    or from the environment, as their flags: for refusing options that would be ignored."""
    from click.core import ParameterSource

    ctx = click.get_current_context()
    return [
        p.opts[0]
        for p in ctx.command.params
        if p.name in names
        and ctx.get_parameter_source(p.name)
        in (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT)
    ]
