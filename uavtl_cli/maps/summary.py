"""Per-band summary figures of a city map (the build-city table, docs and tests use them)."""

from __future__ import annotations

import numpy as np

from uavtl_cli.maps.builder import CityMap


def band_summary(city: CityMap) -> list[dict]:
    """One row per band: failure share, mean SINR over cells, LoS share of (site, cell) pairs,
    share of cells where the sub6 and mmwave failure maps differ, mean samples, build time."""
    differ = None
    if "sub6" in city.bands and "mmwave" in city.bands:
        differ = float((city.bands["sub6"].failure != city.bands["mmwave"].failure).mean())
    rows = []
    for name, bm in city.bands.items():
        sinr = bm.mean_sinr_db[np.isfinite(bm.mean_sinr_db)]
        rows.append(
            {
                "band": name,
                "failure_share": float(bm.failure.mean()),
                "mean_sinr_db": float(sinr.mean()) if sinr.size else float("nan"),
                "los_share": float(bm.los.mean()),
                "failure_differs_share": differ,
                "mean_samples": float(bm.samples_used.mean()),
                "build_s": float(bm.build_s),
            }
        )
    return rows
