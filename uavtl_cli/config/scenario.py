"""Load, validate and resolve scenario YAML files; hash the part that determines the maps.

A scenario file sets any subset of the schema (``config/schema.py``); the rest comes from the
defaults. Every error names the file and the dotted key, so a typo never passes silently.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from uavtl_cli.config.schema import MAP_SECTIONS, SCHEMA, Field, Schema, defaults
from uavtl_cli.errors import BadInputError
from uavtl_cli.io import duplicate_key_problem, is_safe_name, load_user_yaml

_FLOAT_TEXT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")

# Bump when the map estimator changes so that old caches are rebuilt, not trusted.
MAP_ALGORITHM_VERSION = 2


def _scenario_root():
    """The shipped scenarios: package data when installed, ``scenarios/`` in a source tree."""
    try:
        return resources.files("uavtl_cli.scenarios")
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "scenarios"


def shipped_envs() -> list[str]:
    """Names of the scenarios shipped with the package (scenarios/*.yaml)."""
    root = _scenario_root()
    return sorted(p.name[: -len(".yaml")] for p in root.iterdir() if p.name.endswith(".yaml"))


def _read_yaml(text: str, source: str) -> dict[str, Any]:
    try:
        data = load_user_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        problem = duplicate_key_problem(exc)
        detail = f": {problem}" if problem else ""
        raise BadInputError(f"{source}: malformed YAML{where}{detail}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise BadInputError(f"{source}: the top level must be a mapping of keys")
    return data


def _item(where: str, i: int) -> str:
    """``f.yaml: key 'a.b'`` -> ``f.yaml: key 'a.b[i]'``."""
    return f"{where[:-1]}[{i}]'" if where.endswith("'") else f"{where}[{i}]"


def _check_leaf(field: Field, value: Any, where: str) -> Any:
    if value is None:
        if field.nullable:
            return None
        raise BadInputError(f"{where}: must not be null")
    kind = field.kind
    if kind == "bool":
        if not isinstance(value, bool):
            raise BadInputError(f"{where}: expected true or false, got {value!r}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise BadInputError(f"{where}: expected text, got {value!r}")
        if field.choices and value not in field.choices:
            raise BadInputError(f"{where}: {value!r} is not one of {', '.join(field.choices)}")
        return value
    if kind in ("int", "float"):
        if kind == "float" and isinstance(value, str) and _FLOAT_TEXT.match(value.strip()):
            value = float(value)  # YAML 1.1 reads 1e-6 (no dot) as text; accept it as a number
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise BadInputError(f"{where}: expected a number, got {value!r}")
        if kind == "int" and not (isinstance(value, int) or float(value).is_integer()):
            raise BadInputError(f"{where}: expected a whole number, got {value!r}")
        value = int(value) if kind == "int" else float(value)
        if value != value or value in (float("inf"), float("-inf")):
            raise BadInputError(f"{where}: must be finite")
        _check_range(field, value, where)
        return value
    if kind == "floats":
        if not isinstance(value, list) or not value:
            raise BadInputError(f"{where}: expected a non-empty list of numbers")
        return [
            _check_leaf(Field("float", None, ""), v, _item(where, i)) for i, v in enumerate(value)
        ]
    if kind == "ints":
        if not isinstance(value, list) or not value:
            raise BadInputError(f"{where}: expected a non-empty list of whole numbers")
        element = Field("int", None, "", field.minimum or 1, field.maximum)  # the list's bounds
        return [_check_leaf(element, v, _item(where, i)) for i, v in enumerate(value)]
    if kind == "points":
        if not isinstance(value, list) or not value:
            raise BadInputError(f"{where}: expected a non-empty list of [x, y] pairs")
        points = []
        for i, p in enumerate(value):
            if not isinstance(p, list) or len(p) != 2:
                raise BadInputError(f"{_item(where, i)}: expected an [x, y] pair, got {p!r}")
            points.append([_check_leaf(Field("float", None, ""), v, _item(where, i)) for v in p])
        return points
    raise AssertionError(f"unknown field kind {kind}")  # pragma: no cover


def _check_range(field: Field, value: float, where: str) -> None:
    lo, hi = field.minimum, field.maximum
    if lo is not None and (value <= lo if field.exclusive_minimum else value < lo):
        op = ">" if field.exclusive_minimum else ">="
        raise BadInputError(f"{where}: {value:g} is out of range (must be {op} {lo:g})")
    if hi is not None and value > hi:
        raise BadInputError(f"{where}: {value:g} is out of range (must be <= {hi:g})")


def merge_validated(
    schema: Schema, base: dict[str, Any], data: dict[str, Any], source: str, prefix: str = ""
) -> None:
    """Validate ``data`` against ``schema`` and write it over ``base`` in place."""
    for key, value in data.items():
        path = f"{prefix}{key}"
        if not isinstance(key, str) or key not in schema:
            allowed = ", ".join(schema)
            raise BadInputError(f"{source}: unknown key '{path}' (allowed here: {allowed})")
        node = schema[key]
        where = f"{source}: key '{path}'"
        if isinstance(node, Field):
            base[key] = _check_leaf(node, value, where)
        else:
            if not isinstance(value, dict):
                raise BadInputError(f"{where}: expected a mapping")
            merge_validated(node, base[key], value, source, path + ".")


MAX_CELLS = 4_000_000  # 2000 x 2000: the largest grid the maps and the simulator hold


def _check_name(name: str, source: str) -> None:
    """The scenario's name becomes part of file names (the map cache, figures, tables)."""
    if not is_safe_name(name):
        raise BadInputError(
            f"{source}: key 'name': '{name}' must be letters, digits, '.', '_' and '-' only "
            "(it names files)"
        )


def _check_consistency(cfg: dict[str, Any], source: str) -> None:
    """Cross-key rules that a single field cannot express."""
    _check_name(cfg["name"], source)
    area = cfg["area_m"]
    cells = round(area / cfg["cell_size_m"]) ** 2
    if cells > MAX_CELLS:
        raise BadInputError(
            f"{source}: key 'cell_size_m': {cells:,} cells over the area, more than "
            f"{MAX_CELLS:,}; use larger cells"
        )
    for i, (x, y) in enumerate(cfg["sites"]["positions_m"]):
        if not (0.0 <= x <= area and 0.0 <= y <= area):
            raise BadInputError(
                f"{source}: key 'sites.positions_m[{i}]': ({x:g}, {y:g}) lies outside the "
                f"{area:g} m area"
            )
    if cfg["cell_size_m"] > area:
        raise BadInputError(f"{source}: key 'cell_size_m': larger than the area")
    for band, bcfg in cfg["bands"].items():
        arr = bcfg["array"]
        if arr["type"] == "ula" and arr["n_horizontal"] != 1:
            raise BadInputError(
                f"{source}: key 'bands.{band}.array.n_horizontal': a ULA has one column"
            )
    mission = cfg["mission"]
    if mission["directions"] not in (4, 8):
        raise BadInputError(f"{source}: key 'mission.directions': must be 4 or 8")
    if len(mission["goal_m"]) != 2 or not all(0.0 <= v <= area for v in mission["goal_m"]):
        raise BadInputError(f"{source}: key 'mission.goal_m': expected [x, y] inside the area")
    if cfg["sites"]["height_m"] >= cfg["altitude_m"]:
        raise BadInputError(f"{source}: key 'sites.height_m': must be below altitude_m")


def resolve(data: dict[str, Any], source: str) -> dict[str, Any]:
    """Defaults overlaid with ``data``, validated. The result is plain JSON-able data."""
    cfg = defaults()
    merge_validated(SCHEMA, cfg, data, source)
    _check_consistency(cfg, source)
    return cfg


def load_scenario(env: str | None = None, path: str | Path | None = None) -> dict[str, Any]:
    """Resolve a shipped scenario by name (``env``) or a YAML file (``path``), not both: the
    file names its city (its ``name`` key), and a second name would label it as another city
    and write its map over that city's cache."""
    if path is not None and env is not None:
        raise BadInputError("--env and --scenario exclude each other: the file names its city")
    if path is not None:
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise BadInputError(f"{p}: cannot read scenario file (not UTF-8 text)") from None
        except OSError as exc:
            raise BadInputError(f"{p}: cannot read scenario file ({exc.strerror})") from None
        return resolve(_read_yaml(text, str(p)), str(p))
    env = "highrise" if env is None else env
    if env not in shipped_envs():
        raise BadInputError(f"unknown env '{env}' (choose from {', '.join(shipped_envs())})")
    text = _scenario_root().joinpath(f"{env}.yaml").read_text("utf-8")
    return resolve(_read_yaml(text, f"scenarios/{env}.yaml"), f"scenarios/{env}.yaml")


def with_overrides(
    cfg: dict[str, Any], overrides: dict[str, Any], source: str = "command line"
) -> dict[str, Any]:
    """Apply dotted-key overrides (``{"map.samples": 100}``) with the same validation as YAML."""
    nested: dict[str, Any] = {}
    for dotted, value in overrides.items():
        node = nested
        *parents, leaf = dotted.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    out = copy.deepcopy(cfg)
    merge_validated(SCHEMA, out, nested, source)
    _check_consistency(out, source)
    return out


def map_config(cfg: dict[str, Any]) -> dict[str, Any]:
    """The sections that determine the maps (the cache key covers exactly these)."""
    return {key: cfg[key] for key in MAP_SECTIONS}


def config_hash(cfg: dict[str, Any]) -> str:
    """SHA-256 of the canonical JSON of the map-determining config and the estimator version."""
    payload = {"map_algorithm_version": MAP_ALGORITHM_VERSION, **map_config(cfg)}
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()


def to_yaml(cfg: dict[str, Any]) -> str:
    """The resolved scenario as YAML text (stored in every map file)."""
    return yaml.safe_dump(cfg, sort_keys=False, default_flow_style=None)
