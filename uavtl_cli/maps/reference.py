"""A plain vectorised NumPy implementation of the fixed-J outage estimator.

It is the yardstick for the Numba kernel: the same estimator (J samples per cell, the same
fading models and association rules) written the obvious way, used by tests (statistical
agreement) and by benchmarks/bench_kernel.py (speed ratio). Its random numbers differ from
the kernel's, so results agree within sampling error, not bit for bit.
"""

from __future__ import annotations

import numpy as np


def _fading(rng: np.random.Generator, kind: str, k_lin: float, m: float, shape) -> np.ndarray:
    if kind == "rayleigh":
        return rng.standard_exponential(shape)
    if kind == "rician":
        e = rng.standard_exponential(shape)
        c = np.cos(2 * np.pi * rng.random(shape))
        return (k_lin + e + 2 * np.sqrt(k_lin * e) * c) / (k_lin + 1)
    return rng.gamma(m, 1.0 / m, shape)


def outage_numpy(
    mean_power: np.ndarray,
    los: np.ndarray,
    band: dict,
    mp: dict,
    noise: float,
    seed: int = 0,
    max_block_bytes: int = 256 * 2**20,
) -> tuple[np.ndarray, np.ndarray]:
    """P_out and dB of the mean serving SINR per cell, fixed J samples (no adaptivity)."""
    rng = np.random.default_rng(seed)
    n_cells, n_links = mean_power.shape
    n = int(mp["samples"])
    g = 10 ** (mp["sinr_threshold_db"] / 10)
    block = max(1, max_block_bytes // (8 * n * n_links * 4))
    p_out = np.empty(n_cells)
    sinr_db = np.empty(n_cells)
    fl, fn = band["fading"]["los"], band["fading"]["nlos"]
    for a in range(0, n_cells, block):
        b = min(a + block, n_cells)
        shape = (b - a, n, n_links)
        h_los = _fading(rng, fl["model"], 10 ** (fl["k_db"] / 10), fl["m"], shape)
        h_nlos = _fading(rng, fn["model"], 10 ** (fn["k_db"] / 10), fn["m"], shape)
        h = np.where(los[a:b, None, :] == 1, h_los, h_nlos)
        s = mean_power[a:b, None, :] * h
        total = s.sum(axis=2)
        if mp["association"] == "max_sinr":
            best = s.max(axis=2)
            with np.errstate(divide="ignore"):
                sinr = best / (noise + total - best)
            p_out[a:b] = (sinr < g).mean(axis=1)
            sinr_db[a:b] = 10 * np.log10(sinr.mean(axis=1))
        else:
            with np.errstate(divide="ignore"):
                sinr = s / (noise + total[:, :, None] - s)
            link_out = (sinr < g).mean(axis=1)  # (cells, links)
            k = link_out.argmin(axis=1)
            rows = np.arange(b - a)
            p_out[a:b] = link_out[rows, k]
            sinr_db[a:b] = 10 * np.log10(sinr.mean(axis=1)[rows, k])
    return p_out, sinr_db
