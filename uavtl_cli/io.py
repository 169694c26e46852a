"""Files that other processes may read or write at the same time: atomic writes (a temporary
file in the same folder, then ``os.replace``) and exclusive locks."""

from __future__ import annotations

import os
import re
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from uavtl_cli.errors import BadInputError


@contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer (text, ``torch.save``, ``savefig``); once
    the block ends it is synced to disk and renamed over ``path``, so readers see the old file
    or the new one, never a partial one. On an exception it is removed and ``path`` kept.
    ``suffix`` keeps a format that a writer infers from the name (``.tmp.png``)."""
    path = Path(path)
    if path.is_dir():
        raise BadInputError(f"cannot write {path}: a folder is in the way")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _new_file_beside(path, suffix)
    except OSError as exc:  # a file where a folder goes, no permission, a full disk
        raise BadInputError(f"cannot write {path} ({exc.strerror or exc})") from None
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDWR)  # RDWR: fsync needs write access on some systems
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _new_file_beside(path: Path, suffix: str) -> Path:
    """A new empty file ``.NAME.RANDOM SUFFIX`` next to ``path``, with the mode of the file it
    replaces, or else the one open() would give (the umask's; mkstemp's 0600 would hide
    results from the user's group)."""
    stem = path.name if len(path.name) <= 200 else "uavtl"  # the file system's 255 is for both
    while True:
        tmp = path.parent / f".{stem}.{secrets.token_hex(4)}{suffix}"
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:  # pragma: no cover - a 32-bit name drawn twice
            continue
        if path.is_file():
            os.chmod(tmp, path.stat().st_mode & 0o7777)
        return tmp


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` atomically (``atomic_path``)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="")
    return path


def file_in_the_way(folder: Path) -> Path | None:
    """The nearest existing ``folder`` or parent of it when that is a file, not a folder (so
    ``folder`` cannot be made); None when the way is clear."""
    nearest = next((p for p in (folder, *folder.parents) if p.exists()), None)
    return nearest if nearest is not None and not nearest.is_dir() else None


@contextmanager
def exclusive_lock(path: str | Path, busy: str) -> Iterator[None]:
    """Hold an advisory lock on ``path`` (created, holding the holder's pid) or raise
    ``BadInputError(busy + " (pid N)")`` at once if another process holds it. The lock goes
    with the process, so a killed holder leaves no stale lock; the file stays. Where ``fcntl``
    is missing (Windows) nothing is locked."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on the platforms the tests run on
        yield
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:  # O_NOFOLLOW: a link planted at the lock's name must not get the pid written through it
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
    except OSError as exc:
        what = "a symbolic link" if path.is_symlink() else exc.strerror
        raise BadInputError(f"cannot use {path} as a lock file: {what}; remove it") from None
    with os.fdopen(fd, "r+", encoding="utf-8") as handle:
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
