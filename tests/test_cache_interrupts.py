"""HDF5 city-map cache (docs/model.md, section 5): atomic writes, and real SIGKILL/SIGINT of
``uavtl build-city``.

The SIGKILL/SIGINT tests start a real ``uavtl build-city`` subprocess; whatever happens, the map
that was already written stays intact and no temporary file is left behind for long.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import pytest

from tests.cache_helpers import (
    SLOW_YAML,
    SMALL_YAML,
    temporaries,
    wait_for,
)
from tests.cli_helpers import cli_env
from uavtl_cli.config.scenario import config_hash, load_scenario, with_overrides
from uavtl_cli.errors import CacheError
from uavtl_cli.maps.builder import BANDS, build_city_map
from uavtl_cli.maps.cache import (
    ensure_city_map,
    read_city_map,
    remove_stale_temporaries,
    write_city_map,
)

# ----------------------------------------------------------------------------- atomicity


class _Boom(KeyboardInterrupt):
    pass


@pytest.mark.parametrize("target", ["create_group", "create_dataset", "replace"])
def test_failed_write_keeps_old_file(target, map_file, small_cfg, monkeypatch):
    """A write that fails midway (after the temporary exists) leaves the old file untouched."""
    old = map_file.read_bytes()
    folder = map_file.parent
    seen_tmp: list[list[Path]] = []
    cfg2 = with_overrides(small_cfg, {"map.samples": 100})
    new_city = build_city_map(cfg2, BANDS)

    if target == "replace":

        def boom(*args, **kwargs):
            seen_tmp.append(temporaries(folder))
            raise OSError(28, "No space left on device")

        monkeypatch.setattr(os, "replace", boom)
        expected = OSError
    else:
        original = getattr(h5py.Group, target)
        calls = [0]

        def boom(self, *args, **kwargs):
            calls[0] += 1
            if calls[0] == 2:  # one group/dataset written, then "Ctrl-C"
                seen_tmp.append(temporaries(folder))
                raise _Boom()
            return original(self, *args, **kwargs)

        monkeypatch.setattr(h5py.Group, target, boom)
        expected = _Boom

    with pytest.raises(expected):
        write_city_map(new_city, map_file)
    monkeypatch.undo()
    assert seen_tmp and len(seen_tmp[0]) == 1, "the failure did not happen mid-write"
    assert seen_tmp[0][0].name.startswith(f".{map_file.name}.tmp-")
    assert map_file.read_bytes() == old
    assert temporaries(folder) == []
    assert read_city_map(map_file, small_cfg).config_sha256 == config_hash(small_cfg)


def test_failed_first_write_leaves_nothing(tmp_path, small_city, monkeypatch):
    path = tmp_path / "fresh.h5"
    original = h5py.Group.create_dataset

    def boom(self, name, *args, **kwargs):
        if "mmwave" in self.name:
            raise _Boom()
        return original(self, name, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "create_dataset", boom)
    with pytest.raises(_Boom):
        write_city_map(small_city, path)
    assert list(tmp_path.iterdir()) == []


def test_unwritable_folder_is_cache_error(tmp_path, small_city):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(CacheError):
        write_city_map(small_city, blocker / "city.h5")


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_remove_stale_temporaries(tmp_path):
    path = tmp_path / "city.h5"
    path.write_bytes(b"final")
    dead = _dead_pid()
    sleeper = subprocess.Popen(["sleep", "30"])
    try:
        stale = tmp_path / f".city.h5.tmp-{dead}"
        alive = tmp_path / f".city.h5.tmp-{sleeper.pid}"
        mine = tmp_path / f".city.h5.tmp-{os.getpid()}"
        odd = tmp_path / ".city.h5.tmp-notapid"
        other_map = tmp_path / f".other.h5.tmp-{dead}"
        for p in (stale, alive, mine, odd, other_map):
            p.write_bytes(b"partial")
        remove_stale_temporaries(path)
        assert not stale.exists()
        assert alive.exists() and mine.exists() and odd.exists() and other_map.exists()
        assert path.read_bytes() == b"final"
        remove_stale_temporaries(tmp_path / "nofolder" / "city.h5")  # no error
    finally:
        sleeper.kill()
        sleeper.wait()


def test_ensure_removes_stale_temporaries(map_file, small_cfg):
    stale = map_file.parent / f".{map_file.name}.tmp-{_dead_pid()}"
    stale.write_bytes(b"partial")
    assert ensure_city_map(small_cfg, map_file, list(BANDS))[1] == "reused"
    assert not stale.exists()


# ----------------------------------------------------------------------------- real interruptions

# Runs `uavtl build-city ...` in a subprocess with an optional hook: "slow-write" slows every HDF5
# dataset write so that a signal can land while the temporary file is half written (a small city
# writes in milliseconds); "mark-kernel" touches a marker file when a Monte Carlo kernel call
# starts; "mark-start" touches it when the build begins (past the imports); "swallow-sigint"
# sends the process a SIGINT as the build begins and drops the KeyboardInterrupt, as ctypes does
# with an exception raised in one of llvmlite's callbacks while Numba compiles.
HOOKED_CLI = textwrap.dedent("""\
    import os, pathlib, signal, sys, time
    hook = os.environ.get("UAVTL_TEST_HOOK", "")
    marker = pathlib.Path(os.environ.get("UAVTL_TEST_MARKER", os.devnull))
    if hook == "slow-write":
        import h5py
        _create = h5py.Group.create_dataset
        def _slow(self, *args, **kwargs):
            time.sleep(0.15)
            return _create(self, *args, **kwargs)
        h5py.Group.create_dataset = _slow
    elif hook == "mark-kernel":  # from the 2nd call on: the kernel is compiled by then
        import uavtl_cli.maps.kernel as kernel
        _kernel, _calls = kernel.outage_kernel, []
        def _marked(*args, **kwargs):
            if _calls:
                marker.touch()
            _calls.append(1)
            return _kernel(*args, **kwargs)
        kernel.outage_kernel = _marked
    elif hook in ("mark-start", "swallow-sigint"):
        import uavtl_cli.maps.builder as builder
        _generate = builder.generate_buildings
        def _started(*args, **kwargs):
            marker.touch()
            if hook == "swallow-sigint":
                try:
                    os.kill(os.getpid(), signal.SIGINT)
                    time.sleep(0.5)
                except KeyboardInterrupt:
                    pass  # "Exception ignored on calling ctypes callback function"
            return _generate(*args, **kwargs)
        builder.generate_buildings = _started
    from uavtl_cli.cli.main import main
    sys.argv = ["uavtl", *sys.argv[1:]]
    main()
    """)


@pytest.fixture
def existing(tmp_path, small_city):
    """A valid map at the output path, and its bytes."""
    out = tmp_path / "out" / "city.h5"
    write_city_map(small_city, out)
    return out, out.read_bytes()


def _start(tmp_path: Path, scenario: str, out: Path, hook: str | None = None) -> subprocess.Popen:
    yml = tmp_path / "scenario.yaml"
    yml.write_text(scenario)
    env = cli_env(tmp_path / "work")
    if hook:
        script = tmp_path / "hooked_cli.py"
        script.write_text(HOOKED_CLI)
        head = [sys.executable, str(script)]
        env.update(UAVTL_TEST_HOOK=hook, UAVTL_TEST_MARKER=str(tmp_path / "marker"))
    else:
        head = [sys.executable, "-m", "uavtl_cli"]
    cmd = [*head, "build-city", "--scenario", str(yml), "--out", str(out), "--force", "--quiet"]
    return subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path
    )


def _signal_and_wait(proc: subprocess.Popen, sig: int, ready, timeout: float) -> str:
    """Wait until ``ready()`` (or ``timeout``), send ``sig`` to the live build, return stderr."""
    try:
        wait_for(ready, timeout, proc)
        assert proc.poll() is None, "the build finished before the signal; enlarge the city"
        proc.send_signal(sig)
        return proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _check_old_file(out: Path, old: bytes, small_cfg) -> None:
    assert out.read_bytes() == old
    assert read_city_map(out, small_cfg).config_sha256 == config_hash(small_cfg)


def test_sigkill_during_build_keeps_old_file(tmp_path, existing, small_cfg):
    """A real `uavtl build-city --force` of a slow city, killed after ~1.5 s."""
    out, old = existing
    proc = _start(tmp_path, SLOW_YAML, out)
    _signal_and_wait(proc, signal.SIGKILL, lambda: bool(temporaries(out.parent)), 1.5)
    assert proc.returncode == -signal.SIGKILL
    _check_old_file(out, old, small_cfg)
    remove_stale_temporaries(out)
    assert temporaries(out.parent) == []
    _check_old_file(out, old, small_cfg)


@pytest.mark.slow
def test_sigkill_during_write_keeps_old_file(tmp_path, existing, small_cfg):
    out, old = existing
    proc = _start(tmp_path, SMALL_YAML, out, hook="slow-write")

    def half_written() -> bool:
        return bool(temporaries(out.parent)) and time.sleep(0.4) is None

    _signal_and_wait(proc, signal.SIGKILL, half_written, 60)
    assert proc.returncode == -signal.SIGKILL
    _check_old_file(out, old, small_cfg)
    # the killed build's temporary is left behind; its pid is gone, so it is stale
    assert [p.name for p in temporaries(out.parent)] == [f".{out.name}.tmp-{proc.pid}"]
    remove_stale_temporaries(out)
    assert temporaries(out.parent) == []
    _check_old_file(out, old, small_cfg)


@pytest.mark.slow
def test_sigint_during_write_is_one_line_error(tmp_path, existing, small_cfg):
    out, old = existing
    proc = _start(tmp_path, SMALL_YAML, out, hook="slow-write")

    def half_written() -> bool:
        return bool(temporaries(out.parent)) and time.sleep(0.4) is None

    stderr = _signal_and_wait(proc, signal.SIGINT, half_written, 60)
    assert proc.returncode == 130
    # click prints an empty line to stderr before its Abort (see test_cli.py); ignore it here
    assert [ln for ln in stderr.splitlines() if ln.strip()] == ["error: interrupted"], stderr
    assert "Traceback" not in stderr
    assert temporaries(out.parent) == []
    _check_old_file(out, old, small_cfg)


@pytest.mark.slow
def test_sigint_during_build_keeps_old_file(tmp_path, existing, small_cfg):
    """A real `uavtl build-city --force`, SIGINT ~1 s after the build began (the first kernel
    compiles then): however the process ends, the old file is intact and no temporary remains
    (the exact message is checked below). The wait starts once the build has begun: a SIGINT
    during the interpreter's imports ends any Python program with its own traceback."""
    out, old = existing
    marker = tmp_path / "marker"
    proc = _start(tmp_path, SLOW_YAML, out, hook="mark-start")

    def begun_a_second_ago() -> bool:
        return marker.exists() and time.sleep(1.0) is None

    stderr = _signal_and_wait(proc, signal.SIGINT, begun_a_second_ago, 60)
    # 130, or killed by SIGINT (-2; a shell shows 130 for both): under `python -m`, as here, a
    # KeyboardInterrupt that once left an exec() of source text (Numba compiles that way) makes
    # CPython end the process with SIGINT after the CLI's clean exit (the `uavtl` script: 130)
    assert proc.returncode in (130, -signal.SIGINT), stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]  # the blank line: see test_cli.py
    assert lines == ["error: interrupted"], stderr
    assert temporaries(out.parent) == []
    _check_old_file(out, old, small_cfg)


@pytest.mark.slow
def test_swallowed_sigint_still_ends_the_build(tmp_path, existing, small_cfg):
    """A Ctrl-C whose KeyboardInterrupt library code drops (Numba's compiler, through ctypes)
    must not let the build run on and replace the map: it ends as interrupted before the
    temporary replaces the old file (before the fix: exit 0 and the new map in place)."""
    out, old = existing
    proc = _start(tmp_path, SMALL_YAML, out, hook="swallow-sigint")
    _, stderr = proc.communicate(timeout=120)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]  # the blank line: see test_cli.py
    assert (proc.returncode, lines) == (130, ["error: interrupted"]), stderr
    assert temporaries(out.parent) == []
    _check_old_file(out, old, small_cfg)


@pytest.mark.slow
def test_sigint_during_kernel_is_one_line_error(tmp_path, existing, small_cfg):
    out, old = existing
    marker = tmp_path / "marker"
    proc = _start(tmp_path, SLOW_YAML, out, hook="mark-kernel")

    def in_kernel() -> bool:
        return marker.exists() and time.sleep(0.3) is None

    stderr = _signal_and_wait(proc, signal.SIGINT, in_kernel, 60)
    _check_old_file(out, old, small_cfg)
    assert temporaries(out.parent) == []
    lines = [ln for ln in stderr.splitlines() if ln.strip()]  # the blank line: see test_cli.py
    assert (proc.returncode, lines) == (130, ["error: interrupted"]), stderr


@pytest.mark.slow
def test_killed_build_then_normal_build_succeeds(tmp_path, existing, small_cfg):
    """After a SIGKILL mid-write, the next build removes the stale temporary and reuses the file."""
    out, old = existing
    proc = _start(tmp_path, SMALL_YAML, out, hook="slow-write")
    _signal_and_wait(proc, signal.SIGKILL, lambda: bool(temporaries(out.parent)), 60)
    assert len(temporaries(out.parent)) == 1
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "uavtl_cli",
            "build-city",
            "--scenario",
            str(tmp_path / "scenario.yaml"),
            "--out",
            str(out),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        env=cli_env(tmp_path / "work"),
        cwd=tmp_path,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    # SMALL_YAML has the map config of small_cfg (only name/description differ): the old file,
    # untouched by the killed build, is reused and the dead build's temporary is removed.
    assert "reused" in res.stdout, res.stdout
    assert temporaries(out.parent) == []
    assert out.read_bytes() == old
    read_city_map(out, load_scenario(path=tmp_path / "scenario.yaml"), bands=list(BANDS))
