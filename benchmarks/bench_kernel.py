"""The Numba kernel against the plain NumPy estimator on the same cells, in one process.

    python benchmarks/bench_kernel.py [--env highrise] [--cells 400] [--samples 5000]

Reports, per band, the NumPy time, the Numba time with fixed J (the identical estimator) and
with adaptive sampling (the production setting), and the ratios. Target: >= 10x.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="highrise")
    ap.add_argument("--cells", type=int, default=400)
    ap.add_argument("--samples", type=int, default=5000)
    args = ap.parse_args()

    from _common import machine, peak_rss_mib, timed

    from uavtl_cli.city.buildings import generate_buildings
    from uavtl_cli.city.sites import place_sites
    from uavtl_cli.config.scenario import load_scenario, with_overrides
    from uavtl_cli.maps.builder import cell_centres, compute_outage
    from uavtl_cli.maps.reference import outage_numpy
    from uavtl_cli.radio.link_budget import mean_received_power_dbm, noise_dbm
    from uavtl_cli.radio.los import line_of_sight

    cfg = with_overrides(load_scenario(args.env), {"map.samples": args.samples})
    layout = generate_buildings(cfg["city"], cfg["area_m"], cfg["seed"])
    sites = place_sites(
        cfg["sites"]["positions_m"], cfg["sites"]["height_m"], layout.buildings, cfg["area_m"]
    )
    pts = cell_centres(cfg)
    pts = pts[np.linspace(0, len(pts) - 1, args.cells).astype(int)]  # spread over the map
    site_los = line_of_sight(sites, pts, layout.buildings, cfg["area_m"])
    print(f"machine: {machine()}")
    print(
        f"{args.env}: {args.cells} cells spread over the map, {len(sites) * 3} links, "
        f"J = {args.samples}"
    )
    for band in ("sub6", "mmwave"):
        bcfg = cfg["bands"][band]
        p_dbm, los = mean_received_power_dbm(
            bcfg, sites, pts, site_los, cfg["sites"]["sector_azimuths_deg"], cfg["altitude_m"]
        )
        power, noise = 10 ** (p_dbm / 10), 10 ** (noise_dbm(bcfg) / 10)
        fixed = {**cfg["map"], "adaptive": False}
        compute_outage(power[:4], los[:4], bcfg, fixed, 1, noise)  # compile / load cache
        (p_np, _), t_np = timed(outage_numpy, power, los, bcfg, fixed, noise)
        (p_fx, _, _), t_fx = timed(compute_outage, power, los, bcfg, fixed, 1, noise)
        (p_ad, _, used), t_ad = timed(compute_outage, power, los, bcfg, cfg["map"], 1, noise)
        agree = float(((p_np >= 0.9) == (p_ad >= 0.9)).mean())
        print(
            f"  {band:<7} numpy {t_np:7.3f} s | numba fixed-J {t_fx:6.3f} s "
            f"({t_np / t_fx:5.1f}x) | numba adaptive {t_ad:6.3f} s ({t_np / t_ad:5.1f}x, "
            f"mean samples {used.mean():.0f}) | failure agreement {agree:.3f}"
        )
    print(f"peak RSS {peak_rss_mib():.0f} MiB")


if __name__ == "__main__":
    main()
