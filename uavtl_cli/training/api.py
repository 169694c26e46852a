"""Library entry points for training runs: prepare a run folder, resolve a training config,
train with a progress bar. The ``train`` command, ``transfer`` and ``reproduce`` all call these."""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path

from uavtl_cli.errors import BadInputError
from uavtl_cli.io import duplicate_key_problem, file_in_the_way, load_user_yaml


def resolve_device(device: str) -> str:
    import torch

    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device == "cuda" and not torch.cuda.is_available():
        raise BadInputError("--device cuda: no CUDA device is available")
    return device


def prepare_run(
    workdir: Path, name: str | None, resume: bool, force: bool, replace_foreign: bool = False
):
    """The run folder: a new name (run1, run2, ...), one to resume, or one to replace (removed
    only by ``run_training`` once the city and configs are ready: ``RunDir.replace``).
    ``--force`` replaces runs only: a folder with files but no ``config.yaml`` is someone's
    else, unless ``replace_foreign`` (``reproduce``, which checks its own folders first)."""
    from uavtl_cli.training.runs import (
        RunDir,
        existing_runs,
        interrupted_replacement,
        next_run_name,
        replaced_backup,
        runs_root,
        validate_run_name,
    )

    if resume and force:
        raise BadInputError("--resume and --force exclude each other")
    if name is None:
        if resume:
            raise BadInputError("--resume needs --name NAME of the run to continue")
        name = next_run_name(workdir)
    validate_run_name(name)
    root = runs_root(workdir)
    blocker = file_in_the_way(root)
    if blocker is not None:
        raise BadInputError(f"work directory {workdir}: {blocker} is a file, not a folder")
    run = RunDir(root / name)
    if run.root.exists():
        if not run.root.is_dir():
            raise BadInputError(f"{run.root} is a file, not a run folder; move it or pick a name")
        if not resume and not force:
            raise BadInputError(
                f"run '{name}' exists; use --resume to continue it or --force to replace it"
            )
        if force:  # removed when the new run is written, after its inputs are checked
            foreign = not run.config.is_file() and any(run.root.iterdir())
            if foreign and not replace_foreign:
                raise BadInputError(
                    f"{run.root} holds files but no run (no config.yaml): --force replaces "
                    "runs only; move them or pick another name"
                )
            if replaced_backup(run.root).exists():
                raise interrupted_replacement(run.root)
            run = RunDir(run.root, replace=True)
    elif resume:
        runs = existing_runs(workdir)
        raise BadInputError(f"no run '{name}' to resume (runs: {', '.join(runs) or 'none'})")
    return run


def read_config_file(config_file: str) -> dict:
    """The mapping in a training-config YAML file (validated by the caller)."""
    import yaml

    try:
        data = load_user_yaml(Path(config_file).read_text(encoding="utf-8")) or {}
    except UnicodeDecodeError:
        raise BadInputError(f"{config_file}: cannot read (not UTF-8 text)") from None
    except OSError as exc:
        raise BadInputError(f"{config_file}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        problem = duplicate_key_problem(exc)
        detail = f" ({problem})" if problem else ""
        raise BadInputError(f"{config_file}: malformed YAML{detail}") from None
    if not isinstance(data, dict):
        raise BadInputError(f"{config_file}: expected a mapping of training keys")
    return data


def training_config(config_file: str | None, flags: dict, learner: str | None = None) -> dict:
    """Defaults <- the learner preset ``learner`` <- --config YAML <- flags (validated)."""
    from uavtl_cli.config.training import resolve_training

    cfg = resolve_training(learner_data(learner, config_file), learner_source(learner, config_file))
    return resolve_training(
        {**cfg, **{k: v for k, v in flags.items() if v is not None}}, "command line"
    )


def learner_data(learner: str | None, config_file: str | None) -> dict:
    """The training keys of the learner preset ``learner`` with a --config file's over them:
    a partial config, each part validated under its own name ({} when neither is given)."""
    from uavtl_cli.config.presets import load_preset, overlay
    from uavtl_cli.config.training import resolve_training

    data = load_preset(learner) if learner is not None else {}
    if config_file:
        own = read_config_file(config_file)
        resolve_training(own, config_file)  # validated: errors name the file
        data = overlay(data, own)
    return data


def learner_source(learner: str | None, config_file: str | None) -> str:
    """How errors name the keys of ``learner_data``."""
    parts = ([f"learner preset {learner}"] if learner is not None else []) + (
        [config_file] if config_file else []
    )
    return " with ".join(parts) or "training config"


def run_training(
    run,
    scenario_cfg: dict,
    tcfg: dict,
    band: str,
    device: str,
    quiet: bool,
    resume: bool,
    trainer_factory=None,
    extra_config: dict | None = None,
    learner: str | None = None,
) -> dict | None:
    """Build or reuse the city, write the run files, train with a progress bar.

    ``trainer_factory(run, tcfg, world, eval_cfg, device)`` builds the trainer (default
    ``Trainer``; transfer passes the advised learner's); ``extra_config`` adds sections to the
    stored config.yaml (transfer: the teacher and the transfer options); ``learner`` is the
    learner preset's name, stored as ``learner`` (null: none named). A run that replaces
    another (``--force``) is written inside ``replacing``: the old one comes back if the new
    one fails before its first checkpoint. One process at a time trains a run folder
    (``runs.run_lock``)."""
    from uavtl_cli.training.runs import run_lock

    with run_lock(run.root):
        if not (resume or run.replace) and run.config.is_file():  # since prepare_run looked
            raise BadInputError(f"run '{run.name}' was just created by another uavtl process")
        return _build_and_train(
            run,
            scenario_cfg,
            tcfg,
            band,
            device,
            quiet,
            resume,
            trainer_factory,
            extra_config,
            learner,
        )


def resume_training(run, device: str = "cpu", quiet: bool = True) -> dict | None:
    """Continue ``run`` (a ``RunDir``) from its checkpoint with its stored config; returns the
    final evaluation row. A transfer run resumes with ``transfer.api.resume_transfer``."""
    stored = run.read_config()
    if "transfer" in stored:
        raise BadInputError(
            f"run '{run.name}' is a transfer run; resume it with "
            f"`uavtl transfer --name {run.name} --resume`"
        )
    return run_training(
        run, stored["scenario"], stored["training"], stored["band"], device, quiet, resume=True
    )


def _build_and_train(
    run, scenario_cfg, tcfg, band, device, quiet, resume, trainer_factory, extra_config, learner
) -> dict | None:
    """``run_training`` once the run's lock is held."""
    from uavtl_cli.maps.cache import default_map_path, ensure_city_map
    from uavtl_cli.progress import band_progress, progress_bar
    from uavtl_cli.sim.world import world_from_city
    from uavtl_cli.training.curriculum import resolve_long_starts
    from uavtl_cli.training.runs import replacing, write_run_files

    workdir = run.root.parent.parent
    with progress_bar(quiet) as p:
        city, _ = ensure_city_map(
            scenario_cfg,
            default_map_path(workdir, scenario_cfg),
            ["sub6", "mmwave"],
            progress=band_progress(p),
        )
    world = world_from_city(city, band)
    tcfg = resolve_long_starts(tcfg, world)  # stored as resolved, checked before the folder
    config = {
        "env": scenario_cfg["name"],
        "band": band,
        "learner": learner,
        "scenario": scenario_cfg,
        "training": tcfg,
        **(extra_config or {}),
    }
    with nullcontext(run) if resume else replacing(run) as run:
        if not resume:
            write_run_files(run, config, city.config_sha256)
        return _train_with_progress(
            run, tcfg, world, scenario_cfg, device, quiet, config, trainer_factory
        )


def _train_with_progress(run, tcfg, world, scenario_cfg, device, quiet, config, trainer_factory):
    """Build the trainer and train with the progress bar (inside ``replacing``)."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

    from uavtl_cli.progress import progress_bar
    from uavtl_cli.training.loop import Trainer

    factory = trainer_factory or Trainer
    trainer = factory(run, tcfg, world, scenario_cfg["evaluation"], device)
    advised = "transfer" in config
    bar = progress_bar(
        quiet,
        (
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn(
                "success {task.fields[success]:.2f}  failures/ep {task.fields[failures]:.1f}"
                + ("  teacher {task.fields[teacher]:.2f}" if advised else "")
                + "  {task.fields[rate]:.2f} ep/s"
            ),
            TimeRemainingColumn(),
        ),
    )
    with bar:
        task = bar.add_task(
            f"{run.name} {tcfg['algo']} {world.band}",
            total=tcfg["episodes"],
            success=0.0,
            failures=0.0,
            teacher=0.0,
            rate=0.0,
        )
        start = {"episode": None, "wall": None}

        def on_episode(done: int, row: dict, moving: dict) -> None:
            if start["episode"] is None:
                start["episode"], start["wall"] = done - 1, row["wall_s"]
            span = row["wall_s"] - start["wall"]
            rate = (done - start["episode"]) / span if span > 0 else 0.0
            bar.update(
                task,
                completed=done,
                success=moving["success"],
                failures=moving["failures"],
                teacher=moving["teacher"],
                rate=rate,
            )

        return trainer.train(on_episode=on_episode)
