"""Generated cities against the ITU-R P.1410 parameters; site placement; determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from uavtl_cli.city.buildings import generate_buildings, no_fly_mask, p1410_los_probability
from uavtl_cli.city.sites import place_sites
from uavtl_cli.config.scenario import load_scenario


@pytest.mark.parametrize("env", ["suburban", "urban", "dense_urban", "highrise"])
def test_density_and_built_fraction(env):
    cfg = load_scenario(env)
    city = cfg["city"]
    layout = generate_buildings(city, cfg["area_m"], cfg["seed"])
    # 1 km holds a whole number of pitches, so both agree to within the rounding of sqrt(beta).
    assert layout.density_per_km2 == pytest.approx(city["beta"], rel=0.05)
    assert layout.built_fraction == pytest.approx(city["alpha"], rel=0.05)
    big = generate_buildings(city, 10_000.0, 1)  # 10 km: rounding becomes negligible
    assert big.density_per_km2 == pytest.approx(city["beta"], rel=0.01)
    assert big.built_fraction == pytest.approx(city["alpha"], rel=0.01)
    w = layout.buildings[:, 2] - layout.buildings[:, 0]
    assert np.allclose(w, 1000 * np.sqrt(city["alpha"] / city["beta"]))


def test_clipped_rayleigh_heights():
    city = {"alpha": 0.5, "beta": 300.0, "gamma_m": 50.0, "height_cap_m": 90.0, "jitter": False}
    h = generate_buildings(city, 6000.0, 5).buildings[:, 4]
    cap_share = np.exp(-(90.0**2) / (2 * 50.0**2))  # Rayleigh survival at the cap: 19.8 %
    se = np.sqrt(cap_share * (1 - cap_share) / h.size)
    assert h.max() == 90.0
    assert abs((h == 90.0).mean() - cap_share) < 4 * se
    below = h[h < 90.0]

    def truncated_cdf(x):
        return stats.rayleigh.cdf(x, scale=50.0) / stats.rayleigh.cdf(90.0, scale=50.0)

    assert stats.kstest(below, truncated_cdf).pvalue > 1e-3


def test_unclipped_heights_and_no_fly():
    city = {"alpha": 0.5, "beta": 300.0, "gamma_m": 50.0, "height_cap_m": None, "jitter": False}
    b = generate_buildings(city, 3000.0, 2).buildings
    assert stats.kstest(b[:, 4], stats.rayleigh(scale=50.0).cdf).pvalue > 1e-3
    assert (b[:, 4] > 100).any()
    mask = no_fly_mask(b, 100.0, 10.0, 300, 300)
    xs = (np.arange(300) + 0.5) * 10
    tall = b[b[:, 4] >= 100.0]
    for x0, y0, x1, y1, _h in tall[:20]:
        ix = np.flatnonzero((xs >= x0) & (xs <= x1))
        iy = np.flatnonzero((xs >= y0) & (xs <= y1))
        assert mask[np.ix_(iy, ix)].all()
    assert mask.mean() == pytest.approx((b[:, 4] >= 100).mean() * 0.5, rel=0.25)


def test_seeded_and_jitter_inside_pitch():
    city = {"alpha": 0.3, "beta": 500.0, "gamma_m": 15.0, "height_cap_m": 90.0, "jitter": True}
    a = generate_buildings(city, 1000.0, 11)
    b = generate_buildings(city, 1000.0, 11)
    c = generate_buildings(city, 1000.0, 12)
    np.testing.assert_array_equal(a.buildings, b.buildings)
    assert not np.array_equal(a.buildings, c.buildings)
    p = a.pitch_m
    n = round(1000 / p)
    offset = (1000 - n * p) / 2
    cx = (a.buildings[:, 0] + a.buildings[:, 2]) / 2
    cell = np.floor((cx - offset) / p)
    assert (a.buildings[:, 0] >= offset + cell * p - 1e-9).all()
    assert (a.buildings[:, 2] <= offset + (cell + 1) * p + 1e-9).all()
    assert not np.allclose((cx - offset) / p % 1.0, 0.5)  # really jittered


def test_sites_leave_footprints():
    boxes = np.array([[100.0, 100.0, 140.0, 140.0, 30.0], [150.0, 100.0, 190.0, 140.0, 30.0]])
    sites = place_sites([[120.0, 135.0], [50.0, 50.0], [145.0, 120.0]], 25.0, boxes, 1000.0)
    assert sites[0, :2].tolist() == [120.0, 141.0]  # nearest wall is y = 140, plus 1 m
    assert sites[1, :2].tolist() == [50.0, 50.0]  # already in a street
    assert sites[2, :2].tolist() == [145.0, 120.0]
    assert (sites[:, 2] == 25.0).all()


def test_p1410_closed_form_limits():
    p = p1410_los_probability(np.array([0.0, 50.0, 500.0, 2000.0]), 25.0, 100.0, 0.5, 300.0, 50.0)
    assert p[0] == 1.0 and p[1] == 1.0  # m < 0 below the first crossing
    assert 0 < p[3] < p[2] < 1.0
    # r = 500 m: r sqrt(alpha beta) / 1000 - 1 = 5.12, so m = 5 and six buildings are crossed,
    # at heights h_n = h_tx - (n + 1/2)(h_tx - h_rx) / (m + 1) = 25 + 12.5 (n + 1/2)
    heights = [31.25, 43.75, 56.25, 68.75, 81.25, 93.75]
    want = math.prod(1.0 - math.exp(-(h**2) / (2 * 50.0**2)) for h in heights)
    assert p[2] == pytest.approx(want, rel=1e-12)
    # r = 2000 m: m = floor(23.49) = 23, 24 crossings
    h = [25.0 + (n + 0.5) * 75.0 / 24 for n in range(24)]
    assert p[3] == pytest.approx(math.prod(1.0 - math.exp(-(x**2) / 5000.0) for x in h), rel=1e-12)
