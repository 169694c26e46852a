"""The wheel ships every subpackage and the scenarios (pyproject lists packages explicitly)."""

from __future__ import annotations

from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed():
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "uavtl_cli").rglob("__init__.py")
    }
    assert found - listed == set(), "add these to [tool.setuptools] packages"
    assert "uavtl_cli.scenarios" in listed


def test_scenarios_are_package_data():
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert data["package-dir"]["uavtl_cli.scenarios"] == "scenarios"
    assert data["package-data"]["uavtl_cli.scenarios"] == ["*.yaml"]
    assert {p.stem for p in (ROOT / "scenarios").glob("*.yaml")} >= {
        "suburban",
        "urban",
        "dense_urban",
        "highrise",
        "snarm_2km",
    }
