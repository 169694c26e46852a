"""BS antenna gain: 3GPP TR 38.901 element pattern plus the array factor (docs/model.md, section 4).

Angles in degrees: ``theta`` is the zenith angle (90 = horizon, < 90 looks up), ``phi`` the
azimuth from the sector boresight. The array factor follows Rebato et al. 2018 / TR 37.840 with
rho = 1: AF = 10 log10 |w^T v|^2, which separates into a vertical and a horizontal factor.
"""

from __future__ import annotations

import numpy as np


def wrap_deg(angle: np.ndarray) -> np.ndarray:
    """Wrap to [-180, 180)."""
    return (np.asarray(angle, dtype=float) + 180.0) % 360.0 - 180.0


def element_gain_dbi(theta_deg: np.ndarray, phi_deg: np.ndarray, element: dict) -> np.ndarray:
    """A_E = G_max - min(-(A_V + A_H), A_max), A_V = -min(12((theta-90)/bw)^2, SLA_V),
    A_H = -min(12(phi/bw)^2, A_max)."""
    bw = element["beamwidth_deg"]
    a_v = -np.minimum(12.0 * ((np.asarray(theta_deg) - 90.0) / bw) ** 2, element["side_lobe_db"])
    a_h = -np.minimum(12.0 * (wrap_deg(phi_deg) / bw) ** 2, element["front_back_db"])
    return element["g_max_dbi"] - np.minimum(-(a_v + a_h), element["front_back_db"])


def _linear_array_power(psi: np.ndarray, n: int) -> np.ndarray:
    """|sum_{k=0}^{n-1} exp(j 2 pi k psi)|^2, psi in wavelengths of phase per element."""
    acc = np.zeros(np.shape(psi), dtype=complex)
    for k in range(n):
        acc += np.exp(2j * np.pi * k * psi)
    return np.abs(acc) ** 2


def array_factor_db(theta_deg: np.ndarray, phi_deg: np.ndarray, array: dict) -> np.ndarray:
    """AF for an N_V x N_H planar array (a ULA has N_H = 1), electrical tilt ``t`` (positive
    below the horizon), horizontal steering phi_s = 0.

    v_{m,n} = exp(j 2 pi [(n-1) d_V cos(theta) + (m-1) d_H sin(theta) sin(phi)])
    w_{m,n} = exp(j 2 pi [(n-1) d_V sin(t) - (m-1) d_H cos(t) sin(phi_s)]) / sqrt(N_V N_H)
    """
    th = np.radians(np.asarray(theta_deg, dtype=float))
    ph = np.radians(wrap_deg(phi_deg))
    t = np.radians(array["tilt_deg"])
    d = array["spacing_wavelengths"]
    n_v, n_h = array["n_vertical"], array["n_horizontal"]
    vertical = _linear_array_power(d * (np.cos(th) + np.sin(t)), n_v)
    horizontal = _linear_array_power(d * np.sin(th) * np.sin(ph), n_h)  # phi_s = 0
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(vertical * horizontal / (n_v * n_h))


def antenna_gain_dbi(theta_deg: np.ndarray, phi_deg: np.ndarray, band: dict) -> np.ndarray:
    """A_A = A_E + AF [dBi]. Array nulls give -inf dB (zero linear gain), which is exact."""
    return element_gain_dbi(theta_deg, phi_deg, band["element"]) + array_factor_db(
        theta_deg, phi_deg, band["array"]
    )
