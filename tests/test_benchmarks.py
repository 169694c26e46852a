"""Every script in benchmarks/ runs at a tiny size and prints its figures, reference included.

Each runs as its own process (``python benchmarks/NAME.py ...``) in a temporary work directory,
as a user would run it, with options that shrink the work to seconds: the smallest shipped
city, few map samples, few updates or queries. The figures are meaningless at these sizes; the
tests check that the scripts still run against today's code and print what they measure.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"

# script: (its tiny arguments, lines its output must hold as regular expressions); "{tmp}" is
# the test's temporary directory
SMOKE: dict[str, tuple[list[str], list[str]]] = {
    "bench_build.py": (
        ["--envs", "suburban", "--probe", "suburban", "--samples", "100"],
        [
            r"suburban first build [\d.]+ s, second [\d.]+ s -> compile/cache-load -?[\d.]+ s",
            r"suburban\s+10000\s+21\s+100\s+[\d.]+\s+[\d.]+\s+[\d.]+",
            r"peak RSS \d+ MiB",
        ],
    ),
    "bench_kernel.py": (
        ["--env", "suburban", "--cells", "20", "--samples", "200"],
        [
            r"suburban: 20 cells spread over the map, 21 links, J = 200",
            r"sub6 +numpy +[\d.]+ s \| numba fixed-J +[\d.]+ s \( *[\d.]+x\)",
            r"mmwave +numpy +[\d.]+ s \| numba fixed-J",
        ],
    ),
    "bench_memory.py": (
        ["--sizes", "20000,2000", "--queries", "5000"],
        [
            r"20,000 states \([\d.]+ per cell\)",
            r"is_known +[\d.]+ us/query +\(brute-force NumPy +[\d.]+ us, ratio \d+x\)",
            r"add\+evict +[\d.]+ us/call",
        ],
    ),
    "bench_reproduce.py": (
        [
            "--envs",
            "suburban",
            "--episodes",
            "2",
            "--eval-episodes",
            "10",
            "--samples",
            "100",
            "--reference",
            "alone",
            "--reference-env",
            "suburban",
            "--reference-episodes",
            "2",
            "--warm-cache",
            "--workdir",
            "{tmp}",
        ],
        [
            r"reference: one 2-episode robust run at suburban, warm cache: [\d.]+ s \(exit 0\)",
            r"quick reproduce \(suburban, shrunk: episodes 2, eval episodes 10, J 100\): \d+ s "
            r".*\(exit 0\)",
            r"ratio to the reference run: [\d.]+",
        ],
    ),
    "bench_sim.py": (
        ["--quick", "--env", "suburban", "--workdir", "{tmp}/work"],
        [
            r"batched stepping, 1000 UAVs: [\d.]+ M UAV-steps/s \(NumPy reference [\d.]+ M/s",
            r"single Gymnasium step \(incl\. resets\): [\d.]+ us \(CartPole-v1 step [\d.]+ us",
            r"1024 \| +[\d.]+ M/s",
            r"oracle, 500 starts: [\d.]+ s",
        ],
    ),
    "bench_train.py": (
        [
            "--env",
            "suburban",
            "--updates",
            "4",
            "--replay",
            "300",
            "--samples",
            "100",
            "--init-steps",
            "5",
            "--workdir",
            "{tmp}/work",
        ],
        [
            r"reference MLP update: [\d.]+ ms",
            r"robust +\d+ updates/s \([\d.]+ ms, [\d.]+x the reference\)",
            r"dueling +\d+ updates/s",
            r"peak RSS \d+ MiB",
        ],
    ),
}


def test_every_benchmark_script_has_a_smoke_run():
    scripts = {p.name for p in BENCHMARKS.glob("*.py") if not p.name.startswith("_")}
    assert scripts == set(SMOKE)


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(SMOKE))
def test_benchmark_runs_at_a_tiny_size(script, tmp_path):
    args, expected = SMOKE[script]
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    env = {**os.environ, "UAVTL_NO_PROGRESS": "1", "TMPDIR": str(tmp_path)}
    proc = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for pattern in expected:
        assert re.search(pattern, proc.stdout), f"{pattern!r} not in:\n{proc.stdout}"
