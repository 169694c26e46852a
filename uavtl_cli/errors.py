"""Exceptions that the CLI turns into one-line ``error:`` messages with an exit code."""

from __future__ import annotations


class UavtlError(Exception):
    """Base class: a failure the user can act on. ``exit_code`` follows
    docs/model.md, section 12."""

    exit_code = 1


class BadInputError(UavtlError):
    """Bad usage or bad input (a file, a flag value): exit code 2."""

    exit_code = 2


class CacheError(BadInputError):
    """An HDF5 map file that is damaged, of another format, or built for other settings."""


class EnvArgumentError(BadInputError, ValueError):
    """A bad argument to the Gymnasium environments (a band, a scenario, ``num_envs``, a reset
    option): Gymnasium code expects a ValueError, the CLI a BadInputError; this is both."""
