"""``--resume`` with the run's original flags: accepted where they equal the stored config.

A resumed run continues with its stored config, so a flag that would set something else is
refused rather than ignored; but typing the original command again with ``--resume`` is the
natural way to continue a killed run, so a flag whose value is the stored one is accepted.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import click

from uavtl_cli.errors import BadInputError

# Options that say how to resume, not what the run is.
RESUME_KEEPS = ("name", "resume", "force", "device", "quiet", "workdir")


def given_options(exclude: tuple[str, ...] = RESUME_KEEPS) -> list[tuple[str, str]]:
    """(parameter name, flag) of the options set on the command line or from the environment."""
    from click.core import ParameterSource

    ctx = click.get_current_context()
    given = (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT)
    return [
        (p.name, p.opts[0])
        for p in ctx.command.params
        if p.name not in exclude and ctx.get_parameter_source(p.name) in given
    ]


def refuse_changed_options(what: str, differences: Callable[[str, Any], list[str] | None]) -> None:
    """Refuse the given options whose value differs from the stored run's, naming each with
    its stored and given value. ``differences(name, value)`` lists them for one option ([]
    when it equals the stored config; None when the stored config does not record it)."""
    ctx = click.get_current_context()
    problems = []
    for name, flag in given_options():
        found = differences(name, ctx.params[name])
        if found is None:
            problems.append(f"{flag} (not recorded in the run)")
        problems.extend(f"{flag} {d}" for d in found or [])
    if problems:
        raise BadInputError(f"--resume continues {what}; these differ: {'; '.join(problems)}")


def differ(stored: Any, given: Any) -> list[str]:
    """[] when equal, else the one difference, stored value first."""
    return [] if stored == given else [f"(stored {stored!r}, given {given!r})"]


def config_file_differences(config_file: str, stored_training: dict) -> list[str]:
    """The keys of a ``--config`` file whose validated values differ from the stored run's."""
    from uavtl_cli.config.scenario import merge_validated
    from uavtl_cli.config.training import TRAIN_SCHEMA
    from uavtl_cli.report.collect import flatten
    from uavtl_cli.training.api import read_config_file

    data = read_config_file(config_file)
    merged = copy.deepcopy(stored_training)
    merge_validated(TRAIN_SCHEMA, merged, data, config_file)
    stored, given = flatten(stored_training), flatten(merged)
    return [
        f"{key} (stored {stored.get(key)!r}, given {given[key]!r})"
        for key in flatten(data)
        if stored.get(key) != given[key]
    ]


def scenario_differences(given: dict, stored: dict) -> list[str]:
    """The scenario keys whose resolved values differ (dotted), stored value first."""
    from uavtl_cli.report.collect import flatten

    given, stored = flatten(given), flatten(stored)
    return [
        f"{key} (stored {stored.get(key)!r}, given {given.get(key)!r})"
        for key in sorted(set(given) | set(stored))
        if stored.get(key) != given.get(key)
    ]
