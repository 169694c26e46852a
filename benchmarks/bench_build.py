"""Full map builds of every shipped scenario, both bands, compile time reported apart.

    python benchmarks/bench_build.py            # uses (and warms) the Numba cache
    python benchmarks/bench_build.py --cold     # empty Numba cache: measures compilation
    python benchmarks/bench_build.py --envs suburban --probe suburban --samples 100  # a look

Targets (docs/performance.md, 2-core machine): highrise, both bands, J = 5000 in <= 5 s after
compilation; snarm_2km (200 x 200 cells, 21 links, J = 1000) in <= 6 s; peak RSS <= 1 GiB.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cold", action="store_true", help="start from an empty Numba cache")
    ap.add_argument("--envs", default="suburban,urban,dense_urban,highrise,snarm_2km")
    ap.add_argument("--probe", default="highrise", help="the city built twice to time compilation")
    ap.add_argument("--samples", type=int, help="J of every build [default: each scenario's]")
    args = ap.parse_args()
    if args.cold:
        os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="uavtl-numba-")

    from _common import machine, peak_rss_mib, timed

    from uavtl_cli.config.scenario import load_scenario, with_overrides
    from uavtl_cli.maps.builder import build_city_map

    def scenario(env: str) -> dict:
        cfg = load_scenario(env)
        return cfg if args.samples is None else with_overrides(cfg, {"map.samples": args.samples})

    print(f"machine: {machine()}; numba cache: {'empty (cold)' if args.cold else 'warm'}")
    probe = scenario(args.probe)
    _, first = timed(build_city_map, probe)
    _, second = timed(build_city_map, probe)
    print(
        f"{args.probe} first build {first:.2f} s, second {second:.2f} s -> "
        f"compile/cache-load {first - second:.2f} s"
    )
    print(
        f"{'env':<12} {'cells':>6} {'links':>5} {'J':>5} {'sub6 [s]':>9} {'mmwave [s]':>10} "
        f"{'total [s]':>9} {'sub6 fail':>9} {'mmw fail':>8}"
    )
    for env in args.envs.split(","):
        cfg = scenario(env)
        city, total = timed(build_city_map, cfg)
        b = city.bands
        links = len(city.base_stations) * len(cfg["sites"]["sector_azimuths_deg"])
        print(
            f"{env:<12} {city.nx * city.ny:>6} {links:>5} {cfg['map']['samples']:>5} "
            f"{b['sub6'].build_s:>9.2f} {b['mmwave'].build_s:>10.2f} {total:>9.2f} "
            f"{b['sub6'].failure.mean():>9.3f} {b['mmwave'].failure.mean():>8.3f}"
        )
    print(f"peak RSS {peak_rss_mib():.0f} MiB")


if __name__ == "__main__":
    main()
