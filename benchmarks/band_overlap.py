"""How much the sub6 and mmWave failure maps of a city agree, cell by cell and in blocks.

Why: a sub6 teacher's routes avoid the sub6 failure cells, so what they are worth at mmWave
depends on how the two maps overlap. The validity checks (docs/model.md, section 8) ask only that
the bands differ in >= 15 % of the cells; this says whether they differ as two independent maps
would (phi near 0), agree (phi > 0) or are opposed (phi < 0, where avoiding one band's outages leads
into the other's). Blocks of k x k cells (failure shares, Pearson correlation) show agreement at the
scale of a route's detour rather than of one cell.

    python benchmarks/band_overlap.py --workdir WORKDIR [--env urban dense_urban highrise]
        [--blocks 5 10]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import one_line_errors  # noqa: E402


def block_shares(failure: np.ndarray, k: int) -> np.ndarray:
    """Failure share of each whole k x k block of cells (a ragged edge is left out)."""
    rows, cols = failure.shape[0] // k * k, failure.shape[1] // k * k
    cut = failure[:rows, :cols].astype(float)
    return cut.reshape(rows // k, k, cols // k, k).mean(axis=(1, 3))


def overlap(a: np.ndarray, b: np.ndarray, blocks: list[int]) -> dict:
    """Shares, joint share, the share an independent pair would have, phi, Jaccard, and the
    block correlations of two boolean failure maps of one grid."""
    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    if a.shape != b.shape:
        raise ValueError(f"maps of different grids: {a.shape} and {b.shape}")
    union = int((a | b).sum())
    return {
        "share_a": float(a.mean()),
        "share_b": float(b.mean()),
        "both": float((a & b).mean()),
        "independent": float(a.mean() * b.mean()),
        "differ": float((a != b).mean()),
        "phi": float(np.corrcoef(a.ravel(), b.ravel())[0, 1]),
        "jaccard": (a & b).sum() / union if union else float("nan"),
        "blocks": {
            k: float(np.corrcoef(block_shares(a, k).ravel(), block_shares(b, k).ravel())[0, 1])
            for k in blocks
        },
    }


def main() -> None:
    from uavtl_cli.cli.city_commands import load_city

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", type=Path, default=Path("uavtl-work"))
    ap.add_argument("--env", nargs="+", default=["urban", "dense_urban", "highrise"])
    ap.add_argument("--blocks", nargs="+", type=int, default=[5, 10])
    args = ap.parse_args()
    heads = " | ".join(f"corr, {k} x {k} blocks" for k in args.blocks)
    print(
        "env | failure share sub6 / mmwave | both (independent) | differ | phi | Jaccard | " + heads
    )
    for env in args.env:
        with one_line_errors():
            city = load_city(env, None, None, None, None, args.workdir)
        o = overlap(city.bands["sub6"].failure, city.bands["mmwave"].failure, args.blocks)
        corr = " | ".join(f"{o['blocks'][k]:+.3f}" for k in args.blocks)
        print(
            f"{env} | {o['share_a']:.3f} / {o['share_b']:.3f} | {o['both']:.3f} "
            f"({o['independent']:.3f}) | {o['differ']:.3f} | {o['phi']:+.3f} | "
            f"{o['jaccard']:.3f} | {corr}"
        )


if __name__ == "__main__":
    main()
