"""Pieces shared by the CLI commands: the work directory option, the checks of an output
path made before any work, and the refusal of options a command would ignore (the console
and progress bars live in ``uavtl_cli.progress``)."""

from __future__ import annotations

from pathlib import Path

import click

from uavtl_cli.config.workdir import DEFAULT_WORKDIR
from uavtl_cli.errors import BadInputError
from uavtl_cli.io import file_in_the_way
from uavtl_cli.progress import band_progress, console, progress_bar  # noqa: F401 - re-exported


class GivenPath(click.Path):
    """A ``click.Path`` that refuses an empty string: ``Path("")`` is the current folder, so
    ``--workdir ""`` or ``--out ""`` would write runs, maps or a report there unasked."""

    def convert(self, value, param, ctx):
        if isinstance(value, str) and not value.strip():
            self.fail("must not be empty", param, ctx)
        return super().convert(value, param, ctx)


def out_option(help_text: str, folder: bool = False):
    """``--out``: a file (``out``) or, with ``folder``, a folder (``out_dir``) to write to."""
    if folder:
        return click.option(
            "--out", "out_dir", type=GivenPath(file_okay=False), default=None, help=help_text
        )
    return click.option("--out", type=GivenPath(dir_okay=False), default=None, help=help_text)


workdir_option = click.option(
    "--workdir",
    type=GivenPath(file_okay=False, path_type=Path),
    envvar="UAVTL_WORKDIR",
    default=DEFAULT_WORKDIR,
    show_default=True,
    help="Work directory with cities/ and runs/ (env UAVTL_WORKDIR).",
)


def learner_option(what: str):
    """``--learner NAME``: a shipped learner preset (``uavtl_cli/presets/``)."""
    from uavtl_cli.config.presets import preset_names

    return click.option(
        "--learner",
        default=None,
        metavar="NAME",
        help=f"Learner preset ({', '.join(preset_names())}): paper = the paper's "
        f"hyper-parameters, tuned = the default; {what} (docs/training.md).",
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


def check_writable(path: Path) -> None:
    """Fail before any work when the output folder cannot be created or written."""
    import tempfile

    folder = path.parent
    blocker = file_in_the_way(folder)
    if blocker is not None:
        raise BadInputError(
            f"output folder {folder} is not writable ({blocker} is a file, not a folder)"
        )
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".uavtl-probe-"):
            pass
    except OSError as exc:
        raise BadInputError(f"output folder {folder} is not writable ({exc.strerror})") from None


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def check_png_target(path: Path) -> None:
    """A figure's --out: a .png name, and never over a file that is not a PNG (a map, a run's
    config), which the figure would replace."""
    if path.suffix.lower() != ".png":
        raise BadInputError(f"--out {path}: figures are written as PNG; use a .png name")
    if path.is_dir():
        raise BadInputError(f"--out {path}: is a folder")
    if path.is_file():
        with path.open("rb") as f:
            head = f.read(len(PNG_SIGNATURE))
        if head != PNG_SIGNATURE:
            raise BadInputError(f"--out {path}: exists and is not a PNG; choose another name")
    check_writable(path)
