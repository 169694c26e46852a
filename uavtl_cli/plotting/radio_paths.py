"""PNG of radio maps with returned paths, one panel per band (the paper's radio-map figure)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uavtl_cli.plotting.map_axes import frame_map
from uavtl_cli.plotting.save import save_figure


def plot_radio_paths(city, panels: list[tuple], path: Path) -> Path:
    """One panel per (world, trajectory, episodes, title): mean SINR map of the world's band,
    failure cells outlined, buildings, sites, goal and the paths (the paper's radio-map figure)."""
    import matplotlib
    import matplotlib.patheffects as pe
    from matplotlib.patches import Rectangle

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
        frame_map(ax, area)
        ax.legend(loc="lower left", fontsize=7, framealpha=0.85)
    fig.suptitle(
        f"{city.cfg['name']}: radio maps and returned paths (failure cell: outage probability "
        f"P_out >= {p_th:g})",
        fontsize=11,
    )
    return save_figure(fig, path)
