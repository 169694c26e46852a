"""``uavtl compare``: the transfer metrics of a transferred run against a scratch run."""

from __future__ import annotations

from pathlib import Path

import click

from uavtl_cli.cli.common import console, out_option, workdir_option
from uavtl_cli.cli.eval_commands import results_folder_name


@click.command("compare")
@click.argument("tl_run")
@click.argument("scratch_run")
@click.option(
    "--threshold",
    type=click.FloatRange(min=0, max=1, min_open=True),
    default=0.9,
    show_default=True,
    help="Time-to-threshold level as a fraction of the scratch run's final success.",
)
@out_option(
    "Folder for compare.json/csv/md/tex [default: WORKDIR/eval/TL_RUN-SCRATCH_RUN].", folder=True
)
@workdir_option
def compare(tl_run, scratch_run, threshold, out_dir, workdir):
    """Transfer metrics of TL_RUN against SCRATCH_RUN from their logs (no rollouts): jumpstart,
    time to threshold, asymptotic gain and transfer ratio (docs/transfer-metrics.md).

    \b
    Examples:
      uavtl compare run2 scratch
      uavtl compare tl-run scratch-run --threshold 0.8 --out tables/tl
    """
    compare_and_report(Path(workdir), (tl_run, scratch_run), threshold, out_dir)


def compare_and_report(
    workdir: Path, names: tuple[str, str], threshold: float, out_dir: Path | None
) -> None:
    """Compute, write and print the transfer metrics of ``names`` (TL run, scratch run)."""
    from uavtl_cli.training.load import find_run
    from uavtl_cli.transfer.metrics import compare_runs
    from uavtl_cli.transfer.metrics_tables import rich_compare_table, write_compare_tables

    tl, scratch = (find_run(workdir, name) for name in names)
    row = compare_runs(tl, scratch, threshold)  # no rollouts: checking --out first saves nothing
    out = Path(out_dir) if out_dir else workdir / "eval" / results_folder_name(names)
    paths = write_compare_tables(row, out)
    for warning in row["warnings"]:
        click.echo(f"warning: {warning}", err=True)
    console().print(rich_compare_table(row))
    console().print(f"wrote {', '.join(p.name for p in paths)} to {out}")
