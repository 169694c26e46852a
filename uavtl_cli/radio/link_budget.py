"""Mean received power of every (cell, link) pair: P_tx + G(theta, phi) - PL(d, LoS) [+ shadowing].

A link is one sector of one site; the three sectors of a site share its LoS state (geometry).
"""

from __future__ import annotations

import numpy as np

from uavtl_cli.city.sites import sector_links
from uavtl_cli.radio.antenna import antenna_gain_dbi
from uavtl_cli.radio.pathloss import band_path_loss_db, uma_av_shadow_sigma_los_db
from uavtl_cli.seeding import rng_for


def noise_dbm(band: dict) -> float:
    """Configured noise power, or thermal -174 dBm/Hz over the bandwidth plus noise figure."""
    if band["noise_dbm"] is not None:
        return float(band["noise_dbm"])
    return -174.0 + 10.0 * np.log10(band["bandwidth_mhz"] * 1e6) + band["noise_figure_db"]


def link_geometry(sites: np.ndarray, points: np.ndarray, azimuths_deg: list[float]):
    """Per (point, link): 3-D distance [m], zenith angle [deg], azimuth from boresight [deg]."""
    site_of_link, boresight = sector_links(len(sites), azimuths_deg)
    s = sites[site_of_link]  # (K, 3)
    dx = points[:, None, 0] - s[None, :, 0]
    dy = points[:, None, 1] - s[None, :, 1]
    dz = points[:, None, 2] - s[None, :, 2]
    ground = np.hypot(dx, dy)
    d3d = np.sqrt(ground**2 + dz**2)
    theta = np.degrees(np.arctan2(ground, dz))  # zenith angle: 0 straight up, 90 horizon
    phi = np.degrees(np.arctan2(dy, dx)) - boresight[None, :]
    return d3d, theta, phi, site_of_link


def mean_received_power_dbm(
    band: dict,
    sites: np.ndarray,
    points: np.ndarray,
    site_los: np.ndarray,
    azimuths_deg: list[float],
    altitude_m: float,
    shadow_rng_seed: int | None = None,
    band_name: str = "",
) -> tuple[np.ndarray, np.ndarray]:
    """(M, K) mean received power [dBm] and (M, K) LoS flags for M points and K links."""
    d3d, theta, phi, site_of_link = link_geometry(sites, points, azimuths_deg)
    los = site_los.T[:, site_of_link]  # (M, K)
    pl = band_path_loss_db(band, d3d, los.astype(bool), altitude_m)
    gain = antenna_gain_dbi(theta, phi, band)
    power = band["tx_power_dbm"] + gain - pl
    if band["path_loss"]["shadowing"] and shadow_rng_seed is not None:
        sigma_los = band["path_loss"]["shadow_sigma_los_db"]
        if sigma_los is None:
            sigma_los = uma_av_shadow_sigma_los_db(altitude_m)
        rng = rng_for(shadow_rng_seed, f"shadowing.{band_name}")
        # One large-scale draw per (point, site): the sectors of a site share the same path.
        draw = rng.standard_normal(site_los.T.shape)[:, site_of_link]
        power = (
            power + np.where(los == 1, sigma_los, band["path_loss"]["shadow_sigma_nlos_db"]) * draw
        )
    return power, los
