"""Files that other processes may read or write at the same time: atomic writes (a temporary
file in the same folder, then ``os.replace``) and exclusive locks."""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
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


@contextmanager
def exclusive_lock(path: str | Path, busy: str) -> Iterator[None]:
    """Hold an advisory lock on ``path`` (created, holding the holder's pid) or raise
    ``BadInputError(busy + " (pid N)")`` at once if another process holds it. The lock goes
    with the process, so a killed holder leaves no stale lock; the file stays. Where ``fcntl``
    is missing (Windows) nothing is locked."""
    from uavtl_cli.errors import BadInputError

    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on the platforms the tests run on
        yield
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+", encoding="utf-8") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            pid = handle.read().strip() or "?"
            raise BadInputError(f"{busy} (pid {pid})") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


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
