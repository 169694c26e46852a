"""Load a trained run as a policy (for ``uavtl eval --run``, transfer and reports)."""

from __future__ import annotations

from pathlib import Path

from uavtl_cli.errors import BadInputError
from uavtl_cli.training.runs import RunDir, existing_runs, runs_root, validate_run_name


def find_run(workdir: Path, name: str) -> RunDir:
    validate_run_name(name)
    run = RunDir(runs_root(workdir) / name)
    if not run.config.is_file():
        runs = existing_runs(workdir)
        raise BadInputError(
            f"no run '{name}' in {runs_root(workdir)} (runs: {', '.join(runs) or 'none'})"
        )
    return run


CHECKPOINTS = ("latest", "best")  # checkpoints/latest.pt, checkpoints/best.pt


def load_trained(
    run: RunDir,
    workdir: Path,
    band: str | None = None,
    device: str = "cpu",
    checkpoint: str = "latest",
):
    """(agent, world, config) of a run from its latest checkpoint, or with ``checkpoint="best"``
    the weights that scored best on the selection starts. ``band`` defaults to the run's own
    band; the city map is built or reused from the stored scenario."""
    from uavtl_cli.maps.cache import default_map_path, ensure_city_map
    from uavtl_cli.sim.world import world_from_city
    from uavtl_cli.training.loop import (
        STATE_MISMATCH,
        load_checkpoint,
        load_modules,
        make_agent,
    )

    config = run.read_config()
    if checkpoint not in CHECKPOINTS:
        raise BadInputError(
            f"unknown checkpoint '{checkpoint}' (choose from {', '.join(CHECKPOINTS)})"
        )
    path = run.checkpoint if checkpoint == "latest" else run.best_checkpoint
    if not path.is_file():
        what = "no checkpoint yet" if checkpoint == "latest" else "no best checkpoint"
        raise BadInputError(f"run '{run.name}' has {what}")
    scenario = config["scenario"]
    city, _ = ensure_city_map(scenario, default_map_path(workdir, scenario), ["sub6", "mmwave"])
    world = world_from_city(city, band or config["band"])
    tcfg = {**config["training"], "robust": {**config["training"]["robust"], "init_steps": 0}}
    agent = make_agent(tcfg, world, device)
    state = load_checkpoint(path)
    try:
        if checkpoint == "latest":
            agent.load_state_dict(state["agent"])
        else:
            load_modules(agent, state)
    except STATE_MISMATCH as exc:
        raise BadInputError(
            f"{path}: does not fit run '{run.name}''s agent ({type(exc).__name__})"
        ) from None
    agent.run = run.name if checkpoint == "latest" else f"{run.name}@best"
    agent.name = config["training"]["algo"]
    return agent, world, config
