"""Wall time of the quick reproduction on a fresh machine: an empty work directory and an empty
Numba cache, every city, run, table and the report, optionally interrupted once and restarted.

    python benchmarks/bench_reproduce.py [--envs urban,dense_urban,highrise] [--interrupt-after S]

Target (issue 6): `uavtl reproduce --profile quick` finishes in <= 20 minutes on this 2-core
machine. The reference, run in the same process first, is one 150-episode robust training at
highrise sub6 on one core (the quick profile's unit of work), so the ratio says how many such
runs the whole grid costs on this machine today.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", default="urban,dense_urban,highrise")
    ap.add_argument("--interrupt-after", type=float, default=0.0, help="Ctrl-C after S seconds")
    ap.add_argument("--no-reference", action="store_true")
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
    ref = None
    if not args.no_reference:
        rc, ref = uavtl(
            "train",
            "--band",
            "sub6",
            "--algo",
            "robust",
            "--env",
            "highrise",
            "--episodes",
            "150",
            "--name",
            "ref",
            "--quiet",
            "--workdir",
            str(root / "ref"),
            env={**env, "NUMBA_CACHE_DIR": str(root / "numba-ref")},
        )
        print(f"reference: one 150-episode robust run, own cold cache: {ref:.1f} s (exit {rc})")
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


if __name__ == "__main__":
    main()
