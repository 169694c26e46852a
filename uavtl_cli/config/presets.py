"""Learner presets (docs/training.md, "Learner presets"): named training configs shipped as
YAML files in ``uavtl_cli/presets/`` (package data), any subset of the training keys.

A run's training config is resolved in one order everywhere: the defaults, then the preset
(``--learner NAME``), then a user's file (``--config FILE``), then the command-line flags.
"""

from __future__ import annotations

from importlib import resources
from typing import Any

from uavtl_cli.errors import BadInputError

PRESETS_PACKAGE = "uavtl_cli.presets"
SUFFIX = ".yaml"


def preset_names() -> tuple[str, ...]:
    """The shipped presets' names (their files' stems), sorted."""
    folder = resources.files(PRESETS_PACKAGE)
    return tuple(
        sorted(p.name[: -len(SUFFIX)] for p in folder.iterdir() if p.name.endswith(SUFFIX))
    )


def preset_text(name: str) -> str:
    """The YAML text of the shipped preset ``name`` (with its comments)."""
    names = preset_names()
    if name not in names:
        raise BadInputError(
            f"unknown learner preset '{name}' (known: {', '.join(names)}; a file of your own: "
            "--config FILE)"
        )
    return resources.files(PRESETS_PACKAGE).joinpath(name + SUFFIX).read_text(encoding="utf-8")


def load_preset(name: str) -> dict[str, Any]:
    """The training keys of the shipped preset ``name``, validated against the schema (a
    partial config: the keys the file sets)."""
    from uavtl_cli.config.training import resolve_training
    from uavtl_cli.io import load_user_yaml

    data = load_user_yaml(preset_text(name)) or {}
    source = f"learner preset {name}"
    if not isinstance(data, dict):
        raise BadInputError(f"{source}: expected a mapping of training keys")
    resolve_training(data, source)  # validated: an unknown key or bad value is one line
    return data


def overlay(base: dict[str, Any], data: dict[str, Any]) -> dict[str, Any]:
    """``data`` over ``base``, section by section (two partial configs; inputs unchanged)."""
    out = dict(base)
    for key, value in data.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = overlay(out[key], value)
        else:
            out[key] = value
    return out
