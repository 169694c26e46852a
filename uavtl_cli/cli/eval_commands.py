"""``uavtl eval``, ``uavtl check-city`` and ``uavtl plot-paths``."""

from __future__ import annotations

import hashlib
from pathlib import Path

import click

from uavtl_cli.cli.city_commands import city_options, load_city, validity_table
from uavtl_cli.cli.common import (
    check_png_target,
    check_writable,
    console,
    options_given,
    out_option,
)
from uavtl_cli.config.schema import MAX_EVAL_EPISODES, MAX_FAILURE_BUDGET
from uavtl_cli.errors import BadInputError
from uavtl_cli.training.load import CHECKPOINTS

d_th_option = click.option(
    "--d-th",
    "d_th",
    type=click.IntRange(min=0, max=MAX_FAILURE_BUDGET),
    default=None,
    help="Failure budget d_th. [default: the scenario's, 10]",
)
band_option = click.option(
    "--band",
    type=click.Choice(["sub6", "mmwave"]),
    default="sub6",
    show_default=True,
    help="Radio band of the failure map.",
)
map_option = click.option(
    "--map",
    "map_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Use this map file; it must have been built for the scenario.",
)


def results_folder_name(names: list[str] | tuple[str, ...], limit: int = 80) -> str:
    """The default output folder of a set of runs: their names joined by '-'.

    Past ``limit`` characters the join is cut and a digest of the whole join appended, so two
    sets whose joins share the first ``limit`` characters (``A`` against ``B-s0`` and against
    ``B-s1``) never write into one folder.
    """
    joined = "-".join(names)
    if len(joined) <= limit:
        return joined
    digest = hashlib.sha256(joined.encode()).hexdigest()[:8]
    return f"{joined[: limit - 9]}-{digest}"


@click.command("eval")
@city_options
@band_option
@map_option
@click.option(
    "--policy",
    "policies",
    multiple=True,
    metavar="NAME",
    help="oracle, greedy, random or priced-tree; repeat for one table.",
)
@click.option(
    "--run",
    "runs",
    multiple=True,
    metavar="NAME",
    help="A trained run (its own city and band); repeat for several.",
)
@click.option(
    "--episodes",
    type=click.IntRange(min=1, max=MAX_EVAL_EPISODES),
    default=None,
    help="Evaluation episodes from the fixed starts. [default: 500]",
)
@d_th_option
@click.option(
    "--eval-seed",
    type=click.IntRange(min=0),
    default=None,
    help="Seed of the fixed starts. [default: the scenario's]",
)
@out_option("Folder for eval.json/csv/md/tex [default: WORKDIR/eval/...].", folder=True)
@click.option(
    "--checkpoint",
    type=click.Choice(CHECKPOINTS),
    default="latest",
    show_default=True,
    help="With runs: the final weights, or those that scored best on the selection starts "
    "(checkpoints/best.pt).",
)
# The spelling before `uavtl compare`, kept hidden for one release.
@click.option("--compare", nargs=2, metavar="TL_RUN SCRATCH_RUN", default=None, hidden=True)
@click.option(
    "--threshold", type=click.FloatRange(min=0, max=1, min_open=True), default=None, hidden=True
)
def eval_command(
    env,
    scenario_file,
    seed,
    samples,
    cell_size,
    workdir,
    band,
    map_file,
    policies,
    runs,
    episodes,
    d_th,
    eval_seed,
    out_dir,
    checkpoint,
    compare,
    threshold,
):
    """Evaluate yardsticks and trained runs from the fixed evaluation starts; write the tables.

    Every policy of one city and band shares the same starts and the oracle's solution of them,
    so the normalised success is success / oracle success on the same starts
    (docs/model.md, section 11). With --run, each run is evaluated on its own city and band, beside
    the oracle, greedy and random yardsticks of that city and band. With neither --policy nor --run,
    every run in the work directory is evaluated that way (or, when there are none, the three
    yardsticks); a run that cannot be loaded yet (no checkpoint) or is damaged is skipped with a
    warning. The transfer metrics of two runs are `uavtl compare`.

    \b
    Examples:
      uavtl eval --policy oracle --policy greedy --policy random --env highrise --band sub6
      uavtl eval --run run1 --episodes 500
      uavtl eval --episodes 500
    """
    if compare or threshold is not None:
        _check_compare_options(compare)
        from uavtl_cli.cli.compare_commands import compare_and_report

        compare_and_report(Path(workdir), compare, 0.9 if threshold is None else threshold, out_dir)
        return
    from uavtl_cli.evaluation.tables import rich_table, write_tables
    from uavtl_cli.policies import YARDSTICKS
    from uavtl_cli.training.runs import existing_runs

    if runs and policies:
        raise BadInputError("--run and --policy exclude each other: evaluate runs or yardsticks")
    if policies and options_given(["checkpoint"]):
        raise BadInputError("--checkpoint picks a run's weights; the yardsticks have none")
    if out_dir:
        check_writable(Path(out_dir) / "evaluation.json")  # before the rollouts
    names = [] if policies else (list(runs) or existing_runs(Path(workdir)))
    if names:
        _check_run_options(bool(runs))
        rows = _eval_runs(
            Path(workdir), names, episodes, d_th, eval_seed, checkpoint, skip_bad=not runs
        )
        default_out = Path(workdir) / "eval" / ("runs" if not runs else results_folder_name(runs))
    else:  # yardsticks: the named ones, or all three when there is nothing else to evaluate
        rows = _eval_yardsticks(
            env,
            scenario_file,
            seed,
            samples,
            cell_size,
            workdir,
            band,
            map_file,
            policies or YARDSTICKS,
            episodes,
            d_th,
            eval_seed,
        )
        default_out = Path(workdir) / "eval" / f"{rows[0]['env']}-{rows[0]['band']}"
    out = Path(out_dir) if out_dir else default_out
    title = (
        "evaluation"
        if len({(r["env"], r["band"]) for r in rows}) > 1
        else (f"{rows[0]['env']} / {rows[0]['band']}, d_th = {rows[0]['d_th']}")
    )
    paths = write_tables(rows, out, caption=f"Evaluation: {title}")
    console().print(rich_table(rows, title))
    console().print(f"wrote {', '.join(p.name for p in paths)} to {out}")


CITY_OPTIONS = ("env", "scenario_file", "seed", "samples", "cell_size", "band", "map_file")


def _check_run_options(named: bool) -> None:
    """A run is evaluated on its own city and band: options that pick another are refused
    rather than ignored."""
    given = options_given(CITY_OPTIONS)
    if given:
        what = "--run evaluates each run" if named else "without --policy, every run is evaluated"
        raise BadInputError(
            f"{what} on its own city and band; drop {', '.join(given)}"
            + ("" if named else " or name the yardsticks with --policy")
        )


def _check_compare_options(compare) -> None:
    """--compare reads two run folders: options that pick what to evaluate make no sense."""
    if not compare:
        raise BadInputError("--threshold needs --compare TL_RUN SCRATCH_RUN")
    ctx = click.get_current_context()
    given = options_given(
        [
            p.name
            for p in ctx.command.params
            if p.name not in ("compare", "threshold", "workdir", "out_dir")
        ]
    )
    if given:
        raise BadInputError(f"--compare cannot be combined with {', '.join(given)}")


def _eval_yardsticks(
    env,
    scenario_file,
    seed,
    samples,
    cell_size,
    workdir,
    band,
    map_file,
    names,
    episodes,
    d_th,
    eval_seed,
) -> list[dict]:
    from uavtl_cli.evaluation.evaluate import evaluate
    from uavtl_cli.policies import make_yardstick
    from uavtl_cli.sim.world import world_from_city

    chosen = [make_yardstick(p) for p in names]
    city = load_city(env, scenario_file, seed, samples, cell_size, workdir, map_file)
    world = world_from_city(city, band, d_th)
    ev = city.cfg["evaluation"]
    return evaluate(
        world, chosen, episodes or ev["episodes"], ev["seed"] if eval_seed is None else eval_seed
    )


def _eval_runs(
    workdir: Path,
    names,
    episodes,
    d_th,
    eval_seed,
    checkpoint: str = "latest",
    skip_bad: bool = False,
) -> list[dict]:
    """Each run with the yardsticks of its (city, band), yardsticks once per group. With
    ``skip_bad`` (every run of the work directory, none named) a run that cannot be loaded, a
    damaged one or one without a checkpoint yet, is skipped with a warning, as ``report``
    does, instead of stopping the others."""
    from dataclasses import replace

    from uavtl_cli.evaluation.evaluate import evaluate
    from uavtl_cli.policies import YARDSTICKS, make_yardstick
    from uavtl_cli.training.load import find_run, load_trained
    from uavtl_cli.training.runs import runs_root

    groups: dict[tuple, dict] = {}
    skipped: list[BadInputError] = []
    for name in names:
        try:
            agent, world, config = load_trained(
                find_run(workdir, name), workdir, checkpoint=checkpoint
            )
        except BadInputError as exc:
            if not skip_bad:
                raise
            skipped.append(exc)
            continue
        if d_th is not None:
            world = replace(world, failure_budget=d_th)
        key = (world.config_sha256, world.band, world.failure_budget)
        group = groups.setdefault(
            key,
            {
                "world": world,
                "ev": config["scenario"]["evaluation"],
                "policies": [make_yardstick(y) for y in YARDSTICKS],
            },
        )
        group["policies"].append(agent)
    if skipped and not groups:
        more = f" (and {len(skipped) - 1} more runs)" if len(skipped) > 1 else ""
        raise BadInputError(
            f"no run in {runs_root(workdir)} could be evaluated: {skipped[0]}{more}"
        )
    for exc in skipped:
        click.echo(f"warning: skipped a run: {exc}", err=True)
    rows: list[dict] = []
    for group in groups.values():
        ev = group["ev"]
        rows += evaluate(
            group["world"],
            group["policies"],
            episodes or ev["episodes"],
            ev["seed"] if eval_seed is None else eval_seed,
        )
    return rows


@click.command("check-city")
@city_options
@map_option
def check_city(env, scenario_file, seed, samples, cell_size, workdir, map_file):
    """Check the scenario's validity on the standard starts: oracle and greedy success, failure
    share, bands differing. Exit code 1 if a check fails.

    \b
    Examples:
      uavtl check-city --env highrise
      uavtl check-city --scenario my_city.yaml
    """
    import sys

    from uavtl_cli.evaluation.evaluate import scenario_validity

    city = load_city(env, scenario_file, seed, samples, cell_size, workdir, map_file)
    results = scenario_validity(city)
    console().print(validity_table(city, results))
    if not all(all(r["checks"].values()) for r in results):
        sys.exit(1)


@click.command("plot-paths")
@city_options
@band_option
@map_option
@click.option(
    "--policy", default="oracle", show_default=True, help="oracle, greedy, random or priced-tree."
)
@click.option(
    "--starts",
    "n_starts",
    type=click.IntRange(min=1, max=500),
    default=12,
    show_default=True,
    help="How many of the evaluation starts to draw.",
)
@d_th_option
@out_option("PNG [default: WORKDIR/plots/ENV-BAND-POLICY-paths.png].")
def plot_paths(
    env,
    scenario_file,
    seed,
    samples,
    cell_size,
    workdir,
    band,
    map_file,
    policy,
    n_starts,
    d_th,
    out,
):
    """Draw a policy's paths from evaluation starts over the failure map.

    \b
    Examples:
      uavtl plot-paths --env highrise --band mmwave --policy oracle --starts 20
      uavtl plot-paths --env urban --band sub6 --policy greedy
    """
    from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
    from uavtl_cli.plotting.paths_plot import plot_paths_png
    from uavtl_cli.policies import make_yardstick
    from uavtl_cli.sim.world import world_from_city

    chosen = make_yardstick(policy)
    if out:
        check_png_target(Path(out))
    city = load_city(env, scenario_file, seed, samples, cell_size, workdir, map_file)
    world = world_from_city(city, band, d_th)
    ev = city.cfg["evaluation"]
    if n_starts > ev["episodes"]:
        raise BadInputError(
            f"--starts {n_starts}: the scenario has {ev['episodes']} evaluation starts"
        )
    starts = evaluation_starts(world, ev["episodes"], ev["seed"])[:n_starts]
    trajectory: list = []
    episodes = rollout(chosen, world, starts, ev["seed"], trajectory=trajectory)
    png = Path(out) if out else Path(workdir) / "plots" / f"{world.env}-{band}-{policy}-paths.png"
    plot_paths_png(city, world, trajectory, episodes, png, title=f"{policy} paths")
    console().print(f"{int(episodes.success.sum())}/{len(starts)} successful; wrote {png}")
