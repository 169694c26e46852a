"""Check the values of a run folder's stored ``config.yaml`` against the current schemas.

A stored config is written by uavtl, so a wrong value in it was edited by hand; without this
check it surfaced as a crash deep in training or evaluation. Only the check uses the schema:
the run keeps its own values, because older runs hold older defaults. Keys the schema no longer
has are skipped, and keys added since take their defaults, for the check only; a key that every
run has held (``first_run_keys.py``) must be there.
"""

from __future__ import annotations

from typing import Any

from uavtl_cli.config.first_run_keys import SCENARIO_KEYS, TRAINING_KEYS
from uavtl_cli.config.scenario import resolve
from uavtl_cli.config.schema import SCHEMA, Field, Schema
from uavtl_cli.config.training import TRAIN_SCHEMA, resolve_training
from uavtl_cli.config.transfer_options import check_transfer_numbers
from uavtl_cli.errors import BadInputError
from uavtl_cli.io import is_safe_name


def _known_part(schema: Schema, data: dict[str, Any]) -> dict[str, Any]:
    """``data`` without the keys ``schema`` no longer has (at every level)."""
    known = {}
    for key, value in data.items():
        node = schema.get(key) if isinstance(key, str) else None
        if node is None:
            continue
        is_section = not isinstance(node, Field) and isinstance(value, dict)
        known[key] = _known_part(node, value) if is_section else value
    return known


def _missing_section(schema: Schema, data: dict[str, Any], where: str) -> str | None:
    """The first section of ``schema`` that ``data`` lacks: every run config has held them
    all, so a missing one was deleted (and would crash whatever reads it)."""
    for key, node in schema.items():
        if not isinstance(node, Field) and not isinstance(data.get(key), dict):
            return f"no '{where}.{key}' section"
    return None


def _missing_first_run_key(
    schema: Schema, data: dict[str, Any], keys: tuple[str, ...], where: str
) -> str | None:
    """The first of ``keys`` (dotted; every run has held them) that ``data`` lacks, skipping
    keys the schema has since dropped."""
    for dotted in keys:
        node: Any = schema
        value: Any = data
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                break  # dropped from the schema: no run needs it now
            node = node[part]
            if not isinstance(value, dict) or part not in value:
                return f"no '{where}.{dotted}' key"
            value = value[part]
    return None


def stored_value_problem(config: dict[str, Any]) -> str | None:
    """What is wrong with a stored config's values (None when they pass the current checks).
    ``config`` has its sections (``scenario``, ``training``) as mappings."""
    scenario, training = config["scenario"], config["training"]
    problem = (
        _missing_section(SCHEMA, scenario, "scenario")
        or _missing_section(TRAIN_SCHEMA, training, "training")
        or _missing_first_run_key(SCHEMA, scenario, SCENARIO_KEYS, "scenario")
        or _missing_first_run_key(TRAIN_SCHEMA, training, TRAINING_KEYS, "training")
    )
    if problem:
        return problem
    try:
        resolve(_known_part(SCHEMA, scenario), "scenario")
        resolve_training(_known_part(TRAIN_SCHEMA, training), "training")
        if "transfer" in config:
            check_transfer_numbers(config["transfer"])
    except BadInputError as exc:
        return str(exc)
    return _transfer_problem(config["transfer"]) if "transfer" in config else None


_TRANSFER_CHOICES = {
    "teacher_algo": ("robust", "dueling"),
    "teacher_band": ("sub6",),
    "teacher_checkpoint": ("latest", "best"),
}
_TRANSFER_FLAGS = ("weights", "advice", "prefill", "teacher_transitions")


def _transfer_problem(transfer: dict[str, Any]) -> str | None:
    """What is wrong with a transfer section's names and switches (its numbers are checked
    with the command line's: ``config.transfer_options.check_transfer_numbers``)."""
    if not is_safe_name(transfer.get("teacher")):
        return "transfer.teacher is not a run name"
    for key, choices in _TRANSFER_CHOICES.items():
        if key in transfer and transfer[key] not in choices:
            return f"transfer.{key} is not one of {', '.join(choices)}"
    for key in _TRANSFER_FLAGS:
        if key in transfer and not isinstance(transfer[key], bool):
            return f"transfer.{key} is not true or false"
    return None
