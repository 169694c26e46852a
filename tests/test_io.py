"""``uavtl_cli.io``: atomic writes and exclusive locks, the two things every writer relies on."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from uavtl_cli.errors import BadInputError
from uavtl_cli.io import atomic_path, atomic_write_text, exclusive_lock


def test_atomic_path_replaces_the_file_only_when_the_writer_finishes(tmp_path):
    target = tmp_path / "sub" / "a.txt"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("the writer failed")
    assert target.read_text() == "old"
    assert sorted(p.name for p in target.parent.iterdir()) == ["a.txt"]  # no temporary left
    with atomic_path(target, suffix=".tmp.png") as tmp:
        assert tmp.parent == target.parent and tmp.name.endswith(".tmp.png")
        tmp.write_text("new")
    assert target.read_text() == "new"


def test_atomic_files_get_the_mode_open_would_give(tmp_path):
    old = os.umask(0o027)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
        (tmp_path / "b.txt").write_text("x")
    finally:
        os.umask(old)
    mode = (tmp_path / "a.txt").stat().st_mode & 0o777
    assert mode == (tmp_path / "b.txt").stat().st_mode & 0o777 == 0o640


_TRY_LOCK = """
import sys
from uavtl_cli.errors import BadInputError
from uavtl_cli.io import exclusive_lock
try:
    with exclusive_lock(sys.argv[1], "busy"):
        print("got it")
except BadInputError as exc:
    print(exc)
"""


def _try_lock_elsewhere(path) -> str:
    out = subprocess.run(
        [sys.executable, "-c", _TRY_LOCK, str(path)], capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


@pytest.mark.slow
def test_exclusive_lock_refuses_a_second_process_and_goes_with_its_holder(tmp_path):
    lock = tmp_path / "x.lock"
    with exclusive_lock(lock, "busy"):
        assert _try_lock_elsewhere(lock) == f"busy (pid {os.getpid()})"
        # one holder, even within one process
        with pytest.raises(BadInputError, match="busy"), exclusive_lock(lock, "busy"):
            pass
    assert _try_lock_elsewhere(lock) == "got it"
    # a holder killed outright leaves the file, not the lock
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\nfrom uavtl_cli.io import exclusive_lock\n"
            "with exclusive_lock(sys.argv[1], 'busy'):\n    print('held', flush=True)\n"
            "    time.sleep(60)",
            str(lock),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout.readline().strip() == "held"
    assert _try_lock_elsewhere(lock) == f"busy (pid {holder.pid})"
    holder.kill()
    holder.wait()
    assert lock.exists() and _try_lock_elsewhere(lock) == "got it"


def test_a_link_or_a_folder_at_the_lock_is_refused_and_left_as_it_was(tmp_path):
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    link = tmp_path / "run.lock"
    link.symlink_to(target)
    with pytest.raises(BadInputError, match="symbolic link"), exclusive_lock(link, "busy"):
        pass
    assert target.read_text() == "keep me" and link.is_symlink()
    folder = tmp_path / "other.lock"
    folder.mkdir()
    refused = pytest.raises(BadInputError, match="cannot use .* as a lock file")
    with refused, exclusive_lock(folder, "busy"):
        pass
    assert folder.is_dir()


def test_atomic_path_over_a_folder_or_under_a_file_is_bad_input(tmp_path):
    (tmp_path / "a.json").mkdir()
    with pytest.raises(BadInputError, match="a folder is in the way"):
        atomic_write_text(tmp_path / "a.json", "x")
    (tmp_path / "f").write_text("a file")
    with pytest.raises(BadInputError, match="cannot write"):
        atomic_write_text(tmp_path / "f" / "sub" / "b.json", "x")
    assert (tmp_path / "a.json").is_dir() and (tmp_path / "f").read_text() == "a file"


def test_a_replaced_file_keeps_its_mode_and_long_names_fit(tmp_path):
    target = tmp_path / "private.json"
    target.write_text("old")
    target.chmod(0o600)
    atomic_write_text(target, "new")
    assert target.read_text() == "new" and target.stat().st_mode & 0o777 == 0o600
    long = tmp_path / ("x" * 250 + ".md")  # the temporary name may not add to it
    atomic_write_text(long, "ok")
    assert long.read_text() == "ok" and sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [target.name, long.name]
    )
