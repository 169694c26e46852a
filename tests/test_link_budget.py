"""The link budget's geometry and the built map's cells against values worked out by hand.

The kernel is checked against closed forms and a NumPy estimator elsewhere, but both take the
mean received powers as given; these tests check what feeds them: which site and sector a link
is, the zenith angle and the azimuth from boresight, the shared shadowing of a site's sectors,
and that map[iy, ix] is the cell at x = (ix + 1/2) c, y = (iy + 1/2) c (a transposed map
would pass every square-grid shape check).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavtl_cli.config.scenario import resolve
from uavtl_cli.maps.builder import build_city_map
from uavtl_cli.radio.antenna import antenna_gain_dbi
from uavtl_cli.radio.link_budget import link_geometry, mean_received_power_dbm, noise_dbm
from uavtl_cli.radio.pathloss import band_path_loss_db


def _by_hand(site, point, boresight_deg):
    """3-D distance, zenith angle (0 up, 90 horizon) and azimuth from boresight in
    [-180, 180), one link at a time."""
    dx, dy, dz = (point[i] - site[i] for i in range(3))
    ground = math.hypot(dx, dy)
    theta = math.degrees(math.atan2(ground, dz))
    phi = math.degrees(math.atan2(dy, dx)) - boresight_deg
    return math.sqrt(ground**2 + dz**2), theta, (phi + 180.0) % 360.0 - 180.0


def test_link_geometry_site_major_sectors_and_angles():
    sites = np.array([[0.0, 0.0, 25.0], [200.0, 100.0, 30.0]])
    points = np.array([[30.0, 40.0, 125.0], [200.0, 300.0, 100.0], [150.0, 100.0, 30.0]])
    azimuths = [30.0, 150.0, 270.0]
    d3d, theta, phi, site_of_link = link_geometry(sites, points, azimuths)
    assert site_of_link.tolist() == [0, 0, 0, 1, 1, 1]  # link k = site k // 3, sector k % 3
    for m, point in enumerate(points):
        for k in range(6):
            d, t, p = _by_hand(sites[k // 3], point, azimuths[k % 3])
            assert d3d[m, k] == pytest.approx(d)
            assert theta[m, k] == pytest.approx(t)
            # the antenna pattern wraps the azimuth, so compare on the circle
            assert (phi[m, k] - p + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)
    # the first point is 50 m out and 100 m up from site 0: a 3-4-5 triangle and a known angle
    assert d3d[0, 0] == pytest.approx(math.sqrt(50**2 + 100**2))
    assert theta[0, 0] == pytest.approx(math.degrees(math.atan(0.5)))
    # level with site 1 and due west of it: the horizon, 180 deg from +x
    assert theta[2, 3] == pytest.approx(90.0) and d3d[2, 3] == pytest.approx(50.0)


def _band(**path_loss):
    cfg = resolve({"name": "t", "bands": {"sub6": {"path_loss": path_loss}}}, "test")
    return cfg["bands"]["sub6"]


def test_mean_power_is_tx_plus_gain_minus_path_loss_and_sectors_share_shadowing():
    sites = np.array([[0.0, 0.0, 25.0], [200.0, 100.0, 30.0]])
    points = np.array([[30.0, 40.0, 100.0], [200.0, 300.0, 100.0], [120.0, 10.0, 100.0]])
    azimuths = [30.0, 150.0, 270.0]
    site_los = np.array([[1, 0, 1], [0, 1, 1]])  # (site, point)
    band = _band(shadowing=False)
    power, los = mean_received_power_dbm(band, sites, points, site_los, azimuths, 100.0)
    assert los.tolist() == [[1, 1, 1, 0, 0, 0], [0, 0, 0, 1, 1, 1], [1, 1, 1, 1, 1, 1]]
    for m, point in enumerate(points):
        for k in range(6):
            d, t, p = _by_hand(sites[k // 3], point, azimuths[k % 3])
            want = (
                band["tx_power_dbm"]
                + antenna_gain_dbi(np.array(t), np.array(p), band)
                - band_path_loss_db(band, np.array(d), np.array(bool(los[m, k])), 100.0)
            )
            assert power[m, k] == pytest.approx(float(want), abs=1e-9)

    # shadowing: one draw per (point, site), so a site's three sectors move together
    shadowed = _band(shadowing=True, shadow_sigma_los_db=4.0, shadow_sigma_nlos_db=6.0)
    noisy, _ = mean_received_power_dbm(
        shadowed, sites, points, site_los, azimuths, 100.0, shadow_rng_seed=3, band_name="sub6"
    )
    shift = (noisy - power).reshape(len(points), 2, 3)
    np.testing.assert_allclose(shift, shift[:, :, :1].repeat(3, axis=2), atol=1e-9)
    assert np.all(np.abs(shift[:, :, 0]) > 0)  # a draw is applied to every (point, site)
    again, _ = mean_received_power_dbm(
        shadowed, sites, points, site_los, azimuths, 100.0, shadow_rng_seed=3, band_name="sub6"
    )
    np.testing.assert_array_equal(noisy, again)


def test_one_rayleigh_link_map_matches_the_closed_form_cell_by_cell():
    """One single-sector site in a city too low to block anything, Rayleigh fading, noise
    only: P_out(iy, ix) = 1 - exp(-gamma N / S(x, y)), S worked out by hand at the cell's
    centre, and the mean SINR is S / N. The site sits off the diagonal, so a transposed map
    fails."""
    cfg = resolve(
        {
            "name": "one-link",
            "area_m": 300.0,
            "cell_size_m": 20.0,
            "city": {"alpha": 0.05, "beta": 10.0, "gamma_m": 2.0},
            "sites": {"positions_m": [[60.0, 220.0]], "sector_azimuths_deg": [-30.0]},
            "bands": {
                "sub6": {
                    "fading": {"los": {"model": "rayleigh"}, "nlos": {"model": "rayleigh"}},
                    "path_loss": {"shadowing": False},
                }
            },
            "map": {"samples": 20000, "adaptive": False},
            "mission": {"goal_m": [250.0, 250.0]},
        },
        "test",
    )
    site = build_city_map(cfg, ["sub6"]).base_stations[0]
    assert site[:2].tolist() == [60.0, 220.0]
    band = cfg["bands"]["sub6"]
    c, h = cfg["cell_size_m"], cfg["altitude_m"]
    ny = nx = int(cfg["area_m"] / c)
    iy, ix = np.mgrid[0:ny, 0:nx]
    x, y = (ix + 0.5) * c, (iy + 0.5) * c
    s_dbm = np.empty((ny, nx))
    for j in range(ny):
        for i in range(nx):
            d, t, p = _by_hand(site, (x[j, i], y[j, i], h), -30.0)
            s_dbm[j, i] = (
                band["tx_power_dbm"]
                + float(antenna_gain_dbi(np.array(t), np.array(p), band))
                - float(band_path_loss_db(band, np.array(d), np.array(True), h))
            )
    # put the noise at the median power so that P_out spans the range across the cells
    noise = float(np.median(s_dbm))
    cfg["bands"]["sub6"]["noise_dbm"] = noise
    city = build_city_map(cfg, ["sub6"])
    assert noise_dbm(cfg["bands"]["sub6"]) == noise
    m = city.bands["sub6"]
    assert m.los.all()  # nothing in the way: the path loss is the LoS one everywhere
    gamma = 10 ** (cfg["map"]["sinr_threshold_db"] / 10)
    want = 1.0 - np.exp(-gamma * 10 ** ((noise - s_dbm) / 10))
    assert np.mean((want > 0.05) & (want < 0.95)) > 0.2  # many cells are informative
    se = np.sqrt(np.maximum(want * (1 - want), 1e-4) / cfg["map"]["samples"])
    assert np.all(np.abs(m.outage_probability - want) < 5 * se + 1e-6)
    # E[SINR] = S / N for a unit-mean exponential power; its relative SE is 1 / sqrt(J)
    np.testing.assert_allclose(m.mean_sinr_db, s_dbm - noise, atol=0.15)
    # the same numbers transposed would not fit: the check above can tell the axes apart
    assert np.max(np.abs(want.T - want)) > 0.3
