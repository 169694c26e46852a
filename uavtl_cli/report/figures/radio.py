"""Figure 6: the highrise radio maps with the paths a teacher and a transfer learner fly."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from uavtl_cli.plotting.radio_paths import plot_radio_paths
from uavtl_cli.report.collect import FULL, RunInfo, Skip

PATH_STARTS = 4  # paths drawn on each radio map
RADIO_MAP_ENV = "highrise"


def _pick_teacher(runs: list[RunInfo], d_th_of: Callable[[str], int]) -> RunInfo | None:
    cands = [r for r in runs if r.env == RADIO_MAP_ENV and r.kind == "teacher" and r.has_checkpoint]
    if not cands:
        return None
    return min(
        cands,
        key=lambda r: (
            r.algo != "robust",
            r.d_th != d_th_of(r.env),
            not r.finished,
            -((r.final or {}).get("success_rate") or 0.0),
            r.name,
        ),
    )


def _pick_transfer(runs: list[RunInfo]) -> list[RunInfo]:
    """Highrise transfer runs with a checkpoint, best first (full options, finished, success)."""
    cands = [
        r
        for r in runs
        if r.env == RADIO_MAP_ENV
        and r.kind == "transfer"
        and r.has_checkpoint
        and r.band == "mmwave"
    ]
    return sorted(
        cands,
        key=lambda r: (
            r.ablation != FULL,
            not r.finished,
            -((r.final or {}).get("success_rate") or 0.0),
            r.name,
        ),
    )


def _rollout_paths(agent, world, scenario: dict, n: int):
    from uavtl_cli.evaluation.rollout import evaluation_starts, rollout

    ev = scenario["evaluation"]
    starts = evaluation_starts(world, ev["episodes"], ev["seed"])[:n]
    trajectory: list[np.ndarray] = []
    episodes = rollout(agent, world, starts, ev["seed"], trajectory=trajectory)
    return trajectory, episodes


def fig_radio_maps(
    runs: list[RunInfo],
    out: Path,
    d_th_of: Callable[[str], int],
    workdir: Path | None,
    notes: list[str],
    progress=None,
) -> Path:
    """Figure 6: the highrise teacher's paths at sub6 and the best transfer run's at mmwave."""
    from uavtl_cli.errors import UavtlError
    from uavtl_cli.maps.cache import default_map_path, ensure_city_map
    from uavtl_cli.progress import band_progress
    from uavtl_cli.training.load import load_trained

    teacher = _pick_teacher(runs, d_th_of)
    if teacher is None:
        raise Skip(f"no {RADIO_MAP_ENV} sub6 teacher run with checkpoints/latest.pt")
    wd = teacher.workdir or workdir
    if wd is None:
        raise Skip(
            f"run {teacher.name} is not inside a work directory (WORKDIR/runs/NAME), so "
            "its city map cannot be found"
        )
    scenario = teacher.scenario
    try:
        city, _ = ensure_city_map(
            scenario,
            default_map_path(wd, scenario),
            ["sub6", "mmwave"],
            progress=band_progress(progress) if progress is not None else None,
        )
        agent, world, _ = load_trained(teacher.run, wd, band="sub6")
    except UavtlError as exc:
        raise Skip(f"cannot load run {teacher.name}: {exc}") from None
    panels = [
        (world, *_rollout_paths(agent, world, scenario, PATH_STARTS), f"teacher {teacher.name}")
    ]
    mm = None
    for cand in _pick_transfer(runs):
        try:
            agent, world, _ = load_trained(cand.run, cand.workdir or wd)
        except Exception as exc:  # noqa: BLE001 - any unloadable checkpoint: try the next run
            notes.append(f"figure 6: transfer run {cand.name} could not be loaded ({exc})")
            continue
        if world.config_sha256 != city.config_sha256:
            notes.append(f"figure 6: transfer run {cand.name} is on another city map; not used")
            continue
        mm = (
            world,
            *_rollout_paths(agent, world, cand.scenario, PATH_STARTS),
            f"transfer {cand.name}",
        )
        break
    if mm is None:
        notes.append(
            f"figure 6: no loadable {RADIO_MAP_ENV} transfer run; the mmwave panel shows the "
            f"sub6 teacher {teacher.name} flown at mmwave"
        )
        try:
            agent, world, _ = load_trained(teacher.run, wd, band="mmwave")
        except UavtlError as exc:
            raise Skip(f"cannot load run {teacher.name} at mmwave: {exc}") from None
        mm = (
            world,
            *_rollout_paths(agent, world, scenario, PATH_STARTS),
            f"teacher {teacher.name} (no transfer)",
        )
    panels.append(mm)
    return plot_radio_paths(city, panels, out)
