"""The frame every map panel shares: the square city area in metres, equal aspect."""

from __future__ import annotations


def frame_map(ax, area_m: float) -> None:
    """Limits, aspect and axis labels of a panel that shows the city's area_m x area_m."""
    ax.set_xlim(0, area_m)
    ax.set_ylim(0, area_m)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
