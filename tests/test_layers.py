"""The pipeline's layering (pyproject.toml's import-linter contract) and what it rests on."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))


def _lint(package_parent: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(package_parent)}
    return subprocess.run(
        [LINT_IMPORTS, "--no-cache"], cwd=cwd, env=env, capture_output=True, text=True
    )


@pytest.fixture(scope="module")
def linter():
    if not Path(LINT_IMPORTS).exists():
        pytest.skip("import-linter is not installed (pip install '.[test]')")
    return LINT_IMPORTS


def test_the_package_keeps_its_layers(linter):
    res = _lint(ROOT, ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "1 kept, 0 broken" in res.stdout


def test_a_planted_back_arrow_breaks_the_contract(linter, tmp_path):
    """config is the lowest pipeline layer: a module of it that imports the CLI must fail."""
    shutil.copytree(ROOT / "uavtl_cli", tmp_path / "uavtl_cli")
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    (tmp_path / "uavtl_cli" / "config" / "planted.py").write_text(
        "def f():\n    from uavtl_cli.cli.common import console\n\n    return console\n"
    )
    res = _lint(tmp_path, tmp_path)
    assert res.returncode != 0
    assert "uavtl_cli.config.planted -> uavtl_cli.cli.common" in res.stdout


def test_the_package_docstring_draws_the_contracts_order():
    """The package docstring names the layers in the order the contract enforces them."""
    import tomllib

    import uavtl_cli

    layers = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    order = [
        name.strip().removeprefix("uavtl_cli.")
        for layer in reversed(layers["contracts"][0]["layers"])
        for name in layer.split("|")
    ]
    doc = uavtl_cli.__doc__
    positions = [doc.find(f"``{name}``") for name in order if name not in ("errors", "progress",
                 "io", "seeding", "signals", "machine")]  # fmt: skip
    assert -1 not in positions and positions == sorted(positions), positions


def test_usable_cores_falls_back_where_there_is_no_affinity_mask(monkeypatch):
    from uavtl_cli import machine

    assert machine.usable_cores() >= 1
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)  # macOS, Windows
    monkeypatch.setattr(os, "cpu_count", lambda: 6)
    assert machine.usable_cores() == 6
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert machine.usable_cores() == 1
