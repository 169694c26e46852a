"""What the report's figures share: colours, the seed-averaged curves and the panel grid.

Curves are averaged over seeds episode by episode: at each episode, the mean and the 1-SD band
over the runs that logged it, so an unfinished run still contributes to the part it reached.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from uavtl_cli.plotting.save import save_figure
from uavtl_cli.report.collect import RunInfo

ALGO_COLORS = {"robust": "tab:blue", "dueling": "tab:orange"}
TEACHER_COLORS = {"robust": "tab:green", "dueling": "tab:purple"}
SMOOTH_EPISODES = 100  # moving-average window of the return curves (figure 3)


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def series_label(algo: str, n: int) -> str:
    return f"{algo} (n={n})"


def color_of(algo: str, table: dict[str, str] = ALGO_COLORS) -> str:
    return table.get(algo, "tab:gray")


def aggregate_curves(
    curves: Sequence[tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(x, mean, SD, n) over runs at each x any run logged; SD is the sample SD (0 for one run)."""
    curves = [
        (np.asarray(x, float), np.asarray(y, float))
        for x, y in curves
        if len(x) and len(x) == len(y)  # a log without the column gives no curve
    ]
    if not curves:
        empty = np.empty(0)
        return empty, empty, empty, empty
    xs = np.unique(np.concatenate([x for x, _ in curves]))
    grid = np.full((len(curves), len(xs)), np.nan)
    for i, (x, y) in enumerate(curves):
        grid[i, np.searchsorted(xs, x)] = y
    n = np.isfinite(grid).sum(axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(grid, axis=0)
        sd = np.where(n > 1, np.nanstd(grid, axis=0, ddof=1), 0.0)
    return xs, mean, sd, n


def moving_average(y: np.ndarray, window: int = SMOOTH_EPISODES) -> np.ndarray:
    """Trailing mean over the last ``window`` values (fewer at the start)."""
    y = np.asarray(y, float)
    c = np.concatenate([[0.0], np.cumsum(y)])
    i = np.arange(1, len(y) + 1)
    lo = np.maximum(0, i - window)
    return (c[i] - c[lo]) / (i - lo)


def panels(n: int, width: float = 5.0, height: float = 3.9, sharey: bool = True):
    plt = pyplot()
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(max(width * cols, 6.8), height * rows),
        squeeze=False,
        sharey=sharey,
        constrained_layout=True,
    )
    flat = list(axes.flat)
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def band_plot(ax, curves, label: str, color: str, linestyle: str = "-") -> None:
    x, mean, sd, _ = aggregate_curves(curves)
    if not len(x):
        return
    ax.plot(x, mean, color=color, lw=1.6, ls=linestyle, label=label)
    ax.fill_between(x, mean - sd, mean + sd, color=color, alpha=0.18, lw=0)


def algo_bands(
    ax,
    runs: list[RunInfo],
    curve_of: Callable[[RunInfo], tuple[np.ndarray, np.ndarray]],
    label_of: Callable[[str, int], str] | None = None,
    linestyle: str = "-",
) -> None:
    """One band per algorithm of ``runs``: the mean and 1-SD band of ``curve_of`` over its seeds."""
    for algo in algos_of(runs):
        group = [r for r in runs if r.algo == algo]
        label = (label_of or series_label)(algo, len(group))
        band_plot(ax, [curve_of(r) for r in group], label, color_of(algo), linestyle)


def finish_panel(ax, title: str, xlabel: str, unit_range: bool = False) -> None:
    """Title, x label, grid and legend of one panel; ``unit_range``: y from 0 to 1 (rates)."""
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    if unit_range:
        ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)


def finish_figure(fig, axes: list, ylabel: str, title: str, out: Path) -> Path:
    """The shared y label and the title of a panel grid, then the PNG (atomic)."""
    axes[0].set_ylabel(ylabel)
    fig.suptitle(title, fontsize=11)
    return save_figure(fig, out)


def default_teachers(runs: list[RunInfo], d_th_of: Callable[[str], int]) -> list[RunInfo]:
    return [r for r in runs if r.kind == "teacher" and r.d_th == d_th_of(r.env)]


def envs_of(runs: list[RunInfo]) -> list[str]:
    return sorted({r.env for r in runs})


def algos_of(runs: list[RunInfo]) -> list[str]:
    known = [a for a in ALGO_COLORS if any(r.algo == a for r in runs)]
    return known + sorted({r.algo for r in runs} - set(known))


def eval_curve(r: RunInfo, key: str = "success_rate") -> tuple[np.ndarray, np.ndarray]:
    return r.evals.get("episode", np.empty(0)), r.evals.get(key, np.empty(0))
