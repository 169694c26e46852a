"""Figures 1-4: the sub6 teachers' training (success, failures, return) and the budget's effect."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from uavtl_cli.plotting.save import save_figure
from uavtl_cli.report.collect import RunInfo, Skip, mean_sd
from uavtl_cli.report.figures.common import (
    ALGO_COLORS,
    SMOOTH_EPISODES,
    algo_bands,
    color_of,
    default_teachers,
    envs_of,
    eval_curve,
    finish_figure,
    finish_panel,
    moving_average,
    panels,
    pyplot,
)


def fig_success_curves(runs: list[RunInfo], out: Path, d_th_of: Callable[[str], int]) -> Path:
    """Figure 1: periodic greedy evaluation success of the sub6 teachers."""
    teachers = [r for r in default_teachers(runs, d_th_of) if r.evals]
    if not teachers:
        raise Skip("no sub6 teacher run with metrics/evals.csv at the default d_th")
    envs = envs_of(teachers)
    fig, axes = panels(len(envs))
    for ax, env in zip(axes, envs, strict=True):
        mine = [r for r in teachers if r.env == env]
        algo_bands(ax, mine, eval_curve)
        oracle = [v for r in mine for v in r.evals.get("oracle_success_rate", [])]
        if oracle and np.isfinite(np.nanmean(oracle)):
            ax.axhline(np.nanmean(oracle), color="0.3", ls=":", lw=1.2, label="oracle")
        finish_panel(ax, f"{env} / sub6, d_th = {d_th_of(env)}", "training episode", True)
    return finish_figure(
        fig,
        axes,
        "success rate (greedy evaluation)",
        "Teacher training at sub6: robust vs Dueling DDQN\n(mean and 1-SD band over seeds)",
        out,
    )


def failure_bars(
    runs: list[RunInfo], d_th_of: Callable[[str], int]
) -> dict[tuple[str, str], tuple[float, float, int]]:
    """{(env, algo): (mean, SD, n)} over finished sub6 teachers of each run's mean failures per
    training episode (an unfinished run's mean would cover an earlier, shorter span)."""
    teachers = [
        r
        for r in default_teachers(runs, d_th_of)
        if r.finished and len(r.episodes.get("failures", []))
    ]
    bars = {}
    for key in sorted({(r.env, r.algo) for r in teachers}):
        values = [
            float(np.nanmean(r.episodes["failures"])) for r in teachers if (r.env, r.algo) == key
        ]
        bars[key] = mean_sd(values)
    return bars


def fig_training_failures(runs: list[RunInfo], out: Path, d_th_of: Callable[[str], int]) -> Path:
    """Figure 2: mean radio failures per training episode, robust vs dueling, per env."""
    stats = failure_bars(runs, d_th_of)
    if not stats:
        raise Skip("no finished sub6 teacher run with metrics/episodes.csv at the default d_th")
    plt = pyplot()
    envs = sorted({env for env, _ in stats})
    algos = [a for a in ALGO_COLORS if any(k[1] == a for k in stats)]
    algos += sorted({a for _, a in stats} - set(algos))
    width = 0.8 / len(algos)
    top = max(d_th_of(env) for env in envs)
    fig, ax = plt.subplots(figsize=(max(5.0, 1.9 * len(envs) + 2.5), 4.2), constrained_layout=True)
    for j, algo in enumerate(algos):
        xs, means, sds, ns = [], [], [], []
        for i, env in enumerate(envs):
            if (env, algo) not in stats:
                continue
            mean, sd, n = stats[(env, algo)]
            xs.append(i - 0.4 + width * (j + 0.5))
            means.append(mean)
            sds.append(sd)
            top = max(top, mean + sd)
            ns.append(n)
        bars = ax.bar(
            xs, means, width * 0.92, yerr=sds, capsize=4, color=color_of(algo), label=algo
        )
        for bar, n in zip(bars, ns, strict=True):
            ax.annotate(
                f"n={n}",
                (bar.get_x() + bar.get_width() / 2, 0),
                xytext=(0, 3),
                textcoords="offset points",
                ha="center",
                fontsize=7,
                color="white",
            )
    ax.set_ylim(0, 1.3 * top)
    for i, env in enumerate(envs):
        ax.hlines(
            d_th_of(env),
            i - 0.45,
            i + 0.45,
            colors="red",
            linestyles="--",
            lw=1.2,
            label="budget d_th" if i == 0 else None,
        )
    ax.set_xticks(range(len(envs)), envs)
    ax.set_xlabel("environment (sub6)")
    ax.set_ylabel("radio failures per training episode")
    ax.set_title("Constraint satisfaction during training (error bars: SD over seeds)")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="upper right", ncol=len(algos) + 1)
    return save_figure(fig, out)


def fig_return_curves(runs: list[RunInfo], out: Path, d_th_of: Callable[[str], int]) -> Path:
    """Figure 3: smoothed training return of the sub6 teachers."""
    teachers = [r for r in default_teachers(runs, d_th_of) if len(r.episodes.get("return", []))]
    if not teachers:
        raise Skip("no sub6 teacher run with metrics/episodes.csv at the default d_th")
    envs = envs_of(teachers)
    fig, axes = panels(len(envs))
    for ax, env in zip(axes, envs, strict=True):
        mine = [r for r in teachers if r.env == env]
        algo_bands(ax, mine, smoothed_return)
        finish_panel(ax, f"{env} / sub6, d_th = {d_th_of(env)}", "training episode")
    return finish_figure(
        fig,
        axes,
        f"return ({SMOOTH_EPISODES}-episode moving average)",
        "Cumulative reward during training at sub6\n(mean and 1-SD band over seeds)",
        out,
    )


def smoothed_return(r: RunInfo) -> tuple[np.ndarray, np.ndarray]:
    return r.episodes["episode"], moving_average(r.episodes["return"])


def fig_dth_effect(runs: list[RunInfo], out: Path) -> Path:
    """Figure 4: final success and mean path length against d_th, per env and algorithm."""
    teachers = [r for r in runs if r.kind == "teacher" and r.finished]
    series = {}
    for key in sorted({(r.env, r.algo) for r in teachers}):
        mine = [r for r in teachers if (r.env, r.algo) == key]
        if len({r.d_th for r in mine}) >= 2:
            series[key] = mine
    if not series:
        raise Skip(
            "no environment has finished sub6 teacher runs of one algorithm at two or "
            "more values of d_th"
        )
    plt = pyplot()
    fig, (ax_s, ax_l) = plt.subplots(1, 2, figsize=(10.5, 4.2), constrained_layout=True)
    markers = "osD^vP*X"
    for k, ((env, algo), mine) in enumerate(series.items()):
        d_values = sorted({r.d_th for r in mine})
        label = f"{env} / {algo}"
        for ax, key in ((ax_s, "success_rate"), (ax_l, "mean_steps")):
            stats = [mean_sd(r.final.get(key) for r in mine if r.d_th == d) for d in d_values]
            xs = [d for d, s in zip(d_values, stats, strict=True) if s[0] is not None]
            ax.errorbar(
                xs,
                [s[0] for s in stats if s[0] is not None],
                yerr=[s[1] for s in stats if s[0] is not None],
                marker=markers[k % len(markers)],
                capsize=4,
                color=color_of(algo) if len(series) <= 2 else None,
                label=label,
            )
    ax_s.set_ylabel("success rate (final evaluation)")
    ax_s.set_ylim(-0.02, 1.02)
    ax_l.set_ylabel("mean path length of successful missions [steps]")
    for ax in (ax_s, ax_l):
        ax.set_xlabel("failure budget d_th [radio failures]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Impact of the connectivity outage threshold d_th (sub6 teachers)", fontsize=11)
    return save_figure(fig, out)
