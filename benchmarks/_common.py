"""Helpers for the benchmark scripts (run them from the repository root)."""

from __future__ import annotations

import platform
import resource
import sys
import time
from contextlib import contextmanager


def peak_rss_mib() -> float:
    """Peak resident memory of this process so far [MiB] (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def machine() -> str:
    import os

    import numba

    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"numba {numba.__version__} ({numba.config.NUMBA_NUM_THREADS} threads)"
    )


def loop_share(trail, step_m: float) -> float:
    """Share of trajectories (the columns of ``trail``, positions of shape (T, n, 2)) whose
    positions cover at most two lattice cells: a greedy policy stuck going back and forth."""
    import numpy as np

    cells = np.round(np.asarray(trail) / step_m).astype(np.int64)
    if cells.shape[1] == 0:
        return 0.0
    distinct = [len({tuple(c) for c in cells[:, i]}) for i in range(cells.shape[1])]
    return float(np.mean(np.array(distinct) <= 2))


def run_parser(doc: str):
    """An argument parser for a benchmark that reads one trained run: --workdir, --run,
    --checkpoint (the script adds its own options)."""
    import argparse
    from pathlib import Path

    from uavtl_cli.training.load import CHECKPOINTS

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--workdir", type=Path, default=Path("uavtl-work"))
    ap.add_argument("--run", required=True)
    ap.add_argument("--checkpoint", choices=CHECKPOINTS, default="latest")
    return ap


def runs_parser(doc: str):
    """An argument parser for a benchmark that reads several trained runs: RUN ..., --workdir,
    --checkpoint (the script adds its own options)."""
    import argparse
    from pathlib import Path

    from uavtl_cli.training.load import CHECKPOINTS

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="run names; RUN@best or RUN@latest picks a checkpoint")
    ap.add_argument("--workdir", type=Path, default=Path("uavtl-work"))
    ap.add_argument("--checkpoint", choices=CHECKPOINTS, default="latest")
    return ap


def episode_log(workdir, name: str):
    """Run ``name``'s ``metrics/episodes.csv`` as {column: float array}, in episode order."""
    import csv

    import numpy as np

    from uavtl_cli.errors import BadInputError
    from uavtl_cli.training.load import find_run

    run = find_run(workdir, name)
    if not run.episodes_csv.is_file():
        raise BadInputError(f"run {name!r} has no {run.episodes_csv.name}")
    with open(run.episodes_csv, newline="") as f:
        rows = sorted(csv.DictReader(f), key=lambda r: int(r["episode"]))
    if not rows:
        raise BadInputError(f"run {name!r} has logged no episode yet")
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


@contextmanager
def one_line_errors():
    """The CLI's handling of bad input (a missing run, a damaged checkpoint) for a benchmark:
    a one-line ``error:`` and the error's exit code, not a traceback."""
    from uavtl_cli.errors import UavtlError

    try:
        yield
    except UavtlError as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(error.exit_code) from None


def load_runs(args, band: str | None = None):
    """(name, agent, world, config) of each of ``args.runs``, at one torch thread, in the
    world of ``band`` (default: each run's own band). A run
    written ``RUN@CHECKPOINT`` (``highrise-robust-s0@best``) loads that checkpoint instead of
    ``--checkpoint``'s, so a run's final weights and its best.pt can be compared on the same
    starts. The name yielded is the agent's ``run``: RUN for the latest weights, RUN@best for
    best.pt, whichever way it was asked for."""
    import torch

    from uavtl_cli.training.load import find_run, load_trained

    torch.set_num_threads(1)
    for name in args.runs:
        run_name, _, checkpoint = name.partition("@")
        with one_line_errors():
            run = find_run(args.workdir, run_name)
            agent, world, config = load_trained(
                run, args.workdir, band=band, checkpoint=checkpoint or args.checkpoint
            )
        yield agent.run, agent, world, config


def load_run(args, robust: bool = False, band: str | None = None):
    """(agent, world, config) of ``args.run`` at one torch thread, in the world of ``band``
    (default: the run's own); ``robust``: refuse any other algorithm with a one-line error."""
    import torch

    from uavtl_cli.training.load import find_run, load_trained

    torch.set_num_threads(1)
    with one_line_errors():
        run = find_run(args.workdir, args.run)
        agent, world, config = load_trained(
            run, args.workdir, band=band, checkpoint=args.checkpoint
        )
    if robust and agent.algo != "robust":
        raise SystemExit("error: the run is not a robust DDQN")
    return agent, world, config
