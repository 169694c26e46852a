"""``uavtl train``: a teacher (sub6) or a scratch learner (mmwave) in a run folder."""

from __future__ import annotations

from pathlib import Path

import click

from uavtl_cli.cli.common import console, learner_option, workdir_option
from uavtl_cli.cli.resume_check import (
    config_file_differences,
    differ,
    refuse_changed_options,
    scenario_differences,
)
from uavtl_cli.training.api import (
    prepare_run,
    resolve_device,
    resume_training,
    run_training,
    training_config,
)


@click.command("train")
@click.option(
    "--band",
    type=click.Choice(["sub6", "mmwave"]),
    default="sub6",
    show_default=True,
    help="sub6 trains a teacher; mmwave trains the scratch baseline.",
)
@click.option(
    "--algo",
    type=click.Choice(["robust", "dueling"]),
    default=None,
    help="Algorithm. [default: robust]",
)
@click.option("--env", default=None, metavar="NAME", help="Shipped scenario. [default: highrise]")
@click.option(
    "--scenario",
    "scenario_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Scenario YAML instead of --env.",
)
@click.option("--episodes", type=click.IntRange(min=1), default=None, help="[default: 5000]")
@click.option(
    "--seed", type=click.IntRange(min=0), default=None, help="Training seed. [default: 0]"
)
@click.option("--name", default=None, help="Run name [default: run1, run2, ...].")
@click.option(
    "--d-th",
    "d_th",
    type=click.IntRange(min=0),
    default=None,
    help="Failure budget d_th. [default: the scenario's, 10]",
)
@click.option(
    "--config",
    "config_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Training YAML (keys: docs/training.md), over --learner; flags override it.",
)
@learner_option("--config and the flags go over it")
@click.option("--resume", is_flag=True, help="Continue the run --name from its checkpoint.")
@click.option("--force", is_flag=True, help="Replace an existing run of that name.")
@click.option(
    "--device", type=click.Choice(["auto", "cpu", "cuda"]), default="auto", show_default=True
)
@click.option("--quiet", is_flag=True, help="No progress bar.")
@workdir_option
def train(
    band,
    algo,
    env,
    scenario_file,
    episodes,
    seed,
    name,
    d_th,
    config_file,
    learner,
    resume,
    force,
    device,
    quiet,
    workdir,
):
    """Train the Lyapunov robust DDQN (or the Dueling DDQN benchmark) on one city and band.

    The run folder WORKDIR/runs/NAME holds config.yaml, meta.json, metrics/episodes.csv,
    metrics/evals.csv, checkpoints/ and, at the end, final_eval.json. A killed run continues
    exactly with --resume.

    \b
    Examples:
      uavtl train --band sub6
      uavtl train --band sub6 --algo dueling --env urban --episodes 2000 --name urban-duel
      uavtl train --band sub6 --learner paper --name paper-teacher
      uavtl train --name run1 --resume
    """
    from uavtl_cli.config.scenario import load_scenario, with_overrides
    from uavtl_cli.evaluation.tables import rich_table

    device = resolve_device(device)
    run = prepare_run(Path(workdir), name, resume, force)
    if resume:
        stored = run.read_config()
        refuse_changed_options(
            f"run '{run.name}' with its stored config", _stored_differences(stored)
        )
        row = resume_training(run, device, quiet)
    else:
        scenario_cfg = load_scenario(env, scenario_file)
        if d_th is not None:
            scenario_cfg = with_overrides(scenario_cfg, {"mission.failure_budget": d_th})
        flags = {"algo": algo, "episodes": episodes, "seed": seed}
        tcfg = training_config(config_file, flags, learner)
        row = run_training(
            run, scenario_cfg, tcfg, band, device, quiet, resume=False, learner=learner
        )
    if row is not None:
        console().print(rich_table([row], f"{run.name}: final evaluation"))
        console().print(f"run folder {run.root}")


def _stored_differences(stored: dict):
    """How each ``train`` option differs from a stored run (for ``--resume``)."""
    from uavtl_cli.config.scenario import load_scenario, with_overrides

    training = stored["training"]
    plain = {
        "band": stored["band"],
        "learner": stored.get("learner"),
        "algo": training["algo"],
        "env": stored.get("env"),
        "episodes": training["episodes"],
        "seed": training["seed"],
        "d_th": stored["scenario"]["mission"]["failure_budget"],
    }

    def differences(name: str, value) -> list[str] | None:
        if name in plain:
            return differ(plain[name], value)
        if name == "config_file":
            return config_file_differences(value, training)
        if name == "scenario_file":
            given = load_scenario(None, value)
            budget = stored["scenario"]["mission"]["failure_budget"]
            given = with_overrides(given, {"mission.failure_budget": budget})
            return scenario_differences(given, stored["scenario"])
        return None

    return differences
