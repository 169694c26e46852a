"""Numba Monte Carlo kernel for per-cell outage probability (docs/model.md, section 5).

For each cell and each of J fading samples, every link k (site, sector) gets an independent unit-
mean fading power h_k, so its received power is S_k = P_k h_k with P_k the mean received power.
With ``max_sinr`` association the UAV is served by the strongest instantaneous link:
SINR = max_k S_k / (N + sum_k S_k - max_k S_k); with ``min_outage`` each link's own outage
frequency is counted and the cell keeps the lowest one (Zeng et al.'s public code).

Adaptive sampling (docs/model.md, section 5): after every ``min_samples`` samples, a cell stops when
its estimate lies further than ``margin + z * SE`` from the failure threshold, or when its standard
error has reached ``se_target`` (docs/model.md, section 5: SE <= 0.005 within 0.05 of the
threshold); other cells draw all J samples.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from uavtl_cli.maps.rng import next_uniform, seed_state

RAYLEIGH, RICIAN, NAKAGAMI, NAKAGAMI_INT = 0, 1, 2, 3
MAX_SINR, MIN_OUTAGE = 0, 1
FADING_CODES = {"rayleigh": RAYLEIGH, "rician": RICIAN, "nakagami": NAKAGAMI}
MAX_INTEGER_M = 16  # integer Nakagami m up to this uses the product-of-uniforms fast path
ASSOCIATION_CODES = {"max_sinr": MAX_SINR, "min_outage": MIN_OUTAGE}
_TWO_PI = 2.0 * math.pi


@nb.njit(cache=True, inline="always")
def _std_normal(s):
    # Box-Muller, one output per call (simple and exact; the draw is rare: non-integer m only).
    u1 = next_uniform(s)
    u2 = next_uniform(s)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(_TWO_PI * u2)


def fading_code(model: str, param: float) -> int:
    """Kernel code of a fading model; integer Nakagami m gets its own fast path."""
    if model == "nakagami" and float(param).is_integer() and param <= MAX_INTEGER_M:
        return NAKAGAMI_INT
    return FADING_CODES[model]


@nb.njit(cache=True)
def _gamma_unit_mean(s, m):
    """Gamma(m, 1/m) by Marsaglia and Tsang (2000), any m > 0."""
    shape = m if m >= 1.0 else m + 1.0
    d = shape - 1.0 / 3.0
    c = 1.0 / math.sqrt(9.0 * d)
    while True:
        x = _std_normal(s)
        v = 1.0 + c * x
        if v <= 0.0:
            continue
        v = v * v * v
        u = next_uniform(s)
        if math.log(u) < 0.5 * x * x + d - d * v + d * math.log(v):
            g = d * v
            if m < 1.0:
                g *= next_uniform(s) ** (1.0 / m)
            return g / m


@nb.njit(cache=True, inline="always")
def fading_power(s, kind, param):
    """One unit-mean fading power draw.

    Rician: |sqrt(K/(K+1)) + z/sqrt(K+1)|^2 with z ~ CN(0, 1). Marsaglia's polar method gives
    z = (u + jv) sqrt(-ln(r2)/r2) for (u, v) uniform in the unit disc (r2 = u^2 + v^2), so
    |z|^2 = E = -ln(r2) ~ Exp(1) and cos(phase) = u / sqrt(r2): no trigonometric call.
    """
    if kind == RAYLEIGH:
        return -math.log(next_uniform(s))
    if kind == RICIAN:
        while True:
            u = 2.0 * next_uniform(s) - 1.0
            v = 2.0 * next_uniform(s) - 1.0
            r2 = u * u + v * v
            if 0.0 < r2 < 1.0:
                break
        e = -math.log(r2)
        # 2 sqrt(K E) cos(phase) = 2 u sqrt(K E / r2)
        return (param + e + 2.0 * u * math.sqrt(param * e / r2)) / (param + 1.0)
    if kind == NAKAGAMI_INT:  # a sum of m Exp(1) is Gamma(m, 1): one log of a product
        prod = next_uniform(s)
        for _ in range(int(param) - 1):
            prod *= next_uniform(s)
        return -math.log(prod) / param
    return _gamma_unit_mean(s, param)


@nb.njit(cache=True)
def fading_samples(key, index, kind, param, n):
    """``n`` draws of one fading model from one stream (tests check their distribution)."""
    s = np.empty(4, dtype=np.uint64)
    seed_state(s, np.uint64(key), index)
    out = np.empty(n)
    for i in range(n):
        out[i] = fading_power(s, kind, param)
    return out


@nb.njit(cache=True, inline="always")
def _should_stop(count, n, threshold, margin, z, se_target):
    p_hat = count / n
    p_tilde = (count + 2.0) / (n + 4.0)  # Agresti-Coull: no zero SE at p_hat = 0 or 1
    se = math.sqrt(p_tilde * (1.0 - p_tilde) / n)
    # Far from the threshold band, or as precise as docs/model.md, section 5, asks inside it.
    return abs(p_hat - threshold) > margin + z * se or se <= se_target


@nb.njit(cache=True, parallel=True)
def outage_kernel(
    mean_power,
    los,
    kinds,
    params,
    noise,
    sinr_threshold,
    n_samples,
    key,
    cell_offset,
    association,
    adaptive,
    min_samples,
    outage_threshold,
    margin,
    z,
    se_target,
):
    """Per-cell outage probability, dB of the mean serving SINR, and samples used.

    mean_power: (C, K) float64 mean received power per link [mW]; los: (C, K) uint8 selects the
    fading model kinds[los], params[los]; cell c draws from stream ``cell_offset + c`` of ``key``.
    """
    n_cells, n_links = mean_power.shape
    p_out = np.empty(n_cells)
    mean_sinr_db = np.empty(n_cells)
    used = np.empty(n_cells, dtype=np.int32)
    for c in nb.prange(n_cells):
        s = np.empty(4, dtype=np.uint64)
        seed_state(s, key, cell_offset + c)
        kind = np.empty(n_links, dtype=np.int64)
        param = np.empty(n_links)
        for k in range(n_links):
            kind[k] = kinds[los[c, k]]
            param[k] = params[los[c, k]]
        power = np.empty(n_links)
        link_out = np.zeros(n_links)
        link_sinr = np.zeros(n_links)
        out_count = 0.0
        sinr_sum = 0.0
        next_check = min_samples if adaptive else n_samples
        n = 0
        while n < n_samples:
            n += 1
            total = 0.0
            best = 0.0
            for k in range(n_links):
                sk = mean_power[c, k] * fading_power(s, kind[k], param[k])
                power[k] = sk
                total += sk
                if sk > best:
                    best = sk
            if association == MAX_SINR:
                denom = noise + (total - best)
                sinr = best / denom if denom > 0.0 else math.inf
                sinr_sum += sinr
                if sinr < sinr_threshold:
                    out_count += 1.0
            else:
                for k in range(n_links):
                    denom = noise + (total - power[k])
                    sinr = power[k] / denom if denom > 0.0 else math.inf
                    link_sinr[k] += sinr
                    if sinr < sinr_threshold:
                        link_out[k] += 1.0
            if n == next_check and n < n_samples:
                next_check = min(next_check + min_samples, n_samples)
                if association == MIN_OUTAGE:
                    out_count = link_out.min()
                if _should_stop(out_count, n, outage_threshold, margin, z, se_target):
                    break
        if association == MIN_OUTAGE:
            best_k = 0
            for k in range(1, n_links):
                if link_out[k] < link_out[best_k]:
                    best_k = k
            out_count = link_out[best_k]
            sinr_sum = link_sinr[best_k]
        p_out[c] = out_count / n
        mean_sinr_db[c] = 10.0 * math.log10(sinr_sum / n) if sinr_sum > 0.0 else -math.inf
        used[c] = n
    return p_out, mean_sinr_db, used
