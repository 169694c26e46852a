"""Library entry point of a transfer run: check and load the teacher, then train the advised
learner in a run folder like ``train`` does (same logs, checkpoints, resume, final evaluation).
"""

from __future__ import annotations

import copy
import hashlib
import json
from functools import partial
from pathlib import Path

import yaml

from uavtl_cli.config.scenario import config_hash
from uavtl_cli.config.transfer_options import check_transfer_numbers
from uavtl_cli.errors import BadInputError
from uavtl_cli.training.runs import RunDir
from uavtl_cli.transfer.advice import AdvisedTrainer
from uavtl_cli.transfer.defaults import (
    DEFAULT_TRANSFER,
    DUELING_EXPLORE_TEMPERATURE,
    DUELING_FINETUNE_LR_SCALE,
    resolve_policy_temperature,
)

TEACHER_BAND = "sub6"


def teacher_city_hash(teacher: RunDir, teacher_cfg: dict) -> str:
    """The city hash recorded when the teacher was trained (meta.json), else recomputed."""
    try:
        return json.loads(teacher.meta.read_text(encoding="utf-8"))["city_config_sha256"]
    except (OSError, ValueError, KeyError):
        return config_hash(teacher_cfg["scenario"])


def teacher_config_hash(teacher: RunDir) -> str:
    """A fingerprint of the teacher's stored config as written (before any migration): a
    resume checks that the run named as the teacher is still the one the transfer started
    from (not one replaced with --force)."""
    stored = yaml.safe_load(teacher.config.read_text(encoding="utf-8"))
    text = json.dumps(stored, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def check_teacher(
    teacher: RunDir, scenario_cfg: dict | None, allow_city_mismatch: bool
) -> tuple[dict, dict]:
    """(teacher config, learner scenario). The teacher must be a sub6 run with a checkpoint,
    on the learner's city (config hash) unless ``allow_city_mismatch``."""
    cfg = teacher.read_config()  # checked: its sections are there
    if "transfer" in cfg:
        raise BadInputError(f"teacher '{teacher.name}' is itself a transfer run; use a sub6 run")
    if cfg.get("band") != TEACHER_BAND:
        raise BadInputError(
            f"teacher '{teacher.name}' was trained at {cfg.get('band')}; a teacher must be a "
            f"{TEACHER_BAND} run"
        )
    if not teacher.checkpoint.is_file():
        raise BadInputError(f"teacher '{teacher.name}' has no checkpoint yet")
    scenario = scenario_cfg if scenario_cfg is not None else cfg["scenario"]
    theirs, ours = teacher_city_hash(teacher, cfg), config_hash(scenario)
    if theirs != ours and not allow_city_mismatch:
        raise BadInputError(
            f"teacher '{teacher.name}' was trained on another city ({cfg['env']}, hash "
            f"{theirs[:12]}; learner {scenario['name']}, hash {ours[:12]}); "
            "pass --allow-city-mismatch to transfer anyway"
        )
    return cfg, scenario


# Keys that shape the networks: weight transfer copies them, so a learner may not change them.
ARCHITECTURE_KEYS = (
    ("algo",),
    ("position_octaves",),
    ("robust", "q_hidden"),
    ("robust", "policy_hidden"),
    ("robust", "twin_constraint"),
    ("dueling", "hidden"),
)


def learner_config(
    teacher_tcfg: dict,
    overrides: dict,
    weights: bool,
    epsilon_start: float | None = None,
    config_data: dict | None = None,
    config_source: str = "learner config",
) -> dict:
    """The teacher's training config (same architecture) with ``overrides`` (episodes, seed)
    and ``config_data`` (a learner preset and a ``--config`` file over it,
    ``training.api.learner_data``: any training key, e.g. a smaller learning rate for
    fine-tuning; an architecture key must equal the teacher's, else a one-line error naming
    it), validated like a training config.

    With weight transfer the learner starts trained, so the robust policy's distance-seeking
    initialisation is skipped (it would be overwritten), the dueling learner's epsilon starts
    at its final value (a random-action phase would throw the transferred policy away), unless
    ``epsilon_start`` says where its schedule starts (it then anneals as the teacher's did), and
    the dueling learner fine-tunes at ``DUELING_FINETUNE_LR_SCALE`` times the teacher's learning
    rate and explores by Boltzmann draws from ``DUELING_EXPLORE_TEMPERATURE`` unless
    ``config_data`` sets ``dueling.lr`` or ``dueling.explore_temperature``."""
    from uavtl_cli.config.scenario import merge_validated
    from uavtl_cli.config.training import TRAIN_SCHEMA

    tcfg = copy.deepcopy(teacher_tcfg)
    if config_data:
        merge_validated(TRAIN_SCHEMA, tcfg, config_data, config_source)
        for path in ARCHITECTURE_KEYS:
            theirs, ours = _lookup(teacher_tcfg, path), _lookup(tcfg, path)
            if theirs != ours:
                raise BadInputError(
                    f"{config_source}: key '{'.'.join(path)}' would change the teacher's "
                    f"architecture ({theirs} -> {ours}); weight transfer needs the same"
                )
    # validated as a training config's keys are (bounds, finite): --episodes 10**20 was stored
    merge_validated(
        TRAIN_SCHEMA, tcfg, {k: v for k, v in overrides.items() if v is not None}, "command line"
    )
    if weights:
        tcfg["robust"]["init_steps"] = 0
        tcfg["dueling"]["epsilon_start"] = tcfg["dueling"]["epsilon_end"]
        given = (config_data or {}).get("dueling", {})
        if "lr" not in given:
            tcfg["dueling"]["lr"] = teacher_tcfg["dueling"]["lr"] * DUELING_FINETUNE_LR_SCALE
        if "explore_temperature" not in given:
            tcfg["dueling"]["explore_temperature"] = DUELING_EXPLORE_TEMPERATURE
    if epsilon_start is not None:
        merge_validated(
            TRAIN_SCHEMA, tcfg, {"dueling": {"epsilon_start": epsilon_start}}, "--learner-epsilon"
        )
    return tcfg


def stored_transfer_config(run: RunDir) -> dict:
    """The stored config of a transfer run (a plain run is resumed by ``train``)."""
    stored = run.read_config()
    if "transfer" not in stored:
        raise BadInputError(f"run '{run.name}' is not a transfer run; resume it with train")
    return stored


def resume_transfer(run: RunDir, device: str = "cpu", quiet: bool = True) -> dict | None:
    """Continue the transfer run ``run`` from its checkpoint with its stored config, options
    and teacher; returns the final evaluation row."""
    from uavtl_cli.training.load import find_run

    stored = stored_transfer_config(run)
    topts = {**stored["transfer"], "allow_city_mismatch": True}
    teacher = find_run(run.root.parent.parent, stored["transfer"]["teacher"])
    expected = stored["transfer"].get("teacher_config_sha256")  # runs made before lack it
    if expected is not None and teacher_config_hash(teacher) != expected:
        raise BadInputError(
            f"teacher '{teacher.name}' is not the run this transfer started from (its config "
            "changed: replaced with --force?); start the transfer again with --force"
        )
    return run_transfer(
        run,
        teacher,
        stored["training"],
        topts,
        stored["band"],
        device,
        quiet,
        resume=True,
        scenario_cfg=stored["scenario"],
    )


def run_transfer(
    run: RunDir,
    teacher: RunDir,
    tcfg: dict,
    topts: dict,
    band: str = "mmwave",
    device: str = "cpu",
    quiet: bool = True,
    resume: bool = False,
    scenario_cfg: dict | None = None,
    learner: str | None = None,
) -> dict | None:
    """Train the advised learner of ``teacher`` at ``band`` in ``run``; returns the final
    evaluation row (None when stopped early). ``topts``: keys of ``DEFAULT_TRANSFER`` plus
    ``allow_city_mismatch``; ``tcfg``: the learner's training config (``learner_config``);
    ``learner``: the name of the learner preset it was made with, stored in config.yaml."""
    from uavtl_cli.training.api import run_training
    from uavtl_cli.training.load import load_trained

    opts = {**DEFAULT_TRANSFER, **{k: v for k, v in topts.items() if k in DEFAULT_TRANSFER}}
    until = opts["advice_episodes"]
    if until is not None and (isinstance(until, bool) or not isinstance(until, int) or until < 1):
        raise BadInputError(f"advice_episodes must be a whole number >= 1 or None, not {until!r}")
    check_transfer_numbers(opts)
    teacher_cfg, scenario = check_teacher(
        teacher, scenario_cfg, bool(topts.get("allow_city_mismatch", False))
    )
    if tcfg["algo"] != teacher_cfg["training"]["algo"]:
        raise BadInputError(
            f"the learner must use the teacher's algorithm ({teacher_cfg['training']['algo']})"
        )
    opts["policy_temperature"] = resolve_policy_temperature(
        opts["policy_temperature"], tcfg["algo"], bool(opts["weights"])
    )
    workdir = Path(run.root).parent.parent
    teacher_agent, teacher_world, _ = load_trained(
        teacher, workdir, TEACHER_BAND, device, checkpoint=opts["teacher_checkpoint"]
    )
    extra = {
        "transfer": {
            "teacher": teacher.name,
            "teacher_algo": teacher_cfg["training"]["algo"],
            "teacher_env": teacher_cfg["env"],
            "teacher_band": TEACHER_BAND,
            "teacher_city_sha256": teacher_city_hash(teacher, teacher_cfg),
            "teacher_config_sha256": teacher_config_hash(teacher),
            **opts,
        }
    }
    factory = partial(
        AdvisedTrainer, teacher=teacher_agent, teacher_world=teacher_world, topts=opts
    )
    return run_training(run, scenario, tcfg, band, device, quiet, resume, factory, extra, learner)


def _lookup(cfg: dict, path: tuple[str, ...]):
    """cfg[path[0]][path[1]]..., or None where a key is missing (configs of older runs)."""
    for key in path:
        if not isinstance(cfg, dict) or key not in cfg:
            return None
        cfg = cfg[key]
    return cfg
