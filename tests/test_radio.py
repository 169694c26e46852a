"""Radio model against closed forms: UMa-AV values, element pattern, array gains and lobes."""

from __future__ import annotations

import numpy as np
import pytest

from uavtl_cli.config.schema import defaults
from uavtl_cli.radio.antenna import antenna_gain_dbi, array_factor_db, element_gain_dbi
from uavtl_cli.radio.link_budget import noise_dbm
from uavtl_cli.radio.pathloss import power_law_db, uma_av_db, uma_av_shadow_sigma_los_db

BANDS = defaults()["bands"]
ELEMENT = BANDS["sub6"]["element"]


def test_uma_av_published_values():
    # 2 GHz, h_UT = 100 m, d3D = 505.6 m: LoS 93.50 dB, NLoS 107.48 dB.
    d = np.array([505.6, 505.6])
    pl = uma_av_db(d, 2.0, 100.0, np.array([True, False]))
    assert pl[0] == pytest.approx(93.50, abs=0.01)
    assert pl[1] == pytest.approx(107.48, abs=0.01)


def test_uma_av_slopes():
    d = np.array([100.0, 1000.0])
    los = uma_av_db(d, 2.0, 100.0, np.array([True, True]))
    nlos = uma_av_db(d, 2.0, 100.0, np.array([False, False]))
    assert los[1] - los[0] == pytest.approx(22.0)
    assert nlos[1] - nlos[0] == pytest.approx(46.0 - 7.0 * np.log10(100.0))


def test_power_law_matches_definition():
    d = np.array([10.0, 200.0])
    pl = power_law_db(d, np.array([True, False]), 5e-4, 5e-4, 2.0, 4.0)
    assert 10 ** (-pl[0] / 10) == pytest.approx(5e-4 * 10.0**-2)
    assert 10 ** (-pl[1] / 10) == pytest.approx(5e-4 * 200.0**-4)


def test_shadow_sigma_and_noise():
    assert uma_av_shadow_sigma_los_db(100.0) == pytest.approx(4.64 * np.exp(-0.66))
    assert noise_dbm(BANDS["sub6"]) == pytest.approx(-104.0, abs=1e-9)
    assert noise_dbm(BANDS["mmwave"]) == -90.0


@pytest.mark.parametrize(
    ("theta", "phi", "expected"),
    [
        (90.0, 0.0, 8.0),  # boresight
        (90.0, 32.5, 5.0),  # half the 3 dB beamwidth
        (57.5, 0.0, 5.0),
        (0.0, 0.0, 8.0 - 12.0 * (90.0 / 65.0) ** 2),  # zenith: 23.0 dB down
        (90.0, 180.0, 8.0 - 30.0),  # front-to-back ratio
        (0.0, 180.0, 8.0 - 30.0),  # the total is capped at A_max
        (90.0, -200.0, 8.0 - 30.0),  # wraps to +160: 72.7 dB down, capped at A_max
        (90.0, 340.0, 8.0 - 12.0 * (20.0 / 65.0) ** 2),  # wraps to -20
    ],
)
def test_element_pattern_values(theta, phi, expected):
    assert element_gain_dbi(np.array(theta), np.array(phi), ELEMENT) == pytest.approx(expected)


def _literal_af_db(theta_deg, phi_deg, arr):
    """The array factor of docs/model.md, section 4, written element by element (not separated), as
    an independent reference."""
    th, ph, t = np.radians(theta_deg), np.radians(phi_deg), np.radians(arr["tilt_deg"])
    d = arr["spacing_wavelengths"]
    acc = 0j
    for m in range(arr["n_horizontal"]):
        for n in range(arr["n_vertical"]):
            v = np.exp(2j * np.pi * (n * d * np.cos(th) + m * d * np.sin(th) * np.sin(ph)))
            w = np.exp(2j * np.pi * (n * d * np.sin(t) - m * d * np.cos(t) * np.sin(0.0)))
            acc += w * v / np.sqrt(arr["n_vertical"] * arr["n_horizontal"])
    return 10 * np.log10(abs(acc) ** 2)


@pytest.mark.parametrize("band", ["sub6", "mmwave"])
def test_array_factor_matches_literal_formula(band):
    rng = np.random.default_rng(1)
    arr = BANDS[band]["array"]
    theta = rng.uniform(1, 179, 50)
    phi = rng.uniform(-180, 180, 50)
    got = array_factor_db(theta, phi, arr)
    want = np.array([_literal_af_db(a, b, arr) for a, b in zip(theta, phi, strict=True)])
    np.testing.assert_allclose(got, want, atol=1e-6)


# TR 37.840's element peaks at 8 dBi; N elements in phase add 10 log10 N at boresight:
# 8 + 10 log10 8 = 17.03 dBi (sub6, 8-element ULA), 8 + 10 log10 64 = 26.06 dBi (mmWave, 8 x 8)
@pytest.mark.slow
@pytest.mark.parametrize(
    ("band", "peak"), [("sub6", 8 + 10 * np.log10(8)), ("mmwave", 8 + 10 * np.log10(64))]
)
def test_array_peak_gain(band, peak):
    b = {**BANDS[band], "array": {**BANDS[band]["array"], "tilt_deg": 0.0}}
    theta = np.linspace(0.5, 179.5, 3591)
    phi = np.linspace(-60, 60, 241)
    tt, pp = np.meshgrid(theta, phi)
    gain = antenna_gain_dbi(tt, pp, b)
    assert gain.max() == pytest.approx(peak, abs=0.01)
    assert antenna_gain_dbi(np.array(90.0), np.array(0.0), b) == pytest.approx(peak, abs=0.01)


@pytest.mark.parametrize("band", ["sub6", "mmwave"])
def test_main_lobe_at_tilt(band):
    arr = BANDS[band]["array"]
    theta = np.linspace(0.0, 180.0, 18001)
    af = array_factor_db(theta, np.zeros_like(theta), arr)
    n = arr["n_vertical"] * arr["n_horizontal"]
    # Positive tilt is below the horizon: the main lobe points at zenith angle 90 + tilt.
    assert theta[np.argmax(af)] == pytest.approx(90.0 + arr["tilt_deg"], abs=0.02)
    assert af.max() == pytest.approx(10 * np.log10(n), abs=1e-6)
