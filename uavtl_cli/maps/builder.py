"""Build a city's outage maps: buildings -> sites -> LoS -> link budgets -> Monte Carlo kernel."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from uavtl_cli.city.buildings import generate_buildings, no_fly_mask
from uavtl_cli.city.sites import place_sites
from uavtl_cli.config.scenario import config_hash
from uavtl_cli.radio.link_budget import mean_received_power_dbm, noise_dbm
from uavtl_cli.seeding import stream_id
from uavtl_cli.signals import deferred_sigint

BANDS = ("sub6", "mmwave")
ProgressFn = Callable[[str, int, int], None]


@dataclass
class BandMap:
    """One band's maps, shaped (ny, nx) (``los``: (B, ny, nx)), plus the band's attributes."""

    outage_probability: np.ndarray  # float32
    failure: np.ndarray  # uint8
    mean_sinr_db: np.ndarray  # float32
    los: np.ndarray  # uint8
    samples_used: np.ndarray  # int32
    attrs: dict
    build_s: float = 0.0


@dataclass
class CityMap:
    """A built city: geometry, grid and per-band maps, with the config that made them."""

    cfg: dict
    config_sha256: str
    buildings: np.ndarray  # (N, 5)
    base_stations: np.ndarray  # (B, 3)
    no_fly: np.ndarray  # (ny, nx) uint8
    bands: dict[str, BandMap] = field(default_factory=dict)

    @property
    def nx(self) -> int:
        return self.no_fly.shape[1]

    @property
    def ny(self) -> int:
        return self.no_fly.shape[0]

    @property
    def cell_size_m(self) -> float:
        return float(self.cfg["cell_size_m"])


def grid_shape(cfg: dict) -> tuple[int, int]:
    """(ny, nx): cells of side c covering the area (the last partial cell is dropped)."""
    n = int(np.floor(cfg["area_m"] / cfg["cell_size_m"] + 1e-9))
    return n, n


def cell_centres(cfg: dict) -> np.ndarray:
    """(ny*nx, 3) cell-centre points at the flight altitude, row-major over [iy, ix]."""
    ny, nx = grid_shape(cfg)
    c = cfg["cell_size_m"]
    xs = (np.arange(nx) + 0.5) * c
    ys = (np.arange(ny) + 0.5) * c
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, cfg["altitude_m"])])


def band_attrs(cfg: dict, band_name: str) -> dict:
    """The HDF5 attributes of ``/bands/<band>`` (docs/model.md, section 5)."""
    band, mp = cfg["bands"][band_name], cfg["map"]
    fad = band["fading"]

    def fading_text(f: dict) -> str:
        if f["model"] == "rician":
            return f"rician(K={f['k_db']:g} dB)"
        if f["model"] == "nakagami":
            return f"nakagami(m={f['m']:g})"
        return "rayleigh"

    arr = band["array"]
    return {
        "frequency_hz": band["frequency_ghz"] * 1e9,
        "bandwidth_hz": band["bandwidth_mhz"] * 1e6,
        "tx_power_dbm": band["tx_power_dbm"],
        "noise_dbm": noise_dbm(band) if mp["noise"] else float("-inf"),
        "sinr_threshold_db": mp["sinr_threshold_db"],
        "outage_threshold": mp["outage_threshold"],
        "samples": mp["samples"],
        "path_loss": band["path_loss"]["model"],
        "fading": f"los={fading_text(fad['los'])}; nlos={fading_text(fad['nlos'])}",
        "array": f"{arr['type']} {arr['n_vertical']}x{arr['n_horizontal']}",
        "tilt_deg": arr["tilt_deg"],
        "association": mp["association"],
    }


def _fading_codes(band: dict) -> tuple[np.ndarray, np.ndarray]:
    """Kernel codes indexed by the LoS flag: [NLoS, LoS]."""
    from uavtl_cli.maps.kernel import fading_code

    kinds, params = np.empty(2, dtype=np.int64), np.empty(2)
    for idx, key in ((0, "nlos"), (1, "los")):
        f = band["fading"][key]
        params[idx] = 10.0 ** (f["k_db"] / 10.0) if f["model"] == "rician" else f["m"]
        kinds[idx] = fading_code(f["model"], params[idx])
    return kinds, params


def compute_outage(
    mean_power_mw: np.ndarray,
    los: np.ndarray,
    band: dict,
    mp: dict,
    key: int,
    noise_mw: float,
    chunk: int = 1000,
    on_chunk: Callable[[int, int], None] | None = None,
):
    """Run the kernel over cells in chunks (for progress); chunking never changes the result."""
    from uavtl_cli.maps.kernel import ASSOCIATION_CODES, outage_kernel

    kinds, params = _fading_codes(band)
    n_cells = mean_power_mw.shape[0]
    p_out, sinr_db = np.empty(n_cells), np.empty(n_cells)
    used = np.empty(n_cells, dtype=np.int32)
    for start in range(0, n_cells, chunk):
        stop = min(start + chunk, n_cells)
        with deferred_sigint():
            a, b, c = outage_kernel(
                np.ascontiguousarray(mean_power_mw[start:stop]),
                np.ascontiguousarray(los[start:stop]),
                kinds,
                params,
                float(noise_mw),
                10.0 ** (mp["sinr_threshold_db"] / 10.0),
                int(mp["samples"]),
                np.uint64(key),
                start,
                ASSOCIATION_CODES[mp["association"]],
                bool(mp["adaptive"]),
                int(mp["adaptive_min_samples"]),
                float(mp["outage_threshold"]),
                float(mp["adaptive_margin"]),
                float(mp["adaptive_z"]),
                float(mp["adaptive_se"]),
            )
        p_out[start:stop], sinr_db[start:stop], used[start:stop] = a, b, c
        if on_chunk is not None:
            on_chunk(stop, n_cells)
    return p_out, sinr_db, used


def build_city_map(
    cfg: dict, bands: Sequence[str] = BANDS, progress: ProgressFn | None = None
) -> CityMap:
    """Generate the city and compute the requested bands' maps (the expensive step)."""
    from uavtl_cli.maps.rng import stream_key
    from uavtl_cli.radio.los import line_of_sight

    layout = generate_buildings(cfg["city"], cfg["area_m"], cfg["seed"])
    sites = place_sites(
        cfg["sites"]["positions_m"], cfg["sites"]["height_m"], layout.buildings, cfg["area_m"]
    )
    ny, nx = grid_shape(cfg)
    points = cell_centres(cfg)
    site_los = line_of_sight(sites, points, layout.buildings, cfg["area_m"])
    no_fly = no_fly_mask(layout.buildings, cfg["altitude_m"], cfg["cell_size_m"], nx, ny)
    city = CityMap(cfg, config_hash(cfg), layout.buildings, sites, no_fly)
    mp = cfg["map"]
    for name in bands:
        t0 = time.perf_counter()
        band = cfg["bands"][name]
        power_dbm, los = mean_received_power_dbm(
            band,
            sites,
            points,
            site_los,
            cfg["sites"]["sector_azimuths_deg"],
            cfg["altitude_m"],
            shadow_rng_seed=cfg["seed"],
            band_name=name,
        )
        noise_mw = 10.0 ** (noise_dbm(band) / 10.0) if mp["noise"] else 0.0
        key = int(stream_key(cfg["seed"], stream_id(f"map.{name}")))
        tick = None if progress is None else functools.partial(progress, name)
        p_out, sinr_db, used = compute_outage(
            10.0 ** (power_dbm / 10.0), los, band, mp, key, noise_mw, on_chunk=tick
        )
        shape = (ny, nx)
        p_out = p_out.reshape(shape).astype(np.float32)
        city.bands[name] = BandMap(
            outage_probability=p_out,
            failure=(p_out >= np.float32(mp["outage_threshold"])).astype(np.uint8),
            mean_sinr_db=sinr_db.reshape(shape).astype(np.float32),
            los=site_los.reshape(len(sites), ny, nx).astype(np.uint8),
            samples_used=used.reshape(shape),
            attrs=band_attrs(cfg, name),
            build_s=time.perf_counter() - t0,
        )
    return city
