"""Wall time of the quick reproduction on a fresh machine: an empty work directory and an empty
Numba cache, every city, run, table and the report, optionally interrupted once and restarted.

    python benchmarks/bench_reproduce.py [--envs urban,dense_urban,highrise] [--interrupt-after S]
        [--reference alone|pair|both|none]
    python benchmarks/bench_reproduce.py --envs suburban --episodes 2 --eval-episodes 10 \
        --samples 100 --reference-env suburban --reference-episodes 2 --warm-cache  # a smoke run

Target (docs/performance.md): `uavtl reproduce --profile quick` finishes in <= 20 minutes on this
2-core machine. The references, run first in the same invocation, are 150-episode robust trainings
at highrise sub6 (the quick profile's unit of work), so the ratios say how many such runs the whole
grid costs on this machine today: one run alone (``--reference alone``; the figure of every
earlier entry in docs/performance.md) and two side by side with one thread each, as the sweep
runs its jobs (``--reference pair``). They can disagree: on 2026-12-24 the lone run was faster
than on the machine before while the sweep's side-by-side runs were slower. ``both`` (the default)
runs the lone one, then the pair.

``--episodes``, ``--eval-episodes`` and ``--samples`` shrink the grid (every run's training and
evaluation episodes, every map's J; the references' J too) for a quick look: the sweep then runs
the quick profile so changed through the library call behind the command
(``uavtl_cli.reproduce.runner.reproduce``), as `uavtl reproduce` has no such options.
``--warm-cache`` keeps the Numba cache of the calling shell instead of empty ones (no compiling).
Neither gives a figure for the target.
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


def uavtl(
    *args: str, env: dict, timeout: float | None = None, module: bool = True
) -> tuple[int, float]:
    """Run the CLI (``module`` false: Python with ``args``); with ``timeout`` send SIGINT (Ctrl-C)
    then, and wait for it to stop."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, *(["-m", "uavtl_cli"] if module else []), *args],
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


# The quick reproduce with fewer episodes or samples, through the library call behind the
# command: argv is WORKDIR ENVS EPISODES EVAL_EPISODES SAMPLES ("-": the profile's, the map's).
SMALL_REPRODUCE = """
import sys
from dataclasses import replace

from uavtl_cli.config.scenario import load_scenario, with_overrides
from uavtl_cli.reproduce.profiles import PROFILES
from uavtl_cli.reproduce.runner import reproduce

work, envs, episodes, evals, samples = sys.argv[1:]
envs = envs.split(",")
prof = PROFILES["quick"]
prof = replace(
    prof,
    episodes=prof.episodes if episodes == "-" else int(episodes),
    sweep_episodes=prof.sweep_episodes if episodes == "-" else int(episodes),
    eval_episodes=prof.eval_episodes if evals == "-" else int(evals),
)
scenarios = None
if samples != "-":
    scenarios = {e: with_overrides(load_scenario(e), {"map.samples": int(samples)}) for e in envs}
summary = reproduce(work, prof, envs, quiet=True, scenarios=scenarios)
for rec in summary.failures:
    print(f"failed: {rec.job.id}: {rec.error}", file=sys.stderr)
raise SystemExit(130 if summary.interrupted else (1 if summary.failures else 0))
"""


def uavtl_small(args: list[str], env: dict, timeout: float | None = None) -> tuple[int, float]:
    """``uavtl``'s run with ``args`` given to SMALL_REPRODUCE instead of the CLI."""
    return uavtl("-c", SMALL_REPRODUCE, *args, env=env, timeout=timeout, module=False)


def reference_scenario(root: Path, env: str, samples: int | None) -> list[str]:
    """``--env ENV``, or with ``samples`` a scenario file of ENV at that J."""
    if samples is None:
        return ["--env", env]
    import yaml

    from uavtl_cli.config.scenario import load_scenario, with_overrides

    path = root / f"{env}-J{samples}.yaml"
    cfg = with_overrides(load_scenario(env), {"map.samples": samples})
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return ["--scenario", str(path)]


def reference_args(
    name: str, workdir: Path, episodes: int = 150, city: list[str] | None = None
) -> list[str]:
    """One robust training at highrise sub6 (150 episodes: the quick profile's unit of work);
    ``city``: other ``--env`` / ``--scenario`` arguments."""
    return [
        "train",
        "--band",
        "sub6",
        "--algo",
        "robust",
        *(city or ["--env", "highrise"]),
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
    ap.add_argument("--reference-env", default="highrise", help="the references' city")
    ap.add_argument("--workdir", type=Path, help="where the fresh folder goes [default: a temp]")
    ap.add_argument("--episodes", type=int, help="training episodes of every run: a quick look")
    ap.add_argument("--eval-episodes", type=int, help="evaluation episodes: a quick look")
    ap.add_argument("--samples", type=int, help="J of every map (references too): a quick look")
    ap.add_argument(
        "--warm-cache",
        action="store_true",
        help="keep this shell's Numba cache instead of empty ones: a quick look, not the target",
    )
    args = ap.parse_args()
    small = any(v is not None for v in (args.episodes, args.eval_episodes, args.samples))
    # A script started in the background by a shell without job control (`nohup ... &` in a
    # script) inherits SIGINT ignored, and so would every `uavtl` it starts: the Ctrl-C of
    # --interrupt-after would then do nothing and the run would finish in one part. Give the
    # children Python's usual Ctrl-C handling back.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from _common import machine

    if args.workdir is not None:
        args.workdir.mkdir(parents=True, exist_ok=True)
    root = Path(tempfile.mkdtemp(prefix="bench-reproduce-", dir=args.workdir))

    def cache(name: str) -> dict:
        """An empty Numba cache of its own (none with --warm-cache: the inherited one)."""
        return {} if args.warm_cache else {"NUMBA_CACHE_DIR": str(root / name)}

    env = {**os.environ, **cache("numba"), "UAVTL_NO_PROGRESS": "1"}
    print(f"machine: {machine()}; work in {root}{'; warm Numba cache' if args.warm_cache else ''}")
    if args.no_reference:
        args.reference = "none"
    ref = pair = None
    city = reference_scenario(root, args.reference_env, args.samples)
    where = "" if args.reference_env == "highrise" else f" at {args.reference_env}"
    if args.reference in ("alone", "both"):
        rc, ref = uavtl(
            *reference_args("ref", root / "ref", args.reference_episodes, city),
            env={**env, **cache("numba-ref")},
        )
        print(
            f"reference: one {args.reference_episodes}-episode robust run{where}, "
            f"{'warm cache' if args.warm_cache else 'own cold cache'}: {ref:.1f} s (exit {rc})"
        )
    if args.reference in ("pair", "both"):
        # its own cache, filled first by a 2-episode run (city, map, simulator and agent
        # kernels), as the sweep compiles in its parent before its workers start
        from uavtl_cli.reproduce.jobs import one_thread_env  # what a sweep worker sets

        pair_env = {**env, **one_thread_env(), **cache("numba-pair")}
        uavtl(*reference_args("warm", root / "pair", 2, city), env=pair_env)
        rcs, pair = uavtl_pair(
            [
                reference_args(f"ref{k}", root / "pair", args.reference_episodes, city)
                for k in (1, 2)
            ],
            env=pair_env,
        )
        print(
            f"reference pair: two {args.reference_episodes}-episode robust runs{where} side by "
            "side, one thread each, warm cache: "
            f"{pair:.1f} s (exit {', '.join(map(str, rcs))})"
        )
    if args.reference_only:
        return
    work = str(root / "work")
    total, parts = 0.0, []
    first = True
    while True:
        timeout = args.interrupt_after if (first and args.interrupt_after > 0) else None
        if small:
            given = (args.episodes, args.eval_episodes, args.samples)
            rc, dt = uavtl_small(
                [work, args.envs, *("-" if v is None else str(v) for v in given)],
                env=env,
                timeout=timeout,
            )
        else:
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
    shrunk = ""
    if small:
        shrunk = ", shrunk: " + ", ".join(
            f"{k} {v}"
            for k, v in (
                ("episodes", args.episodes),
                ("eval episodes", args.eval_episodes),
                ("J", args.samples),
            )
            if v is not None
        )
    print(
        f"quick reproduce ({args.envs}{shrunk}): {total:.0f} s = {total / 60:.1f} min in "
        f"{len(parts)} part(s): {', '.join(parts)}; target <= 1200 s"
    )
    if ref:
        print(f"ratio to the reference run: {total / ref:.1f}")
    if pair:
        print(f"ratio to the reference pair: {total / pair:.1f}")


if __name__ == "__main__":
    main()
