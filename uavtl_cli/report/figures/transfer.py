"""Figure 5: transfer learners against scratch learners at mmwave."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from uavtl_cli.report.collect import FULL, RunInfo, Skip
from uavtl_cli.report.figures.common import (
    ALGO_COLORS,
    TEACHER_COLORS,
    algo_bands,
    band_plot,
    color_of,
    envs_of,
    eval_curve,
    finish_figure,
    finish_panel,
    panels,
)


def fig_transfer_curves(runs: list[RunInfo], out: Path, d_th_of: Callable[[str], int]) -> Path:
    """Figure 5: transfer (robust or dueling teacher) against scratch learners at mmwave."""
    tl = [
        r
        for r in runs
        if r.kind == "transfer" and r.ablation == FULL and r.evals and r.d_th == d_th_of(r.env)
    ]
    if not tl:
        raise Skip("no transfer run (all options on) with metrics/evals.csv at the default d_th")
    scratch = [
        r
        for r in runs
        if r.kind == "scratch"
        and r.evals
        and r.env in {t.env for t in tl}
        and r.d_th == d_th_of(r.env)
    ]
    envs = envs_of(tl)
    fig, axes = panels(len(envs))
    for ax, env in zip(axes, envs, strict=True):
        mine = [r for r in tl if r.env == env]
        order = {a: i for i, a in enumerate(ALGO_COLORS)}
        found = {(r.teacher_algo or "?", r.algo) for r in mine}
        for key in sorted(found, key=lambda k: (order.get(k[0], len(order)), k)):
            group = [r for r in mine if (r.teacher_algo or "?", r.algo) == key]
            teacher_algo, algo = key
            label = f"transfer, {teacher_algo} teacher"
            if algo != teacher_algo:
                label += f" -> {algo}"
            band_plot(
                ax,
                [eval_curve(r) for r in group],
                f"{label} (n={len(group)})",
                color_of(teacher_algo, TEACHER_COLORS),
            )
        base = [r for r in scratch if r.env == env]
        algo_bands(ax, base, eval_curve, lambda a, n: f"scratch {a} (n={n})", linestyle="--")
        finish_panel(
            ax, f"{env} / mmwave, d_th = {d_th_of(env)}", "training episode at mmwave", True
        )
    return finish_figure(
        fig,
        axes,
        "success rate (greedy evaluation)",
        "Transfer learning to mmWave vs training from scratch\n(mean and 1-SD band over seeds)",
        out,
    )
