"""Time to threshold from the training episodes, at one-episode resolution, for transfer pairs.

The transfer target's time point (docs/results.md) reads the periodic greedy evaluations, every
``eval_every`` (100) episodes, so a run that crosses the level between two evaluations is
counted at the later one, and a pair whose scratch learner crosses at episode 100 can meet the
fivefold bar only at episode 0. This asks whether the verdicts depend on that grid: it reads
each run's ``metrics/episodes.csv`` (the success of every training episode, exploration and
teacher advice included), smooths it with a trailing mean over ``--window`` episodes, takes
the level as ``--threshold`` x the scratch learner's mean training success over its last
``--tail`` episodes (the same curve's asymptote: training success sits below the greedy
evaluation's), and prints the first episode whose trailing mean reaches it, for both learners,
and their ratio. Nothing is rolled out; it reads the run folders only.

    python benchmarks/training_curve_threshold.py --workdir WORKDIR TL:SCRATCH [TL:SCRATCH ...]
        [--window 50 100] [--threshold 0.9] [--tail 500]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from uavtl_cli.evaluation.transfer_metrics import time_to_threshold

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import episode_log, one_line_errors  # noqa: E402


def training_success(workdir: Path, name: str) -> np.ndarray:
    """The success (0/1) of each training episode of run ``name``, in episode order."""
    return episode_log(workdir, name)["success"]


def trailing_mean(y: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """(episodes, means): the mean of episodes e - window + 1 .. e for each full window's e."""
    means = np.convolve(y, np.ones(window) / window, mode="valid")
    return np.arange(window - 1, window - 1 + len(means)), means


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pairs", nargs="+", help="TL:SCRATCH run names")
    ap.add_argument("--workdir", type=Path, default=Path("uavtl-work"))
    ap.add_argument("--window", type=int, nargs="+", default=[50, 100])
    ap.add_argument("--threshold", type=float, default=0.9)
    ap.add_argument("--tail", type=int, default=500)
    args = ap.parse_args()
    if any(w < 1 for w in args.window) or args.tail < 1 or not 0 < args.threshold <= 1:
        ap.error("--window and --tail must be >= 1 and --threshold in (0, 1]")
    curves = []
    for pair in args.pairs:
        tl_name, sep, sc_name = pair.partition(":")
        if not sep or not tl_name or not sc_name:
            ap.error(f"{pair!r}: write a pair as TL:SCRATCH")
        with one_line_errors():
            tl = training_success(args.workdir, tl_name)
            sc = training_success(args.workdir, sc_name)
        if min(len(tl), len(sc)) < max(*args.window, args.tail):
            ap.error(f"{pair}: fewer training episodes than the window or the tail")
        curves.append((tl_name, sc_name, tl, sc))
    print(
        "| window | TL run | scratch run | level | TL first window | scratch first window "
        "| TL reaches at | scratch reaches at | ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for window in args.window:
        for tl_name, sc_name, tl, sc in curves:
            level = args.threshold * float(sc[-args.tail :].mean())
            (tl_ep, tl_m), (sc_ep, sc_m) = trailing_mean(tl, window), trailing_mean(sc, window)
            tl_t = time_to_threshold(tl_ep, tl_m, level)
            sc_t = time_to_threshold(sc_ep, sc_m, level)
            ratio = "-" if tl_t is None or sc_t is None else f"{sc_t / tl_t:.2f}"
            print(
                f"| {window} | {tl_name} | {sc_name} | {level:.3f} | {tl_m[0]:.3f} | "
                f"{sc_m[0]:.3f} | {tl_t if tl_t is not None else 'never'} | "
                f"{sc_t if sc_t is not None else 'never'} | {ratio} |"
            )


if __name__ == "__main__":
    main()
