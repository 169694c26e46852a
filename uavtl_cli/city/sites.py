"""Base-station sites (docs/model.md, section 3): listed positions, moved out of any footprint they
fall in."""

from __future__ import annotations

import numpy as np

# Distance kept between a moved site and the wall it was pushed past [m].
STREET_MARGIN_M = 1.0


def _inside(x: float, y: float, b: np.ndarray) -> np.ndarray:
    return (x > b[:, 0]) & (x < b[:, 2]) & (y > b[:, 1]) & (y < b[:, 3])


def place_sites(
    positions_m: list[list[float]], height_m: float, buildings: np.ndarray, area_m: float
) -> np.ndarray:
    """Sites as (B, 3) x, y, height [m]; a site inside a footprint moves to the nearest street
    point (just past the nearest wall), which keeps the layout editable and reproducible."""
    out = np.empty((len(positions_m), 3))
    for i, (x, y) in enumerate(positions_m):
        for _ in range(8):  # pushed into a neighbour: push again (streets are never that narrow)
            hit = np.flatnonzero(_inside(x, y, buildings))
            if hit.size == 0:
                break
            x0, y0, x1, y1 = buildings[hit[0], :4]
            moves = [
                (x0 - STREET_MARGIN_M, y),
                (x1 + STREET_MARGIN_M, y),
                (x, y0 - STREET_MARGIN_M),
                (x, y1 + STREET_MARGIN_M),
            ]
            moves = [(mx, my) for mx, my in moves if 0.0 <= mx <= area_m and 0.0 <= my <= area_m]
            x, y = min(moves, key=lambda m: (m[0] - x) ** 2 + (m[1] - y) ** 2)
        out[i] = (x, y, height_m)
    return out


def sector_links(n_sites: int, azimuths_deg: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Link k = (site, sector) in site-major order: the site index and boresight of each link."""
    n_sec = len(azimuths_deg)
    site_of_link = np.repeat(np.arange(n_sites), n_sec)
    boresight = np.tile(np.asarray(azimuths_deg, dtype=float), n_sites)
    return site_of_link, boresight
