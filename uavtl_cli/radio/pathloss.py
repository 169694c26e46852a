"""Path-loss models (docs/model.md, section 4), in dB of loss (positive numbers)."""

from __future__ import annotations

import numpy as np


def uma_av_db(d3d_m: np.ndarray, fc_ghz: float, h_ut_m: float, los: np.ndarray) -> np.ndarray:
    """3GPP TR 36.777 Table B-2 UMa-AV path loss for 22.5 m < h_UT <= 300 m.

    LoS:  28 + 22 log10(d3D) + 20 log10(fc)
    NLoS: -17.5 + (46 - 7 log10(h_UT)) log10(d3D) + 20 log10(40 pi fc / 3)
    """
    d = np.maximum(np.asarray(d3d_m, dtype=float), 1.0)
    pl_los = 28.0 + 22.0 * np.log10(d) + 20.0 * np.log10(fc_ghz)
    pl_nlos = (
        -17.5
        + (46.0 - 7.0 * np.log10(h_ut_m)) * np.log10(d)
        + 20.0 * np.log10(40.0 * np.pi * fc_ghz / 3.0)
    )
    return np.where(los, pl_los, pl_nlos)


def power_law_db(
    d3d_m: np.ndarray,
    los: np.ndarray,
    x_los: float,
    x_nlos: float,
    alpha_los: float,
    alpha_nlos: float,
) -> np.ndarray:
    """L(d) = X d^-alpha as a loss in dB: -10 log10(X) + 10 alpha log10(d)."""
    d = np.maximum(np.asarray(d3d_m, dtype=float), 1.0)
    pl_los = -10.0 * np.log10(x_los) + 10.0 * alpha_los * np.log10(d)
    pl_nlos = -10.0 * np.log10(x_nlos) + 10.0 * alpha_nlos * np.log10(d)
    return np.where(los, pl_los, pl_nlos)


def uma_av_shadow_sigma_los_db(h_ut_m: float) -> float:
    """TR 36.777 UMa-AV LoS shadow-fading sigma: 4.64 exp(-0.0066 h_UT) dB."""
    return 4.64 * float(np.exp(-0.0066 * h_ut_m))


def band_path_loss_db(band: dict, d3d_m: np.ndarray, los: np.ndarray, h_ut_m: float) -> np.ndarray:
    """The band's configured path-loss model (without shadowing)."""
    pl = band["path_loss"]
    if pl["model"] == "uma_av":
        return uma_av_db(d3d_m, band["frequency_ghz"], h_ut_m, los)
    return power_law_db(d3d_m, los, pl["x_los"], pl["x_nlos"], pl["alpha_los"], pl["alpha_nlos"])
