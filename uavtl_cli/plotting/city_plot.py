"""PNG of a city map: buildings and sites, then per band the SINR map with failures outlined."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uavtl_cli.maps.builder import CityMap
from uavtl_cli.plotting.map_axes import frame_map
from uavtl_cli.plotting.save import save_figure


def _draw_sites(ax, city: CityMap) -> None:
    az = np.radians(city.cfg["sites"]["sector_azimuths_deg"])
    arm = 0.04 * city.cfg["area_m"]
    for x, y, _h in city.base_stations:
        for a in az:
            ax.plot([x, x + arm * np.cos(a)], [y, y + arm * np.sin(a)], color="red", lw=1.0)
    ax.scatter(
        city.base_stations[:, 0],
        city.base_stations[:, 1],
        marker="^",
        s=60,
        color="red",
        edgecolor="white",
        linewidth=0.8,
        zorder=5,
        label="BS site",
    )


def plot_city_map(city: CityMap, path: str | Path) -> Path:
    """Write the figure atomically (temporary file, then ``os.replace``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    area = city.cfg["area_m"]
    bands = list(city.bands)
    fig, axes = plt.subplots(
        1, 1 + len(bands), figsize=(5.2 * (1 + len(bands)), 4.8), constrained_layout=True
    )
    axes = np.atleast_1d(axes)
    ax = axes[0]
    b = city.buildings
    rects = [Rectangle((x0, y0), x1 - x0, y1 - y0) for x0, y0, x1, y1, _h in b]
    coll = PatchCollection(rects, cmap="Greys", edgecolor="none")
    coll.set_array(b[:, 4])
    coll.set_clim(0, max(float(b[:, 4].max()) if len(b) else 1.0, 1.0))
    ax.add_collection(coll)
    fig.colorbar(coll, ax=ax, label="building height [m]", shrink=0.85)
    _draw_sites(ax, city)
    ax.set_title(f"{city.cfg['name']}: {len(b)} buildings, {len(city.base_stations)} sites")

    ext = (0.0, city.nx * city.cell_size_m, 0.0, city.ny * city.cell_size_m)
    centres_x = (np.arange(city.nx) + 0.5) * city.cell_size_m
    centres_y = (np.arange(city.ny) + 0.5) * city.cell_size_m
    for ax, name in zip(axes[1:], bands, strict=True):
        bm = city.bands[name]
        sinr = np.where(np.isfinite(bm.mean_sinr_db), bm.mean_sinr_db, np.nan)
        im = ax.imshow(sinr, origin="lower", extent=ext, cmap="viridis", interpolation="nearest")
        fig.colorbar(im, ax=ax, label="mean SINR [dB]", shrink=0.85)
        if bm.failure.any() and not bm.failure.all():
            ax.contour(centres_x, centres_y, bm.failure, levels=[0.5], colors="red", linewidths=1.0)
        ax.contourf(
            centres_x, centres_y, bm.failure, levels=[0.5, 1.5], colors="none", hatches=["////"]
        )
        _draw_sites(ax, city)
        freq = bm.attrs.get("frequency_hz", 0.0) / 1e9
        ax.set_title(f"{name} ({freq:g} GHz): failure share {bm.failure.mean():.1%}")
    for ax in axes:
        frame_map(ax, area)
    return save_figure(fig, path)
