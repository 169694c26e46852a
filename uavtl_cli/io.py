"""Atomic file writes: a temporary file in the same folder, then ``os.replace``."""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` so that readers see the old file or the new one, never a partial one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


_SAFE_NAME = re.compile(r"^[A-Za-z0-9._-]+$")


def is_safe_name(name: object) -> bool:
    """A name that can be one path component: letters, digits, '.', '_' and '-', at most 100
    characters, not starting with '-' (it would read as an option) or '.' (a hidden folder;
    this also excludes '.' and '..')."""
    return (
        isinstance(name, str)
        and bool(_SAFE_NAME.match(name))
        and not name.startswith(("-", "."))
        and len(name) <= 100
    )


def load_user_yaml(text: str):
    """``yaml.safe_load`` that refuses a key given twice in one mapping: PyYAML keeps the last
    silently, so a config that sets ``episodes`` twice would run with whichever came last."""
    import yaml

    class UniqueKeyLoader(yaml.SafeLoader):
        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key '{key}'", key_node.start_mark
                    )
                seen.add(key)
            return super().construct_mapping(node, deep)

    return yaml.load(text, Loader=UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass


def duplicate_key_problem(exc: Exception) -> str:
    """The "duplicate key 'x'" of a ``load_user_yaml`` error, else "" (other YAML errors are
    reported by their line alone)."""
    problem = getattr(exc, "problem", None) or ""
    return problem if problem.startswith("duplicate key") else ""
