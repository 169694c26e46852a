"""The ``uavtl`` command: a thin layer over the library, with one-line errors
(docs/model.md, section 12).

Every failure ends as ``error: <message>`` on stderr with exit code 2 (bad usage or input) or 1
(runtime failure); set ``UAVTL_DEBUG=1`` to see the traceback of an unexpected error.
"""

from __future__ import annotations

import os
import sys

import click

from uavtl_cli import __version__
from uavtl_cli.errors import UavtlError
from uavtl_cli.signals import interrupted, remembered_sigint


class Interrupted(UavtlError):
    """Ctrl-C: exit code 130, as shells expect."""

    exit_code = 130


def _fail(message: str, code: int) -> None:
    click.echo(f"error: {' '.join(str(message).split())}", err=True)
    sys.exit(code)


def check_environment() -> None:
    """The environment variables uavtl reads, checked before any command runs (a mistyped
    UAVTL_POLICY_PROCESS was ignored in silence)."""
    from uavtl_cli.config.training import POLICY_PROCESS_ENV
    from uavtl_cli.errors import BadInputError

    value = os.environ.get(POLICY_PROCESS_ENV)
    if value not in (None, "", "0", "1"):
        raise BadInputError(f"{POLICY_PROCESS_ENV}={value!r}: use 0 (off) or 1 (on), or unset it")


class UavtlGroup(click.Group):
    """A click group that turns every exception into one line and an exit code."""

    def invoke(self, ctx):
        # Catch Ctrl-C before click does (click prints a blank line, then aborts).
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            raise Interrupted("interrupted") from None

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if (sys.argv[1:] if args is None else list(args)) == []:
            args = ["--help"]  # a bare `uavtl` shows the help, not an error
        try:
            rv = super().main(
                args=args,
                prog_name=prog_name or "uavtl",
                complete_var=complete_var,
                standalone_mode=False,
                **extra,
            )
        except click.ClickException as exc:
            _fail(exc.format_message(), exc.exit_code)
        except UavtlError as exc:
            _fail(str(exc), exc.exit_code)
        except (click.exceptions.Abort, KeyboardInterrupt):
            _fail("interrupted", 130)
        except Exception as exc:  # noqa: BLE001 - the last line of defence against tracebacks
            if os.environ.get("UAVTL_DEBUG", "0").strip().lower() not in ("", "0", "false", "no"):
                raise
            _fail(f"internal error: {type(exc).__name__}: {exc} (set UAVTL_DEBUG=1 for details)", 1)
        if interrupted():  # a Ctrl-C that library code swallowed (uavtl_cli/signals.py)
            _fail("interrupted", 130)
        sys.exit(rv if isinstance(rv, int) else 0)


@click.group(cls=UavtlGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="uavtl", message="%(prog)s %(version)s")
def cli() -> None:
    """uavtl: connectivity-aware UAV path design with deep RL and transfer learning.

    \b
    Examples (the pipeline, in order):
      uavtl build-city --env highrise     # city, sites and outage maps (HDF5 cache)
      uavtl plot-city --env highrise      # PNG of buildings, sites and SINR/failure maps
      uavtl check-city --env highrise     # validity checks: oracle and greedy success
      uavtl eval --policy oracle --policy greedy --env highrise --band sub6
      uavtl plot-paths --env highrise --band mmwave --policy oracle
    """
    check_environment()


def _register() -> None:
    from uavtl_cli.cli.city_commands import build_city, plot_city
    from uavtl_cli.cli.compare_commands import compare
    from uavtl_cli.cli.eval_commands import check_city, eval_command, plot_paths
    from uavtl_cli.cli.report_commands import report
    from uavtl_cli.cli.reproduce_commands import reproduce
    from uavtl_cli.cli.train_commands import train
    from uavtl_cli.cli.transfer_commands import transfer

    commands = (build_city, plot_city, check_city, train, transfer, eval_command, compare)
    for command in (*commands, plot_paths):
        cli.add_command(command)
    cli.add_command(report)
    cli.add_command(reproduce)


_register()


def main() -> None:
    """Console-script entry point."""
    with remembered_sigint():
        cli.main()
