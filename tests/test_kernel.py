"""The Monte Carlo kernel against closed forms (within 4 standard errors), its random streams,
adaptive sampling, and bit-identical results for any thread count or chunking."""

from __future__ import annotations

import os
import subprocess
import sys

import numba
import numpy as np
import pytest
from scipy import stats

from uavtl_cli.config.schema import defaults
from uavtl_cli.maps.builder import compute_outage
from uavtl_cli.maps.kernel import NAKAGAMI, NAKAGAMI_INT, RAYLEIGH, RICIAN, fading_samples
from uavtl_cli.maps.rng import uniforms

J = 40_000
NOISE = 1.0


def _band(los: dict, nlos: dict) -> dict:
    band = defaults()["bands"]["sub6"]
    band["fading"] = {
        "los": {"k_db": 0.0, "m": 1.0, **los},
        "nlos": {"k_db": 0.0, "m": 1.0, **nlos},
    }
    return band


def _map(samples=J, adaptive=False, association="max_sinr", threshold_db=0.0) -> dict:
    mp = defaults()["map"]
    mp.update(
        samples=samples, adaptive=adaptive, association=association, sinr_threshold_db=threshold_db
    )
    return mp


def _run(mean_power, los, band, mp, noise=NOISE, key=1234):
    mean_power = np.atleast_2d(np.asarray(mean_power, dtype=float))
    los = np.broadcast_to(np.asarray(los, dtype=np.uint8), mean_power.shape).copy()
    return compute_outage(mean_power, los, band, mp, key, noise)


def _assert_within_4se(p_mc, p_exact, n):
    se = np.sqrt(np.maximum(p_exact * (1 - p_exact), 1e-12) / n)
    assert np.all(np.abs(p_mc - p_exact) <= 4 * se), (p_mc, p_exact, 4 * se)


# Mean SNRs chosen so the outage probabilities spread over (0, 1).
SNRS = np.array([0.5, 1.0, 2.0, 5.0, 20.0])


def test_rayleigh_single_link():
    band = _band({"model": "rayleigh"}, {"model": "rayleigh"})
    p, _, used = _run(SNRS[:, None], 0, band, _map())
    _assert_within_4se(p, 1 - np.exp(-NOISE / SNRS), J)
    assert (used == J).all()


@pytest.mark.parametrize("m", [3.0, 2.5, 0.7])
def test_nakagami_single_link(m):
    band = _band({"model": "nakagami", "m": m}, {"model": "rayleigh"})
    p, _, _ = _run(SNRS[:, None], 1, band, _map())
    _assert_within_4se(p, stats.gamma.cdf(NOISE / SNRS, a=m, scale=1.0 / m), J)


@pytest.mark.parametrize("k_db", [15.0, 3.0])
def test_rician_single_link(k_db):
    k = 10 ** (k_db / 10)
    band = _band({"model": "rician", "k_db": k_db}, {"model": "rayleigh"})
    snrs = np.array([0.8, 1.0, 1.2, 1.5, 3.0])  # K = 15 dB is steep: stay near the knee
    p, _, _ = _run(snrs[:, None], 1, band, _map())
    # 2 (K + 1) h^2 is noncentral chi-square with 2 degrees of freedom and noncentrality 2 K.
    exact = stats.ncx2.cdf(2 * (k + 1) * NOISE / snrs, df=2, nc=2 * k)
    _assert_within_4se(p, exact, J)


def _rayleigh_interference_success(s: np.ndarray, noise: float, g: float) -> np.ndarray:
    """P(SINR_k >= g) for each link k of an all-Rayleigh cell (exact product formula)."""
    out = np.empty_like(s)
    for k in range(s.size):
        others = np.delete(s, k)
        out[k] = np.exp(-g * noise / s[k]) * np.prod(1.0 / (1.0 + g * others / s[k]))
    return out


@pytest.mark.parametrize("threshold_db", [0.0, 3.0])
def test_rayleigh_with_interference_product_formula(threshold_db):
    g = 10 ** (threshold_db / 10)
    band = _band({"model": "rayleigh"}, {"model": "rayleigh"})
    cells = np.array([[30.0, 2.0, 1.0], [8.0, 6.0, 0.5], [50.0, 0.1, 0.1], [3.0, 3.0, 3.0]])
    p, _, _ = _run(cells, 0, band, _map(threshold_db=threshold_db))
    # For g >= 1 at most one link can clear the threshold, so the success events are disjoint.
    exact = np.array([1 - _rayleigh_interference_success(c, NOISE, g).sum() for c in cells])
    _assert_within_4se(p, exact, J)


def test_min_outage_association_product_formula():
    band = _band({"model": "rayleigh"}, {"model": "rayleigh"})
    cells = np.array([[30.0, 2.0, 1.0], [8.0, 6.0, 0.5], [4.0, 5.0, 0.1]])
    p, _, _ = _run(cells, 0, band, _map(association="min_outage"))
    exact = np.array([1 - _rayleigh_interference_success(c, NOISE, 1.0).max() for c in cells])
    _assert_within_4se(p, exact, J)


def test_sir_without_noise():
    band = _band({"model": "rayleigh"}, {"model": "rayleigh"})
    cells = np.array([[2.0, 1.0], [1.0, 1.0]])
    p, _, _ = _run(cells, 0, band, _map(), noise=0.0)
    exact = np.array([1 - _rayleigh_interference_success(c, 0.0, 1.0).sum() for c in cells])
    _assert_within_4se(p, exact, J)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("kind", "param", "dist"),
    [
        (RAYLEIGH, 0.0, stats.expon()),
        (NAKAGAMI_INT, 3.0, stats.gamma(a=3.0, scale=1 / 3.0)),
        (NAKAGAMI, 3.0, stats.gamma(a=3.0, scale=1 / 3.0)),  # the general sampler, integer m
        (NAKAGAMI_INT, 1.0, stats.expon()),
        (NAKAGAMI, 1.7, stats.gamma(a=1.7, scale=1 / 1.7)),
        (RICIAN, 10**1.5, None),
    ],
)
def test_fading_draws_distribution(kind, param, dist):
    x = fading_samples(np.uint64(99), 5, kind, param, 50_000)
    assert x.mean() == pytest.approx(1.0, abs=0.02)  # unit mean power
    if dist is None:  # Rician: scale the noncentral chi-square
        k = param
        cdf = lambda v: stats.ncx2.cdf(2 * (k + 1) * v, df=2, nc=2 * k)  # noqa: E731
    else:
        cdf = dist.cdf
    assert stats.kstest(x, cdf).pvalue > 1e-3


def test_uniform_streams_are_independent_and_open():
    a = uniforms(np.uint64(7), 0, 100_000)
    b = uniforms(np.uint64(7), 1, 100_000)
    assert a.min() > 0.0 and a.max() < 1.0
    assert stats.kstest(a, "uniform").pvalue > 1e-3
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.02
    np.testing.assert_array_equal(a, uniforms(np.uint64(7), 0, 100_000))


def test_adaptive_sampling_keeps_full_samples_near_threshold():
    band = _band({"model": "rayleigh"}, {"model": "rayleigh"})
    snrs = np.array([100.0, 10.0, 1 / -np.log(1 - 0.9), 0.05])  # P_out ~ 0.01, 0.1, 0.9, 1.0
    exact = 1 - np.exp(-NOISE / snrs)
    p, _, used = _run(snrs[:, None], 0, band, _map(samples=5000, adaptive=True))
    # at the threshold: sampled until the standard error is 0.005 (docs/model.md, section 5)
    se = np.sqrt(p[2] * (1 - p[2]) / used[2])
    assert se <= 0.0051 and used[2] >= 3000
    assert used[0] < 1000 and used[1] < 1000 and used[3] < 1000  # far away: stopped early
    _assert_within_4se(p, exact, used)
    assert ((p >= 0.9) == (exact >= 0.9)).all()


def _random_cells(n=600, k=6, seed=0):
    rng = np.random.default_rng(seed)
    power = 10 ** rng.uniform(-1.5, 1.5, (n, k))
    los = rng.integers(0, 2, (n, k)).astype(np.uint8)
    return power, los


def test_bit_identical_across_threads_and_chunks():
    power, los = _random_cells()
    band = defaults()["bands"]["sub6"]
    mp = _map(samples=3000, adaptive=True)
    numba.set_num_threads(1)
    try:
        one = compute_outage(power, los, band, mp, 77, NOISE)
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    many = compute_outage(power, los, band, mp, 77, NOISE)
    chunked = compute_outage(power, los, band, mp, 77, NOISE, chunk=37)
    for a, b, c in zip(one, many, chunked, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    other_key = compute_outage(power, los, band, mp, 78, NOISE)
    assert not np.array_equal(one[0], other_key[0])


_CHILD = """
import hashlib, numpy as np
from uavtl_cli.config.scenario import load_scenario, with_overrides
from uavtl_cli.maps.builder import build_city_map
cfg = with_overrides(load_scenario("dense_urban"), {"area_m": 300.0, "map.samples": 500,
                     "sites.positions_m": [[150.0, 150.0], [60.0, 250.0]],
                     "mission.goal_m": [200.0, 200.0]})
city = build_city_map(cfg)
h = hashlib.sha256()
for b in city.bands.values():
    h.update(b.outage_probability.tobytes()); h.update(b.mean_sinr_db.tobytes())
print(h.hexdigest())
"""


@pytest.mark.slow
def test_build_identical_for_numba_num_threads_1_and_2():
    digests = []
    for threads in ("1", "2"):
        env = {**os.environ, "NUMBA_NUM_THREADS": threads}
        out = subprocess.run(
            [sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True
        )
        digests.append(out.stdout.strip())
    assert digests[0] == digests[1] and len(digests[0]) == 64
