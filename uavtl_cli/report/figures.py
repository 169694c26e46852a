"""The figures of the paper's section V, drawn from run folders (matplotlib, Agg backend).

Every builder takes the classified runs and returns the PNG it wrote, or raises ``Skip`` with
the reason a figure cannot be drawn from the runs at hand (the report lists it as skipped).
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
from uavtl_cli.report.collect import FULL, RunInfo, Skip, mean_sd

ALGO_COLORS = {"robust": "tab:blue", "dueling": "tab:orange"}
TEACHER_COLORS = {"robust": "tab:green", "dueling": "tab:purple"}
SMOOTH_EPISODES = 100  # moving-average window of the return curves (figure 3)
PATH_STARTS = 4  # paths drawn on each radio map (figure 6)
RADIO_MAP_ENV = "highrise"

FIGURES = {
    "fig1_success_vs_episode": "greedy evaluation success vs training episode of the sub6 "
    "teachers, robust vs dueling, per environment (mean and 1-SD band over seeds, default d_th)",
    "fig2_training_failures": "radio failures per training episode of the finished sub6 "
    "teachers, robust vs dueling, per environment (mean over seeds of each run's mean; error "
    "bars: SD over seeds; dashed: the budget d_th)",
    "fig3_return_vs_episode": f"training return vs episode of the sub6 teachers "
    f"({SMOOTH_EPISODES}-episode moving average; mean and 1-SD band over seeds)",
    "fig4_dth_effect": "final success and mean path length vs the failure budget d_th of the "
    "sub6 teachers (final_eval.json; mean and SD over seeds)",
    "fig5_transfer_success": "greedy evaluation success vs episode at mmwave: transfer from a "
    "robust and from a dueling teacher against learning from scratch (mean and 1-SD band)",
    "fig6_radio_maps_highrise": "highrise radio maps (mean SINR, failure cells outlined) at sub6 "
    "and mmwave with paths returned from the first standard evaluation starts",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _label(algo: str, n: int) -> str:
    return f"{algo} (n={n})"


def _color(algo: str, table: dict[str, str] = ALGO_COLORS) -> str:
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


def _panels(n: int, width: float = 5.0, height: float = 3.9, sharey: bool = True):
    plt = _pyplot()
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


def _band_plot(ax, curves, label: str, color: str, linestyle: str = "-") -> None:
    x, mean, sd, _ = aggregate_curves(curves)
    if not len(x):
        return
    ax.plot(x, mean, color=color, lw=1.6, ls=linestyle, label=label)
    ax.fill_between(x, mean - sd, mean + sd, color=color, alpha=0.18, lw=0)


def _teachers(runs: list[RunInfo], d_th_of: Callable[[str], int]) -> list[RunInfo]:
    return [r for r in runs if r.kind == "teacher" and r.d_th == d_th_of(r.env)]


def _envs(runs: list[RunInfo]) -> list[str]:
    return sorted({r.env for r in runs})


def _algos(runs: list[RunInfo]) -> list[str]:
    known = [a for a in ALGO_COLORS if any(r.algo == a for r in runs)]
    return known + sorted({r.algo for r in runs} - set(known))


def _eval_curve(r: RunInfo, key: str = "success_rate") -> tuple[np.ndarray, np.ndarray]:
    return r.evals.get("episode", np.empty(0)), r.evals.get(key, np.empty(0))


def fig_success_curves(runs: list[RunInfo], out: Path, d_th_of: Callable[[str], int]) -> Path:
    """Figure 1: periodic greedy evaluation success of the sub6 teachers."""
    teachers = [r for r in _teachers(runs, d_th_of) if r.evals]
    if not teachers:
        raise Skip("no sub6 teacher run with metrics/evals.csv at the default d_th")
    envs = _envs(teachers)
    fig, axes = _panels(len(envs))
    for ax, env in zip(axes, envs, strict=True):
        mine = [r for r in teachers if r.env == env]
        for algo in _algos(mine):
            group = [r for r in mine if r.algo == algo]
            _band_plot(ax, [_eval_curve(r) for r in group], _label(algo, len(group)), _color(algo))
        oracle = [v for r in mine for v in r.evals.get("oracle_success_rate", [])]
        if oracle and np.isfinite(np.nanmean(oracle)):
            ax.axhline(np.nanmean(oracle), color="0.3", ls=":", lw=1.2, label="oracle")
        ax.set_title(f"{env} / sub6, d_th = {d_th_of(env)}")
        ax.set_xlabel("training episode")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8, framealpha=0.85)
    axes[0].set_ylabel("success rate (greedy evaluation)")
    fig.suptitle(
        "Teacher training at sub6: robust vs Dueling DDQN\n(mean and 1-SD band over seeds)",
        fontsize=11,
    )
    return save_figure(fig, out)


def failure_bars(
    runs: list[RunInfo], d_th_of: Callable[[str], int]
) -> dict[tuple[str, str], tuple[float, float, int]]:
    """{(env, algo): (mean, SD, n)} over finished sub6 teachers of each run's mean failures per
    training episode (an unfinished run's mean would cover an earlier, shorter span)."""
    teachers = [
        r for r in _teachers(runs, d_th_of) if r.finished and len(r.episodes.get("failures", []))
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
    plt = _pyplot()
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
        bars = ax.bar(xs, means, width * 0.92, yerr=sds, capsize=4, color=_color(algo), label=algo)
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
    teachers = [r for r in _teachers(runs, d_th_of) if len(r.episodes.get("return", []))]
    if not teachers:
        raise Skip("no sub6 teacher run with metrics/episodes.csv at the default d_th")
    envs = _envs(teachers)
    fig, axes = _panels(len(envs))
    for ax, env in zip(axes, envs, strict=True):
        mine = [r for r in teachers if r.env == env]
        for algo in _algos(mine):
            group = [r for r in mine if r.algo == algo]
            curves = [(r.episodes["episode"], moving_average(r.episodes["return"])) for r in group]
            _band_plot(ax, curves, _label(algo, len(group)), _color(algo))
        ax.set_title(f"{env} / sub6, d_th = {d_th_of(env)}")
        ax.set_xlabel("training episode")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8, framealpha=0.85)
    axes[0].set_ylabel(f"return ({SMOOTH_EPISODES}-episode moving average)")
    fig.suptitle(
        "Cumulative reward during training at sub6\n(mean and 1-SD band over seeds)", fontsize=11
    )
    return save_figure(fig, out)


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
    plt = _pyplot()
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
                color=_color(algo) if len(series) <= 2 else None,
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
    envs = _envs(tl)
    fig, axes = _panels(len(envs))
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
            _band_plot(
                ax,
                [_eval_curve(r) for r in group],
                f"{label} (n={len(group)})",
                _color(teacher_algo, TEACHER_COLORS),
            )
        base = [r for r in scratch if r.env == env]
        for algo in _algos(base):
            group = [r for r in base if r.algo == algo]
            _band_plot(
                ax,
                [_eval_curve(r) for r in group],
                f"scratch {algo} (n={len(group)})",
                _color(algo),
                linestyle="--",
            )
        ax.set_title(f"{env} / mmwave, d_th = {d_th_of(env)}")
        ax.set_xlabel("training episode at mmwave")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8, framealpha=0.85)
    axes[0].set_ylabel("success rate (greedy evaluation)")
    fig.suptitle(
        "Transfer learning to mmWave vs training from scratch\n(mean and 1-SD band over seeds)",
        fontsize=11,
    )
    return save_figure(fig, out)


# --- figure 6: radio maps with returned paths -------------------------------------------------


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


def plot_radio_paths(city, panels: list[tuple], path: Path) -> Path:
    """One panel per (world, trajectory, episodes, title): mean SINR map of the world's band,
    failure cells outlined, buildings, sites, goal and the paths (the paper's radio-map figure)."""
    import matplotlib.patheffects as pe
    from matplotlib.patches import Rectangle

    plt = _pyplot()
    fig, axes = plt.subplots(
        1, len(panels), figsize=(6.0 * len(panels), 5.4), constrained_layout=True, squeeze=False
    )
    area = float(city.cfg["area_m"])
    p_th = float(city.cfg["map"]["outage_threshold"])  # a failure cell: P_out >= p_th
    ext = (0.0, city.nx * city.cell_size_m, 0.0, city.ny * city.cell_size_m)
    cx = (np.arange(city.nx) + 0.5) * city.cell_size_m
    cy = (np.arange(city.ny) + 0.5) * city.cell_size_m
    outline = [pe.Stroke(linewidth=3.2, foreground="black"), pe.Normal()]
    for ax, (world, trajectory, episodes, title) in zip(axes[0], panels, strict=True):
        bm = city.bands[world.band]
        sinr = np.where(np.isfinite(bm.mean_sinr_db), bm.mean_sinr_db, np.nan)
        im = ax.imshow(sinr, origin="lower", extent=ext, cmap="viridis", interpolation="nearest")
        fig.colorbar(im, ax=ax, label="mean SINR [dB]", shrink=0.85)
        if bm.failure.any() and not bm.failure.all():
            ax.contour(cx, cy, bm.failure, levels=[0.5], colors="red", linewidths=0.9)
        ax.plot([], [], color="red", lw=0.9, label=f"radio failure (P_out >= {p_th:g})")
        for x0, y0, x1, y1, _h in city.buildings:
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=0.25, ec="0.85"))
        sites = city.base_stations
        ax.scatter(
            sites[:, 0],
            sites[:, 1],
            marker="^",
            s=45,
            color="black",
            ec="white",
            lw=0.6,
            zorder=5,
            label="BS site",
        )
        gx, gy = world.goal_m
        w = world.goal_half_width_m
        ax.add_patch(
            Rectangle(
                (gx - w, gy - w),
                2 * w,
                2 * w,
                fill=False,
                lw=2.0,
                ec="magenta",
                zorder=6,
                label="destination",
            )
        )
        traj = np.stack(trajectory)
        for k in range(traj.shape[1]):
            pts = traj[: episodes.steps[k] + 1, k]
            ok = bool(episodes.success[k])
            color = "white" if ok else "orange"
            ax.plot(pts[:, 0], pts[:, 1], color=color, lw=1.6, zorder=7, path_effects=outline)
            ax.plot(*pts[0], "o", color=color, ms=6, mec="black", zorder=8)
        ax.plot([], [], color="white", lw=1.6, path_effects=outline, label="path: success")
        ax.plot(
            [],
            [],
            color="orange",
            lw=1.6,
            path_effects=outline,
            label="path: failed (budget or time)",
        )
        n_ok = int(episodes.success.sum())
        freq = bm.attrs.get("frequency_hz", 0.0) / 1e9
        ax.set_title(
            f"{world.band} ({freq:g} GHz): {title}\n"
            f"{n_ok}/{traj.shape[1]} missions successful, d_th = {world.failure_budget}",
            fontsize=10,
        )
        ax.set_xlim(0, area)
        ax.set_ylim(0, area)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(loc="lower left", fontsize=7, framealpha=0.85)
    fig.suptitle(
        f"{city.cfg['name']}: radio maps and returned paths (failure cell: outage probability "
        f"P_out >= {p_th:g})",
        fontsize=11,
    )
    return save_figure(fig, path)
