"""``uavtl report``: every figure and table regenerated from existing run folders."""

from __future__ import annotations

from pathlib import Path

import click

from uavtl_cli.cli.common import GivenPath, check_writable, console, workdir_option
from uavtl_cli.errors import BadInputError


@click.command("report")
@click.argument("paths", nargs=-1, type=click.Path(path_type=Path), metavar="[RUN_OR_FOLDER]...")
@click.option(
    "--out",
    "out_dir",
    type=GivenPath(file_okay=False, path_type=Path),
    default=None,
    help="Report folder [default: WORKDIR/report for one work directory, else ./report].",
)
@click.option("--quiet", is_flag=True, help="No progress bar.")
@workdir_option
@click.pass_context
def report(ctx, paths, out_dir, quiet, workdir):
    """Regenerate the paper's figures and tables from run folders, without training.

    Each RUN_OR_FOLDER is a run folder (WORKDIR/runs/NAME), a runs/ folder or a work directory;
    with none, the runs of --workdir. Writes figures/*.png, tables/*.{md,csv,tex,json} and
    index.md, which says what each figure and table shows and what was skipped and why.

    \b
    Examples:
      uavtl report uavtl-work
      uavtl report uavtl-work/runs/run1 uavtl-work/runs/run2 --out my-report
    """
    from uavtl_cli.report.build import default_out, write_report

    given = list(paths) or [Path(workdir)]
    missing = [str(p) for p in given if not p.exists()]
    if missing:  # before check_writable makes the default ./report for nothing
        raise BadInputError(f"no such run folder or work directory: {', '.join(missing)}")
    out = out_dir or default_out(given)
    check_writable(Path(out) / "index.md")
    # With run folders given, --workdir (or UAVTL_WORKDIR) set by the user is where figure 6
    # finds city maps for runs outside a work directory; its bare default is not used then.
    chosen = ctx.get_parameter_source("workdir") != click.core.ParameterSource.DEFAULT
    fallback = Path(workdir) if not paths or chosen else None
    result = write_report(given, out, fallback, quiet=quiet)
    n_tables = len(result["tables"])
    console().print(
        f"{len(result['runs'])} runs: wrote {len(result['figures'])} figures and {n_tables} "
        f"tables to {result['out']} (index: {result['index']})"
    )
    for name, reason in result["skipped"].items():
        console().print(f"skipped {name}: {reason}")
