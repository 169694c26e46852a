"""Wall time of the quick reproduction on a fresh machine: an empty work directory and an empty
Numba cache, every city, run, table and the report, optionally interrupted once and restarted.

    python benchmarks/bench_reproduce.py [--envs urban,dense_urban,highrise] [--interrupt-after S]
        [--reference alone|pair|both|none]

Target (docs/performance.md): `uavtl reproduce --profile quick` finishes in <= 20 minutes on this
2-core machine. The references, run first in the same invocation, are 150-episode robust trainings
at highrise sub6 (the quick profile's unit of work), so the ratios say how many such runs the whole
grid costs on this machine today: one run alone (``--reference alone``; the figure of every
earlier entry in docs/performance.md) and two side by side with one thread each, as the sweep
runs its jobs (``--reference pair``). They can disagree: on 2026-12-24 the lone run was faster
than on the machine before while the sweep's side-by-side runs were slower. ``both`` (the default)
runs the lone one, then the pair.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def uavtl(*args: str, env: dict, timeout: float | None = None) -> tuple[int, float]:
    """Run the CLI; with ``timeout`` send SIGINT (Ctrl-C) then, and wait for it to stop."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavtl_cli", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate()
    if proc.returncode not in (0, 130):
        print(err.strip().splitlines()[-1] if err.strip() else f"exit {proc.returncode}")
    return proc.returncode, time.perf_counter() - t0


def uavtl_pair(args: list[list[str]], env: dict) -> tuple[list[int], float]:
    """Start every CLI call at once and wait for all: their exit codes and the wall time."""
    t0 = time.perf_counter()
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "uavtl_cli", *a],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for a in args
    ]
    return [p.wait() for p in procs], time.perf_counter() - t0


def reference_args(name: str, workdir: Path, episodes: int = 150) -> list[str]:
    """One robust training at highrise sub6 (150 episodes: the quick profile's unit of work)."""
    return [
        "train",
        "--band",
        "sub6",
        "--algo",
        "robust",
        "--env",
        "highrise",
        "--episodes",
        str(episodes),
        "--name",
        name,
        "--quiet",
        "--workdir",
        str(workdir),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", default="urban,dense_urban,highrise")
    ap.add_argument("--interrupt-after", type=float, default=0.0, help="Ctrl-C after S seconds")
    ap.add_argument("--reference", choices=("alone", "pair", "both", "none"), default="both")
    ap.add_argument("--no-reference", action="store_true", help="the same as --reference none")
    ap.add_argument("--reference-episodes", type=int, default=150, help="a quick check: fewer")
    ap.add_argument("--reference-only", action="store_true", help="skip the quick reproduce")
    args = ap.parse_args()
    # A script started in the background by a shell without job control (`nohup ... &` in a
    # script) inherits SIGINT ignored, and so would every `uavtl` it starts: the Ctrl-C of
    # --interrupt-after would then do nothing and the run would finish in one part. Give the
    # children Python's usual Ctrl-C handling back.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from _common import machine

    root = Path(tempfile.mkdtemp(prefix="bench-reproduce-"))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(root / "numba"), "UAVTL_NO_PROGRESS": "1"}
    print(f"machine: {machine()}; work in {root}")
    if args.no_reference:
        args.reference = "none"
    ref = pair = None
    if args.reference in ("alone", "both"):
        rc, ref = uavtl(
            *reference_args("ref", root / "ref", args.reference_episodes),
            env={**env, "NUMBA_CACHE_DIR": str(root / "numba-ref")},
        )
        print(
            f"reference: one {args.reference_episodes}-episode robust run, own cold cache: "
            f"{ref:.1f} s (exit {rc})"
        )
    if args.reference in ("pair", "both"):
        # its own cache, filled first by a 2-episode run (city, map, simulator and agent
        # kernels), as the sweep compiles in its parent before its workers start
        from uavtl_cli.reproduce.jobs import one_thread_env  # what a sweep worker sets

        pair_env = {**env, **one_thread_env(), "NUMBA_CACHE_DIR": str(root / "numba-pair")}
        uavtl(*reference_args("warm", root / "pair", 2), env=pair_env)
        rcs, pair = uavtl_pair(
            [reference_args(f"ref{k}", root / "pair", args.reference_episodes) for k in (1, 2)],
            env=pair_env,
        )
        print(
            f"reference pair: two {args.reference_episodes}-episode robust runs side by side, "
            "one thread each, warm cache: "
            f"{pair:.1f} s (exit {', '.join(map(str, rcs))})"
        )
    if args.reference_only:
        return
    work = str(root / "work")
    total, parts = 0.0, []
    first = True
    while True:
        timeout = args.interrupt_after if (first and args.interrupt_after > 0) else None
        rc, dt = uavtl(
            "reproduce",
            "--profile",
            "quick",
            "--envs",
            args.envs,
            "--quiet",
            "--workdir",
            work,
            env=env,
            timeout=timeout,
        )
        total += dt
        parts.append(f"{dt:.0f} s (exit {rc})")
        if timeout is not None and dt > timeout and rc != 130:
            print(f"note: Ctrl-C was sent at {timeout:.0f} s but the run finished (exit {rc})")
        first = False
        if rc != 130:
            break
    print(
        f"quick reproduce ({args.envs}): {total:.0f} s = {total / 60:.1f} min in {len(parts)} "
        f"part(s): {', '.join(parts)}; target <= 1200 s"
    )
    if ref:
        print(f"ratio to the reference run: {total / ref:.1f}")
    if pair:
        print(f"ratio to the reference pair: {total / pair:.1f}")


if __name__ == "__main__":
    main()
