"""The Numba kernel and the plain NumPy estimator agree on a real city's cells."""

from __future__ import annotations

import numpy as np

from uavtl_cli.city.buildings import generate_buildings
from uavtl_cli.city.sites import place_sites
from uavtl_cli.config.scenario import load_scenario, with_overrides
from uavtl_cli.maps.builder import cell_centres, compute_outage
from uavtl_cli.maps.reference import outage_numpy
from uavtl_cli.radio.link_budget import mean_received_power_dbm, noise_dbm
from uavtl_cli.radio.los import line_of_sight


def _cells(env: str, band: str, association: str):
    cfg = with_overrides(
        load_scenario(env),
        {
            "area_m": 400.0,
            "map.samples": 4000,
            "map.adaptive": False,
            "map.association": association,
            "sites.positions_m": [[200.0, 200.0], [50.0, 350.0]],
            "mission.goal_m": [300.0, 300.0],
        },
    )
    layout = generate_buildings(cfg["city"], cfg["area_m"], cfg["seed"])
    sites = place_sites(cfg["sites"]["positions_m"], 25.0, layout.buildings, cfg["area_m"])
    pts = cell_centres(cfg)[::7]
    site_los = line_of_sight(sites, pts, layout.buildings, cfg["area_m"])
    bcfg = cfg["bands"][band]
    p_dbm, los = mean_received_power_dbm(bcfg, sites, pts, site_los, [30.0, 150.0, 270.0], 100.0)
    return 10 ** (p_dbm / 10), los, bcfg, cfg["map"], 10 ** (noise_dbm(bcfg) / 10)


def test_kernel_agrees_with_numpy_estimator():
    for env, band, assoc in (
        ("urban", "sub6", "max_sinr"),
        ("highrise", "mmwave", "max_sinr"),
        ("dense_urban", "sub6", "min_outage"),
    ):
        power, los, bcfg, mp, noise = _cells(env, band, assoc)
        p_nb, _, _ = compute_outage(power, los, bcfg, mp, 5, noise)
        p_np, _ = outage_numpy(power, los, bcfg, mp, noise, seed=5)
        # Two independent estimates: their difference has variance 2 p (1 - p) / J.
        p = (p_nb + p_np) / 2
        se = np.sqrt(np.maximum(2 * p * (1 - p) / mp["samples"], 1e-8))
        assert (np.abs(p_nb - p_np) <= 4.5 * se).mean() > 0.995
        assert np.ptp(p_np) > 0.3  # cells span a range of outage levels
