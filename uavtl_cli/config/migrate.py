"""Older run folders brought to the current format, in one place.

A run must resume, evaluate and teach as it was trained, so its stored ``config.yaml`` keeps
the values of the day it was made. ``migrate`` reads a stored config of any format and returns
it in the current one: the keys added since get the value that the code of its day used when
they were absent (not today's default), and research switches that were removed are dropped
where they were off, or refused with a one-line error where they were on. Checkpoints likewise
(``migrate_checkpoint``).

Formats of ``config.yaml`` (``format_version``):
- 1: uavtl up to 0.1.0 (no ``format_version`` key);
- 2: the research switches measured and not kept are gone, ``priority_alpha`` is named
  ``priority_exponent``, the Lyapunov slack is named ``slack`` in checkpoints, and a run
  records its learner preset (top-level ``learner``; null: none named).

A config of the current format holds every training key: one that lacks a key was edited by
hand, and is a one-line error naming the key.
"""

from __future__ import annotations

import copy
from typing import Any

from uavtl_cli.config.schema import Field, Schema
from uavtl_cli.config.training import TRAIN_SCHEMA
from uavtl_cli.errors import BadInputError

FORMAT_VERSION = 2
CHECKPOINT_FORMAT = 2
LAST_VERSION_WITH_SWITCHES = "0.1.0"

# Training keys added after the first run folders, with the value a run made before each of
# them was trained with (the behaviour of the code when the key was absent).
LEGACY_TRAINING: dict[str, Any] = {
    "policy_process": None,
    "position_octaves": 0,  # the raw position, before Fourier features
    "long_start_share": 0.0,  # uniform training starts
    "long_start_min_steps": None,
    "priority_beta_end": 1.0,
    "select_starts": 0,  # no model selection
    "robust.q_lr_end": None,  # constant rates
    "robust.policy_lr_end": None,
    "robust.failure_cost": 0.0,  # failures only in the constraint
    "robust.constraint_discount": None,  # d discounted like c
    "robust.q_c_residual": False,  # Q_C the network alone
    "robust.twin_constraint": False,  # one Q_D
    "robust.cost_trace_cut": None,  # uncut n-step targets
    "dueling.explore_temperature": 0.0,  # epsilon-greedy around the argmax
    "dueling.explore_temperature_fraction": None,
    "robust.init": "distance",  # the distance-seeking start
}

# Transfer options added after the first transfer runs, likewise.
LEGACY_TRANSFER: dict[str, Any] = {
    "policy_temperature": 1.0,  # the teacher's policy as it was
    "advice_episodes": None,  # advice throughout
}

# The switches removed in format 2, each with the values that leave it off: a run made with
# one of them switched on cannot be rebuilt by this version.
REMOVED_SWITCHES: dict[str, tuple[Any, ...] | None] = {
    "observe_time": (False,),
    "probe_start_share": (0, 0.0),
    "probe_starts": None,  # inert without probe_start_share
    "robust.act_ahead": (True,),
    "robust.timeout_cost": (0, 0.0),
    "robust.straight_share": (0, 0.0),
    "robust.count_bonus": (0, 0.0),
    "robust.cost_bonus": (0, 0.0),
    "robust.cost_bonus_until": None,
    "robust.model_share": (0, 0.0),
    "robust.model_steps": None,
    "robust.explore_temperature": (1, 1.0),
    "robust.explore_temperature_from": None,
    "robust.lr_schedule": ("linear",),
    "robust.q_prior_steps": (0,),
    "robust.policy_warmup_episodes": (0,),
    "robust.budget_scale": (1, 1.0),
}


def format_version(config: dict[str, Any]) -> int:
    """The stored config's format (1 where the key is absent)."""
    version = config.get("format_version", 1)
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise BadInputError(f"format_version {version!r} is not a format of uavtl run configs")
    if version > FORMAT_VERSION:
        raise BadInputError(
            f"format_version {version} is newer than this uavtl reads ({FORMAT_VERSION}); "
            "upgrade uavtl"
        )
    return version


def migrate(config: dict[str, Any]) -> dict[str, Any]:
    """A stored run config (``scenario``, ``training``, ``band``, maybe ``transfer``) in the
    current format; the input is not changed."""
    version = format_version(config)
    out = copy.deepcopy(config)
    if version == 1:
        out["training"] = _training_v1_to_v2(out["training"])
        out.setdefault("learner", None)  # no preset named
        if isinstance(out.get("transfer"), dict):
            out["transfer"] = {**LEGACY_TRANSFER, **out["transfer"]}
    missing = _first_missing_key(TRAIN_SCHEMA, out["training"])
    if missing:
        raise BadInputError(f"no 'training.{missing}' key (every run of this format has it)")
    out["format_version"] = FORMAT_VERSION
    return out


def _first_missing_key(schema: Schema, data: dict[str, Any], prefix: str = "") -> str | None:
    """The first dotted key of ``schema`` that ``data`` lacks."""
    for key, node in schema.items():
        if key not in data:
            return prefix + key
        if not isinstance(node, Field) and isinstance(data[key], dict):
            found = _first_missing_key(node, data[key], f"{prefix}{key}.")
            if found:
                return found
    return None


# Training keys renamed in format 2 (old name -> new name).
RENAMED_TRAINING = {"priority_alpha": "priority_exponent"}


def _training_v1_to_v2(training: dict[str, Any]) -> dict[str, Any]:
    for old, new in RENAMED_TRAINING.items():
        if old in training:
            training[new] = training.pop(old)
    for dotted, off_values in REMOVED_SWITCHES.items():
        section, key = _parent(training, dotted)
        if section is None or key not in section:
            continue
        value = section.pop(key)
        if off_values is not None and value not in off_values:
            raise BadInputError(
                f"the run was trained with {dotted}: {value}, a switch removed after uavtl "
                f"{LAST_VERSION_WITH_SWITCHES}; use uavtl {LAST_VERSION_WITH_SWITCHES} for it"
            )
    _fill_absent(training, LEGACY_TRAINING)
    return training


def _fill_absent(training: dict[str, Any], values: dict[str, Any]) -> None:
    """Set each dotted key of ``values`` that ``training`` lacks (in sections it has)."""
    for dotted, value in values.items():
        section, key = _parent(training, dotted)
        if section is not None and key not in section:
            section[key] = value


def _parent(data: dict[str, Any], dotted: str) -> tuple[dict[str, Any] | None, str]:
    """The mapping that holds ``dotted``'s last part, and that part (None: no such section)."""
    *sections, key = dotted.split(".")
    node: Any = data
    for part in sections:
        node = node.get(part) if isinstance(node, dict) else None
    return (node if isinstance(node, dict) else None), key


def migrate_checkpoint(state: dict[str, Any]) -> dict[str, Any]:
    """A loaded checkpoint (``latest.pt``) in the current format: format 1 named the slack
    ``eps`` and, before some fields existed, lacked them."""
    if state.get("format") == CHECKPOINT_FORMAT:
        return state
    agent = state.get("agent")
    if isinstance(agent, dict):
        counters = agent.get("counters", {})
        if "eps" in counters:
            counters["slack"] = counters.pop("eps")
        replay = agent.get("replay")
        if isinstance(replay, dict):
            _replay_v1_to_v2(replay)
    loop = state.setdefault("loop", {})
    loop.setdefault("best_score", -1.0)
    loop.setdefault("best_episode", -1)
    state.setdefault("extra", {})
    state["format"] = CHECKPOINT_FORMAT
    return state


def _replay_v1_to_v2(replay: dict[str, Any]) -> None:
    import torch

    if "eps" in replay:
        replay["slack"] = replay.pop("eps")
    size = int(replay["size"])
    if "discount_d" not in replay:  # one discount for c and d
        replay["discount_d"] = replay["discount"]
    if "step_index" not in replay:  # no window can be looked into
        replay["step_index"] = torch.full((size,), -1, dtype=torch.int64)
        replay["step_cost"] = torch.zeros(size, dtype=torch.float64)
    replay.setdefault("episode_steps", len(replay["window"]))
