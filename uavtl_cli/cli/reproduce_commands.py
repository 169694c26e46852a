"""``uavtl reproduce``: the whole experiment grid as a job graph, resumable at any point."""

from __future__ import annotations

from pathlib import Path

import click

from uavtl_cli.cli.common import console, learner_option, workdir_option
from uavtl_cli.errors import UavtlError
from uavtl_cli.reproduce.profiles import PROFILES


class ReproduceInterrupted(UavtlError):
    """Ctrl-C: exit code 130, as shells expect."""

    exit_code = 130


def _envs(ctx, param, value: str | None) -> list[str] | None:
    if value is None:
        return None
    names = [v.strip() for v in value.split(",") if v.strip()]
    if not names:
        raise click.BadParameter("name at least one city, e.g. urban,highrise")
    return names


@click.command("reproduce")
@click.option(
    "--profile",
    type=click.Choice(list(PROFILES)),
    default="quick",
    show_default=True,
    help="quick: 150-episode runs, one seed (about 20 min on 2 cores); paper: 5000, 3 seeds.",
)
@click.option(
    "--envs",
    callback=_envs,
    default=None,
    metavar="A,B,...",
    help="Cities, comma-separated. [default: urban,dense_urban,highrise]",
)
@click.option(
    "--seeds",
    type=click.IntRange(min=1, max=100),
    default=None,
    help="Training seeds 0..N-1. [default: quick 1, paper 3]",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="Jobs at a time. [default: the machine's cores]",
)
@click.option(
    "--backend",
    type=click.Choice(["local", "ray"]),
    default="local",
    show_default=True,
    help="local: a process pool; ray: Ray tasks (pip install 'uavtl[ray]').",
)
@click.option(
    "--ray-address",
    default=None,
    metavar="ADDR",
    help="Ray cluster to join [default: start a local Ray instance].",
)
@learner_option("it applies to every run of the grid, --config over it")
@click.option(
    "--config",
    "config_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Training YAML (keys: docs/training.md) for every run of the grid, over --learner; "
    "each job keeps its own algo, episodes, seed and final_eval_episodes.",
)
@click.option("--dry-run", is_flag=True, help="Show the jobs and their states; run nothing.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@workdir_option
def reproduce(
    profile,
    envs,
    seeds,
    workers,
    backend,
    ray_address,
    learner,
    config_file,
    dry_run,
    quiet,
    workdir,
):
    """Build the cities, train the robust and dueling teachers at sub6, transfer each to mmWave,
    train the scratch baselines at mmWave and the d_th sweep on highrise, write the evaluation
    tables (WORKDIR/eval/reproduce/) and the report (WORKDIR/report/).

    Finished jobs are skipped and unfinished runs resume from their checkpoints, so the command
    can be stopped (Ctrl-C) and started again at any time. A failed job skips the jobs that need
    it; the command then exits with code 1 and one line per failure.

    \b
    Examples:
      uavtl reproduce                                  # quick profile, all three cities
      uavtl reproduce --profile paper --seeds 3 --workdir paper-work
      uavtl reproduce --envs highrise --workers 2
      uavtl reproduce --learner paper --workdir paper-settings
      uavtl reproduce --backend ray --ray-address auto
    """
    from uavtl_cli.reproduce.backends import check_address
    from uavtl_cli.reproduce.graph import build_graph, plan
    from uavtl_cli.reproduce.profiles import get_profile, with_learner
    from uavtl_cli.reproduce.runner import FAILED, SKIPPED, state_table
    from uavtl_cli.reproduce.runner import reproduce as run
    from uavtl_cli.training.api import learner_data

    workdir = Path(workdir)
    check_address(backend, ray_address)
    if learner is not None or config_file:
        profile = with_learner(get_profile(profile), learner, learner_data(learner, config_file))
    if dry_run:
        the_plan = plan(build_graph(profile, envs, seeds), workdir)
        _print_plan(the_plan, get_profile(profile).name)
        return
    summary = run(workdir, profile, envs, seeds, workers, backend, ray_address, quiet)
    console().print(state_table(summary))
    for rec in summary.failures:
        click.echo(f"failed: {rec.job.id}: {rec.error}", err=True)
    if summary.interrupted:
        raise ReproduceInterrupted("interrupted; run the same command again to continue")
    if summary.failures:
        raise UavtlError(
            f"{len(summary.failures)} job(s) failed and {summary.count(SKIPPED)} were skipped; "
            "fix the cause and run the same command again to continue"
        )
    if summary.count(FAILED) == 0:
        console().print(f"report in {workdir / 'report'}")


def _print_plan(the_plan, profile: str) -> None:
    from rich.table import Table

    counts: dict[str, int] = {}
    for state in the_plan.state.values():
        counts[state] = counts.get(state, 0) + 1
    title = f"reproduce {profile}: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    table = Table(title=title)
    for col in ("job", "kind", "state", "output", "needs"):
        table.add_column(col)
    for job in the_plan.jobs:
        needs = ", ".join(d.split(":", 1)[1] for d in job.deps)
        table.add_row(
            job.name,
            job.kind,
            the_plan.state[job.id],
            job.output,
            needs if len(needs) <= 60 else f"{len(job.deps)} jobs",
        )
    console().print(table)
