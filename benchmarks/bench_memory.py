"""Known-space memory C speed: is_known per query and add with LFU eviction per call.

    python benchmarks/bench_memory.py [--theta 20] [--area 1000] [--sizes 200000,9000]
        [--queries 100000]

Random states fill a memory in a 1000 m x 1000 m square: 200,000 (the capacity; with Theta = 20 m
about 80 states per grid cell, the dense worst case) and 9,000 (the paper's prefill size). Each
figure comes with a brute-force NumPy reference (the distance to every stored state, and an
argmin over all counts for the LFU victim) measured in the same process, since the machine is
noisy.
"""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def brute_is_known(pts: np.ndarray, q: np.ndarray, theta2: float) -> bool:
    d = pts - q
    return bool((np.einsum("ij,ij->i", d, d) <= theta2).any())


def brute_victim(serials: np.ndarray, counts: np.ndarray) -> int:
    low = np.flatnonzero(counts == counts.min())
    return int(low[np.argmin(serials[low])])


def per_call_us(fn, args: list) -> float:
    t0 = time.perf_counter()
    for a in args:
        fn(a)
    return (time.perf_counter() - t0) / len(args) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--theta", type=float, default=20.0)
    ap.add_argument("--area", type=float, default=1000.0)
    ap.add_argument("--sizes", default="200000,9000", help="memory sizes, comma-separated")
    ap.add_argument("--queries", type=int, default=100_000, help="is_known calls (adds: half)")
    args = ap.parse_args()

    from _common import machine, peak_rss_mib

    from uavtl_cli.transfer.memory import KnownSpaceMemory

    print(f"machine: {machine()}; Theta {args.theta:g} m, area {args.area:g} m square")
    rng = np.random.default_rng(0)
    theta2 = args.theta**2
    for n in (int(v) for v in args.sizes.split(",")):
        mem = KnownSpaceMemory(capacity=n, theta_m=args.theta)
        fill = rng.uniform(0.0, args.area, (n, 2))
        mem.add(fill[0])  # compile / load cache
        mem.is_known(fill[0])
        t0 = time.perf_counter()
        for p in fill[1:]:
            mem.add(p)
        t_fill = (time.perf_counter() - t0) / (n - 1) * 1e6
        queries = list(rng.uniform(0.0, args.area, (args.queries, 2)))
        q_us = per_call_us(mem.is_known, queries)
        hit = float(np.mean(mem.known_mask(np.array(queries))))
        pts = mem.points()
        k_ref = min(200 if n > 50_000 else 2000, args.queries)
        ref_us = per_call_us(partial(brute_is_known, pts, theta2=theta2), queries[:k_ref])
        batch = np.array(queries)
        t0 = time.perf_counter()
        mem.known_mask(batch)
        mask_us = (time.perf_counter() - t0) / len(batch) * 1e6
        new = list(rng.uniform(0.0, args.area, (max(args.queries // 2, 1), 2)))
        add_us = per_call_us(mem.add, new)  # full: every call evicts
        st = mem.state_dict()
        counts, serials = st["counts"], st["serials"]
        evict_ref_us = per_call_us(partial(brute_victim, serials), [counts] * k_ref)
        assert len(mem) == n
        print(
            f"{n:>7,} states ({n / (args.area / args.theta) ** 2:.1f} per cell), "
            f"hit rate {hit:.2f}:\n"
            f"  is_known      {q_us:7.2f} us/query  (brute-force NumPy {ref_us:8.1f} us, "
            f"ratio {ref_us / q_us:.0f}x); known_mask {mask_us:.2f} us/point\n"
            f"  add+evict     {add_us:7.2f} us/call   (NumPy argmin victim alone "
            f"{evict_ref_us:8.1f} us, ratio {evict_ref_us / add_us:.0f}x); "
            f"add while filling {t_fill:.2f} us"
        )
    print(f"peak RSS {peak_rss_mib():.0f} MiB")


if __name__ == "__main__":
    main()
