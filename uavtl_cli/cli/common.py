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


RESUME_KEEPS = ("name", "resume", "force", "device", "quiet", "workdir")


def refuse_options_on_resume(what: str) -> None:
    """``--resume`` continues a run with its stored config, so any option that would set
    something else is refused rather than ignored."""
    from uavtl_cli.errors import BadInputError

    ctx = click.get_current_context()
    given = options_given([p.name for p in ctx.command.params if p.name not in RESUME_KEEPS])
    if given:
        raise BadInputError(f"--resume continues {what}; drop {', '.join(given)}")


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
