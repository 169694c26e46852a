"""Regenerate the figures of docs/ (run from the repository root):

    python docs/make_figures.py

- docs/figures/los_share_vs_p1410.png: the geometric LoS share of generated cities beside the
  ITU-R P.1410 closed form, per environment (docs/model.md, section 2, explains the gap);
- docs/figures/<env>-seed0.png: the maps of each shipped 1 km scenario (uavtl plot-city).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uavtl_cli.city.buildings import generate_buildings, p1410_los_probability
from uavtl_cli.config.scenario import load_scenario
from uavtl_cli.radio.los import line_of_sight

OUT = Path(__file__).resolve().parent / "figures"
ENVS = ("suburban", "urban", "dense_urban", "highrise")


def los_share_curves(
    env: str,
    h_tx: float,
    h_rx: float = 100.0,
    n_sites: int = 60,
    n_points: int = 3000,
    seed: int = 0,
):
    """Geometric LoS share vs ground distance for sites at random street points of a 3 km city."""
    cfg = load_scenario(env)
    area = 3000.0
    b = generate_buildings(cfg["city"], area, seed).buildings
    rng = np.random.default_rng(seed)
    sites = []
    while len(sites) < n_sites:
        x, y = rng.uniform(1000, 2000, 2)  # central km: every distance up to 1 km stays inside
        inside = (x > b[:, 0]) & (x < b[:, 2]) & (y > b[:, 1]) & (y < b[:, 3])
        if not inside.any():
            sites.append((x, y, h_tx))
    sites = np.array(sites)
    r = rng.uniform(0, 1000, n_points)
    ang = rng.uniform(0, 2 * np.pi, n_points)
    edges = np.linspace(0, 1000, 21)
    hits = np.zeros(len(edges) - 1)
    counts = np.zeros(len(edges) - 1)
    for s in sites:
        pts = np.column_stack(
            [s[0] + r * np.cos(ang), s[1] + r * np.sin(ang), np.full(n_points, h_rx)]
        )
        los = line_of_sight(s[None, :], pts, b, area)[0]
        idx = np.digitize(r, edges) - 1
        np.add.at(hits, idx, los)
        np.add.at(counts, idx, 1)
    centres = (edges[:-1] + edges[1:]) / 2
    city = cfg["city"]
    closed = p1410_los_probability(
        centres, h_rx, h_tx, city["alpha"], city["beta"], city["gamma_m"]
    )
    return centres, hits / counts, closed


def los_figure() -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(ENVS), figsize=(16, 3.8), sharey=True, constrained_layout=True)
    rows = []
    for ax, env in zip(axes, ENVS, strict=True):
        for h_tx, style in ((25.0, "-"), (50.0, "--")):
            r, geo, closed = los_share_curves(env, h_tx)
            ax.plot(r, geo, "o" + style, ms=3, label=f"generated city, BS {h_tx:g} m")
            ax.plot(r, closed, style, color="k", lw=1, label=f"P.1410 closed form, BS {h_tx:g} m")
            rows.append((env, h_tx, r, geo, closed))
        ax.set_title(env)
        ax.set_xlabel("ground distance BS-UAV [m]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("LoS share (UAV at 100 m)")
    axes[0].legend(fontsize=7)
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "los_share_vs_p1410.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    for env, h_tx, r, geo, closed in rows:
        picks = [np.argmin(abs(r - d)) for d in (125, 275, 525, 975)]
        cells = " | ".join(f"{geo[i]:.2f} / {closed[i]:.2f}" for i in picks)
        print(f"| {env} | {h_tx:g} | {cells} |")
    return path


def city_figures() -> None:
    from uavtl_cli.maps.builder import build_city_map
    from uavtl_cli.plotting.city_plot import plot_city_map

    for env in ENVS:
        plot_city_map(build_city_map(load_scenario(env)), OUT / f"{env}-seed0.png")


if __name__ == "__main__":
    print("| env | BS height [m] | r = 125 m | 275 m | 525 m | 975 m |  (generated / closed form)")
    print(los_figure())
    city_figures()
