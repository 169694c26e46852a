"""PNG of paths over a band's failure map (the style of the paper's radio-map figure)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uavtl_cli.plotting.map_axes import frame_map
from uavtl_cli.plotting.save import save_figure


def plot_paths_png(
    city, world, trajectory: list[np.ndarray], episodes, path: str | Path, title: str = "paths"
) -> Path:
    """``trajectory``: list over time of (n, 2) positions; a UAV's path ends when it is done."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    area = world.area_m
    fig, ax = plt.subplots(figsize=(6.4, 6.0), constrained_layout=True)
    ext = (
        0.0,
        world.failure.shape[1] * world.cell_size_m,
        0.0,
        world.failure.shape[0] * world.cell_size_m,
    )
    ax.imshow(
        world.failure,
        origin="lower",
        extent=ext,
        cmap="Reds",
        vmin=0,
        vmax=1.6,
        interpolation="nearest",
        alpha=0.9,
    )
    for x0, y0, x1, y1, _h in city.buildings:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=0.3, ec="0.55"))
    sites = city.base_stations
    ax.scatter(sites[:, 0], sites[:, 1], marker="^", s=60, color="black", zorder=5, label="BS")
    gx, gy = world.goal_m
    w = world.goal_half_width_m
    ax.add_patch(
        Rectangle((gx - w, gy - w), 2 * w, 2 * w, fill=False, lw=2, ec="blue", label="goal")
    )
    traj = np.stack(trajectory)  # (T + 1, n, 2)
    for k in range(traj.shape[1]):
        pts = traj[: episodes.steps[k] + 1, k]
        ok = bool(episodes.success[k])
        ax.plot(pts[:, 0], pts[:, 1], color="green" if ok else "darkorange", lw=1.4, alpha=0.9)
        ax.plot(*pts[0], "o", color="green" if ok else "darkorange", ms=4)
    ax.plot([], [], color="green", label="success")
    ax.plot([], [], color="darkorange", label="failure / timeout")
    n_ok = int(episodes.success.sum())
    ax.set_title(
        f"{world.env} / {world.band}: {title}, {n_ok}/{traj.shape[1]} successful "
        f"(d_th = {world.failure_budget})"
    )
    frame_map(ax, area)
    ax.legend(loc="lower left", fontsize=7, framealpha=0.9)
    return save_figure(fig, path)
