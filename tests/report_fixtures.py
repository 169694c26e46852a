"""Synthetic run folders for the report tests: the files a training leaves, with made-up numbers.

``make_fixture_workdir(root)`` writes WORKDIR/runs/ with sub6 teachers (2 envs x 2 algos x 2
seeds), a d_th sweep, scratch learners and transfer runs at mmwave, one ablation and one
unfinished run; it returns the ``FixtureRun`` records so a test can recompute every number.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from uavtl_cli.config.scenario import resolve
from uavtl_cli.config.training import resolve_training
from uavtl_cli.training.logs import EPISODE_COLUMNS, EVAL_COLUMNS

ENVS = ("highrise", "urban")
ALGOS = ("robust", "dueling")
SEEDS = (0, 1)
EPISODES = 300
EVAL_EVERY = 50
ORACLE = 0.9


@dataclass
class FixtureRun:
    """What was written for one run, to recompute the report's numbers in a test."""

    name: str
    env: str
    band: str
    kind: str
    algo: str
    seed: int
    d_th: int
    finished: bool = True
    teacher: str | None = None
    teacher_algo: str | None = None
    options: dict = field(default_factory=dict)
    final: dict | None = None
    episodes: dict[str, np.ndarray] = field(default_factory=dict)
    evals: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def ablation(self) -> str:
        off = [k for k in ("weights", "advice", "prefill") if self.options.get(k) is False]
        return (
            "-"
            if self.kind != "transfer"
            else ("full" if not off else ", ".join(f"no {k}" for k in off))
        )


def _write_csv(path: Path, columns: list[str], data: dict[str, np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for i in range(len(data[columns[0]])):
            w.writerow(
                [
                    repr(float(data[c][i])) if data[c].dtype.kind == "f" else int(data[c][i])
                    for c in columns
                ]
            )


def write_run(root: Path, r: FixtureRun, level: float, rng: np.random.Generator) -> FixtureRun:
    """One run folder whose curves rise towards ``level`` (success) with noise."""
    folder = root / "runs" / r.name
    n = EPISODES if r.finished else EPISODES // 2
    ep = np.arange(n)
    progress = 1.0 - np.exp(-ep / 80.0)
    failures = rng.poisson(np.maximum(r.d_th * (1.4 - progress), 0.5)).astype(np.int64)
    success = (rng.random(n) < level * progress).astype(np.int64)
    steps = rng.integers(30, 100, n).astype(np.int64)
    returns = -0.5 * steps - failures + 10.0 * success + rng.normal(0, 1, n)
    r.episodes = {
        "episode": ep.astype(np.int64),
        "steps": steps,
        "return": returns,
        "cost": failures * 1.0 + rng.random(n),
        "failures": failures,
        "success": success,
        "violation": (failures > r.d_th).astype(np.int64),
        "teacher_share": rng.random(n) * (r.kind == "transfer"),
        "eps": np.full(n, 0.1),
        "wall_s": ep * 0.01,
    }
    ev = np.arange(0, n + 1, EVAL_EVERY)
    ev = ev[ev < n] if not r.finished else ev
    start = 0.5 if r.kind == "transfer" else 0.05
    sr = np.clip(
        start + (level - start) * (1 - np.exp(-ev / 60.0)) + rng.normal(0, 0.03, len(ev)), 0, 1
    ).round(2)
    r.evals = {
        "episode": ev.astype(np.int64),
        "success_rate": sr,
        "normalized_success": sr / ORACLE,
        "oracle_success_rate": np.full(len(ev), ORACLE),
        "mean_steps": 40 + 20 * rng.random(len(ev)),
        "mean_failures": r.d_th * rng.random(len(ev)),
        "violation_rate": 0.3 * rng.random(len(ev)),
        "timeout_rate": 0.1 * rng.random(len(ev)),
        "wall_s": ev * 0.01,
    }
    _write_csv(folder / "metrics" / "episodes.csv", EPISODE_COLUMNS, r.episodes)
    _write_csv(folder / "metrics" / "evals.csv", EVAL_COLUMNS, r.evals)
    config = {
        "env": r.env,
        "band": r.band,
        # resolved like a real run's (uavtl checks a stored config's values when it reads it)
        "scenario": resolve(
            {
                "name": r.env,
                "seed": 0,
                "mission": {"failure_budget": r.d_th, "max_steps": 100},
                "evaluation": {"episodes": 500, "seed": 20220501},
            },
            "fixture",
        ),
        "training": resolve_training(
            {"algo": r.algo, "seed": r.seed, "episodes": EPISODES, "eval_every": 50}
        ),
    }
    if r.kind == "transfer":
        config["transfer"] = {
            "teacher": r.teacher,
            "teacher_algo": r.teacher_algo,
            "noise_std": 0.1,
            "theta_m": 20.0,
            "weights": True,
            "advice": True,
            "prefill": True,
            **r.options,
        }
    (folder / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    (folder / "meta.json").write_text(json.dumps({"run": r.name, "seed": r.seed}))
    if r.finished:
        final_sr = float(np.clip(level + rng.normal(0, 0.04), 0, 1))
        r.final = {
            "policy": r.algo,
            "run": r.name,
            "env": r.env,
            "band": r.band,
            "d_th": r.d_th,
            "episodes": 500,
            "success_rate": final_sr,
            "success_ci95": [final_sr - 0.04, final_sr + 0.04],
            "oracle_success_rate": ORACLE,
            "normalized_success": final_sr / ORACLE,
            "mean_steps": float(40 + 200 / (r.d_th + 5) + rng.normal(0, 1)),
            "steps_ratio_to_oracle": 1.05,
            "mean_failures": float(r.d_th * 0.5),
            "violation_rate": float(0.3 * rng.random()),
            "timeout_rate": 0.05,
            "mean_return": -40.0,
        }
        (folder / "final_eval.json").write_text(json.dumps({"rows": [r.final]}, indent=2))
    return r


def matching(runs: list[FixtureRun], **match) -> list[FixtureRun]:
    """The fixture runs whose fields equal ``match`` (what a test recomputes a number from)."""
    return [r for r in runs if all(getattr(r, k) == v for k, v in match.items())]


def sd(values) -> float:
    """The sample SD the report shows (0 for a single value)."""
    return float(np.std(values, ddof=1)) if len(values) > 1 else 0.0


def make_fixture_workdir(root: Path) -> list[FixtureRun]:
    """The synthetic work directory described in the module docstring."""
    rng = np.random.default_rng(7)
    runs: list[FixtureRun] = []
    for env in ENVS:
        for algo in ALGOS:
            base = 0.8 if algo == "robust" else 0.7
            for seed in SEEDS:
                runs.append(
                    FixtureRun(f"{env}-{algo}-s{seed}", env, "sub6", "teacher", algo, seed, 10)
                )
                runs[-1] = write_run(root, runs[-1], base, rng)
                scratch = FixtureRun(
                    f"{env}-{algo}-mm-s{seed}", env, "mmwave", "scratch", algo, seed, 10
                )
                runs.append(write_run(root, scratch, base - 0.2, rng))
                tl = FixtureRun(
                    f"{env}-{algo}-tl-s{seed}",
                    env,
                    "mmwave",
                    "transfer",
                    algo,
                    seed,
                    10,
                    teacher=f"{env}-{algo}-s{seed}",
                    teacher_algo=algo,
                )
                runs.append(write_run(root, tl, base - 0.05, rng))
    for d_th, seeds in ((5, (0, 1)), (20, (0,))):  # the d_th sweep of the highrise teachers
        for seed in seeds:
            r = FixtureRun(
                f"highrise-robust-d{d_th}-s{seed}",
                "highrise",
                "sub6",
                "teacher",
                "robust",
                seed,
                d_th,
            )
            runs.append(write_run(root, r, 0.6 + d_th / 100, rng))
    for seed in SEEDS:  # the ablation: no weight transfer
        r = FixtureRun(
            f"highrise-robust-tl-noweights-s{seed}",
            "highrise",
            "mmwave",
            "transfer",
            "robust",
            seed,
            10,
            teacher=f"highrise-robust-s{seed}",
            teacher_algo="robust",
            options={"weights": False},
        )
        runs.append(write_run(root, r, 0.6, rng))
    unfinished = FixtureRun(
        "highrise-robust-s2", "highrise", "sub6", "teacher", "robust", 2, 10, finished=False
    )
    runs.append(write_run(root, unfinished, 0.8, rng))
    return runs
