"""``uavtl transfer``: a mmWave learner advised by a sub6 teacher (docs/model.md, section 10)."""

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
from uavtl_cli.errors import BadInputError
from uavtl_cli.training.api import learner_data, learner_source, prepare_run, resolve_device
from uavtl_cli.training.load import CHECKPOINTS
from uavtl_cli.transfer.defaults import (
    DEFAULT_TRANSFER,
    ROBUST_POLICY_TEMPERATURE,
    resolve_policy_temperature,
)


@click.command("transfer")
@click.option("--teacher", default=None, metavar="RUN", help="The sub6 teacher run (required).")
@click.option(
    "--band",
    type=click.Choice(["sub6", "mmwave"]),
    default="mmwave",
    show_default=True,
    help="The learner's band.",
)
@click.option(
    "--episodes", type=click.IntRange(min=1), default=None, help="[default: the teacher's]"
)
@click.option("--name", default=None, help="Run name [default: run1, run2, ...].")
@click.option("--seed", type=click.IntRange(min=0), default=None, help="[default: the teacher's]")
@click.option(
    "--noise-std",
    type=click.FloatRange(min=0.0),
    default=DEFAULT_TRANSFER["noise_std"],
    show_default=True,
    help="sigma of the noise added to the teacher's weights (the paper: 0.1; docs/transfer.md).",
)
@click.option(
    "--theta",
    "theta_m",
    type=click.FloatRange(min=0.0, min_open=True),
    default=20.0,
    show_default=True,
    help="Known-space radius Theta [m].",
)
@click.option(
    "--prefill-episodes",
    type=click.IntRange(min=1),
    default=250,
    show_default=True,
    help="Teacher episodes (sub6) that prefill the known-space memory.",
)
@click.option("--no-weights", is_flag=True, help="Ablation: the learner starts from scratch.")
@click.option("--no-advice", is_flag=True, help="Ablation: the teacher never acts.")
@click.option("--no-prefill", is_flag=True, help="Ablation: the memory starts empty.")
@click.option(
    "--advice-episodes",
    type=click.IntRange(min=1),
    default=None,
    metavar="N",
    help="The teacher advises in the first N episodes only; the learner acts everywhere after "
    "[default: throughout, as the paper] (docs/transfer.md).",
)
@click.option(
    "--learner-only",
    is_flag=True,
    help="Only the learner's own decisions start replay transitions.",
)
@click.option(
    "--learner-epsilon",
    type=click.FloatRange(0.0, 1.0),
    default=None,
    help="Dueling learner: epsilon at the start of its schedule [default: the teacher's final "
    "epsilon, so the transferred policy is not thrown away by random actions].",
)
@click.option(
    "--policy-temperature",
    type=click.FloatRange(min=0.0, min_open=True),
    default=None,
    help="Robust learner: divide the transferred policy's logits by T, so it explores like a "
    "fresh learner while its greedy actions stay the teacher's [default: "
    f"{ROBUST_POLICY_TEMPERATURE:g} for a robust learner with weights] (docs/transfer.md).",
)
@click.option(
    "--config",
    "config_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="YAML of training keys for the learner over the teacher's config (for example "
    "'dueling: {lr: 1e-4}', or 'dueling: {explore_temperature: 0}' for epsilon-greedy "
    "without Boltzmann draws), over --learner; keys that shape the networks are refused.",
)
@learner_option(
    "its keys go over the teacher's config, --config and the flags over them; a preset that "
    "would change the teacher's networks is refused"
)
@click.option(
    "--teacher-checkpoint",
    type=click.Choice(CHECKPOINTS),
    default="latest",
    show_default=True,
    help="The teacher's final weights, or those that scored best on its selection starts.",
)
@click.option(
    "--allow-city-mismatch", is_flag=True, help="Accept a teacher trained on another city."
)
@click.option("--env", default=None, metavar="NAME", help="Learner city [default: the teacher's].")
@click.option(
    "--scenario",
    "scenario_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Learner scenario YAML [default: the teacher's].",
)
@click.option("--resume", is_flag=True, help="Continue the run --name from its checkpoint.")
@click.option("--force", is_flag=True, help="Replace an existing run of that name.")
@click.option(
    "--device", type=click.Choice(["auto", "cpu", "cuda"]), default="auto", show_default=True
)
@click.option("--quiet", is_flag=True, help="No progress bar.")
@workdir_option
def transfer(
    teacher,
    band,
    episodes,
    name,
    seed,
    noise_std,
    theta_m,
    prefill_episodes,
    no_weights,
    no_advice,
    no_prefill,
    advice_episodes,
    learner_only,
    learner_epsilon,
    policy_temperature,
    config_file,
    learner,
    teacher_checkpoint,
    allow_city_mismatch,
    env,
    scenario_file,
    resume,
    force,
    device,
    quiet,
    workdir,
):
    """Transfer a sub6 teacher to mmWave: teacher weights plus Gaussian noise, teacher advice
    in unknown states, a known-space memory prefilled from teacher episodes.

    The run folder is the same as for `train` (logs, checkpoints, --resume, final_eval.json);
    metrics/episodes.csv logs the share of teacher actions per episode.

    \b
    Examples:
      uavtl transfer --teacher run1
      uavtl transfer --teacher run1 --name tl-noadvice --no-advice
      uavtl transfer --teacher run1 --name tl-ft --config finetune.yaml
      uavtl transfer --teacher paper-teacher --learner paper --noise-std 0.1 --policy-temperature 1
      uavtl compare run2 mmwave-scratch
    """
    from uavtl_cli.config.scenario import load_scenario
    from uavtl_cli.evaluation.tables import rich_table
    from uavtl_cli.training.load import find_run
    from uavtl_cli.transfer.api import (
        learner_config,
        resume_transfer,
        run_transfer,
        stored_transfer_config,
    )

    workdir = Path(workdir)
    if resume:
        run = prepare_run(workdir, name, resume, force)
        stored = stored_transfer_config(run)  # a plain run: say what to do instead
        refuse_changed_options(
            "the run with its stored config and teacher", _stored_differences(stored)
        )
        row = resume_transfer(run, resolve_device(device), quiet)
    else:
        if teacher is None:
            raise BadInputError("--teacher RUN is required (a sub6 run of `uavtl train`)")
        if no_advice and advice_episodes is not None:
            raise BadInputError("--advice-episodes limits the advice that --no-advice turns off")
        if name is not None and name == teacher:
            raise BadInputError(f"--name {name} is the teacher's own run; name the learner apart")
        teacher_run = find_run(workdir, teacher)
        scenario_cfg = load_scenario(env, scenario_file) if env or scenario_file else None
        topts = {
            "noise_std": noise_std,
            "theta_m": theta_m,
            "weights": not no_weights,
            "advice": not no_advice,
            "advice_episodes": advice_episodes,
            "prefill": not no_prefill,
            "prefill_episodes": prefill_episodes,
            "teacher_transitions": not learner_only,
            "teacher_checkpoint": teacher_checkpoint,
            "policy_temperature": policy_temperature,
            "allow_city_mismatch": allow_city_mismatch,
        }
        # Check the teacher before a run folder is created for it.
        from uavtl_cli.transfer.api import check_teacher

        teacher_cfg, _ = check_teacher(teacher_run, scenario_cfg, allow_city_mismatch)
        resolve_policy_temperature(
            policy_temperature, teacher_cfg["training"]["algo"], not no_weights
        )
        tcfg = learner_config(
            teacher_cfg["training"],
            {"episodes": episodes, "seed": seed},
            topts["weights"],
            epsilon_start=learner_epsilon,
            config_data=learner_data(learner, config_file) or None,
            config_source=learner_source(learner, config_file),
        )
        run = prepare_run(workdir, name, resume, force)
        row = run_transfer(
            run,
            teacher_run,
            tcfg,
            topts,
            band,
            resolve_device(device),
            quiet,
            scenario_cfg=scenario_cfg,
            learner=learner,
        )
    if row is not None:
        console().print(rich_table([row], f"{run.name}: final evaluation"))
        console().print(f"run folder {run.root}")


def _stored_differences(stored: dict):
    """How each ``transfer`` option differs from a stored transfer run (for ``--resume``)."""
    from uavtl_cli.config.scenario import load_scenario

    training, options = stored["training"], stored["transfer"]
    plain = {
        "teacher": options["teacher"],
        "band": stored["band"],
        "learner": stored.get("learner"),
        "episodes": training["episodes"],
        "seed": training["seed"],
        "env": stored.get("env"),
        "learner_epsilon": training["dueling"]["epsilon_start"],
        **{k: options[k] for k in ("noise_std", "theta_m", "prefill_episodes")},
        **{k: options[k] for k in ("advice_episodes", "policy_temperature", "teacher_checkpoint")},
    }
    switched_off = {  # flag -> the stored option it turns off
        "no_weights": "weights",
        "no_advice": "advice",
        "no_prefill": "prefill",
        "learner_only": "teacher_transitions",
    }

    def differences(name: str, value) -> list[str] | None:
        if name in plain:
            return differ(plain[name], value)
        if name in switched_off:
            return differ(not options[switched_off[name]], value)
        if name == "config_file":
            return config_file_differences(value, training)
        if name == "scenario_file":
            return scenario_differences(load_scenario(None, value), stored["scenario"])
        return None

    return differences
