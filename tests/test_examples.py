"""The examples run end to end at their tiny sizes (each in seconds, in a fresh process)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SUCCESS = re.compile(r"greedy DQN (\d\.\d{3}), random policy (\d\.\d{3})")


def run_example(name: str, *args: str) -> str:
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def check_success_line(out: str, starts: int) -> None:
    """The last line reports both success shares, each a count out of ``starts``."""
    match = SUCCESS.search(out.strip().splitlines()[-1])
    assert match, out[-500:]
    for share in map(float, match.groups()):
        assert 0.0 <= share <= 1.0 and abs(share * starts - round(share * starts)) < 1e-6


def test_custom_city_builds_then_reuses(tmp_path):
    first = run_example("custom_city.py", "--workdir", str(tmp_path))
    assert "small_city: map built at" in first
    assert (tmp_path / "cities" / "small_city-seed0.h5").is_file()
    assert re.search(r"mmwave: \d+\.\d% of the cells fail", first)
    assert "observations (16, 2), rewards (16,)" in first
    second = run_example("custom_city.py", "--workdir", str(tmp_path))
    assert "small_city: map reused at" in second
    # the same seed flies the same episode
    assert first.splitlines()[3] == second.splitlines()[3]


@pytest.mark.slow
def test_cleanrl_style_dqn_tiny(tmp_path):
    out = run_example("cleanrl_style_dqn.py", "--tiny", "--workdir", str(tmp_path))
    assert "trained 2560 steps" in out
    check_success_line(out, 20)


@pytest.mark.slow
def test_sb3_dqn_tiny(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = run_example("sb3_dqn.py", "--tiny", "--workdir", str(tmp_path))
    assert "ep_constraint_cost_mean" in out  # the callback's figure reached SB3's logger
    assert "trained 300 steps" in out
    check_success_line(out, 20)
