"""ITU-R P.1410 statistical built-up area (docs/model.md, section 2).

Square footprints of side W = 1000 sqrt(alpha/beta) m on a regular grid of pitch
P = 1000/sqrt(beta) m, Rayleigh(gamma) heights clipped at a cap. The grid is centred in the area
so the margins on all sides are equal; a footprint crossing the border is clipped to the area.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavtl_cli.seeding import rng_for


@dataclass(frozen=True)
class CityLayout:
    """Buildings as boxes: columns x_min, y_min, x_max, y_max, height [m]."""

    buildings: np.ndarray  # (N, 5) float64
    area_m: float
    pitch_m: float
    width_m: float

    @property
    def built_fraction(self) -> float:
        b = self.buildings
        return float(((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])).sum() / self.area_m**2)

    @property
    def density_per_km2(self) -> float:
        return len(self.buildings) / (self.area_m / 1000.0) ** 2


def generate_buildings(city: dict, area_m: float, seed: int) -> CityLayout:
    """Generate the buildings of one city; fully determined by ``seed``."""
    alpha, beta, gamma = city["alpha"], city["beta"], city["gamma_m"]
    pitch = 1000.0 / np.sqrt(beta)
    width = 1000.0 * np.sqrt(alpha / beta)
    n = max(1, int(round(area_m / pitch)))
    offset = (area_m - n * pitch) / 2.0
    centres_1d = offset + pitch * (np.arange(n) + 0.5)
    cx, cy = np.meshgrid(centres_1d, centres_1d)
    cx, cy = cx.ravel(), cy.ravel()

    rng = rng_for(seed, "city.buildings")
    heights = rng.rayleigh(gamma, size=cx.size)
    if city["jitter"]:
        slack = (pitch - width) / 2.0
        cx = cx + rng.uniform(-slack, slack, size=cx.size)
        cy = cy + rng.uniform(-slack, slack, size=cy.size)
    if city["height_cap_m"] is not None:
        heights = np.minimum(heights, city["height_cap_m"])

    half = width / 2.0
    boxes = np.column_stack([cx - half, cy - half, cx + half, cy + half, heights])
    boxes[:, 0:4] = np.clip(boxes[:, 0:4], 0.0, area_m)
    keep = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
    return CityLayout(np.ascontiguousarray(boxes[keep]), area_m, float(pitch), float(width))


def no_fly_mask(
    buildings: np.ndarray, altitude_m: float, cell_size_m: float, nx: int, ny: int
) -> np.ndarray:
    """Cells whose centre lies in a footprint of a building at or above the flight altitude."""
    mask = np.zeros((ny, nx), dtype=np.uint8)
    xs = (np.arange(nx) + 0.5) * cell_size_m
    ys = (np.arange(ny) + 0.5) * cell_size_m
    for x0, y0, x1, y1, h in buildings:
        if h < altitude_m:
            continue
        ix = (xs >= x0) & (xs <= x1)
        iy = (ys >= y0) & (ys <= y1)
        mask[np.ix_(iy, ix)] = 1
    return mask


def p1410_los_probability(
    r_m: np.ndarray, h_tx: float, h_rx: float, alpha: float, beta: float, gamma: float
) -> np.ndarray:
    """ITU-R P.1410 closed-form LoS probability at ground distance ``r_m``
    (docs/model.md, section 2), for docs."""
    r = np.atleast_1d(np.asarray(r_m, dtype=float))
    out = np.ones_like(r)
    for i, ri in enumerate(r):
        m = int(np.floor(ri * np.sqrt(alpha * beta) / 1000.0 - 1.0))
        if m < 0:
            continue
        n = np.arange(m + 1)
        hn = h_tx - (n + 0.5) * (h_tx - h_rx) / (m + 1)
        out[i] = np.prod(1.0 - np.exp(-(hn**2) / (2.0 * gamma**2)))
    return out
