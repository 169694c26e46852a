"""The wheel ships every subpackage, the scenarios and the learner presets (pyproject lists
packages explicitly)."""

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


def test_learner_presets_are_package_data():
    from uavtl_cli.config.presets import preset_names

    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert "uavtl_cli.presets" in data["packages"]
    assert data["package-data"]["uavtl_cli.presets"] == ["*.yaml"]
    shipped = {p.stem for p in (ROOT / "uavtl_cli" / "presets").glob("*.yaml")}
    assert shipped >= {"paper", "tuned"}
    assert set(preset_names()) == shipped  # read through importlib.resources, as installed
