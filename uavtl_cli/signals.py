"""Ctrl-C around compiled kernels, and a Ctrl-C that library code swallows.

A SIGINT that arrives while a Numba kernel runs can crash the interpreter when the kernel
returns (a pending exception meets a returned tuple of arrays). ``deferred_sigint`` records the
signal instead and raises ``KeyboardInterrupt`` once the kernel has returned.

A SIGINT that arrives while Numba compiles runs Python's handler inside one of llvmlite's ctypes
callbacks, and ctypes prints and drops any exception raised there ("Exception ignored on calling
ctypes callback function"): the ``KeyboardInterrupt`` is lost and the command would run on to
the end and exit 0 (seen with ``uavtl build-city``, which then replaced the map the user meant
to keep). ``remembered_sigint`` (the CLI's handler) also notes every SIGINT, so
``raise_if_interrupted`` at the points that commit work (before a map's ``os.replace``, between
training episodes) and the CLI's exit still end the command as interrupted.
"""

from __future__ import annotations

import signal
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

_noted: list[int] = []


def quiet_early_ctrl_c() -> None:
    """In the ``uavtl`` script only: an uncaught Ctrl-C prints the CLI's one line, not Python's
    traceback. The script imports this package (NumPy and Gymnasium, about a second) before the
    CLI's handlers exist; a Ctrl-C in that second used to end with a traceback. The same holds
    for ``python -m uavtl_cli``. Any other program that imports the package keeps its own
    ``sys.excepthook``."""
    if not _started_as_the_cli(sys.argv, getattr(sys, "orig_argv", [])):
        return
    previous = sys.excepthook

    def hook(kind, value, tb):
        if issubclass(kind, KeyboardInterrupt):
            sys.stderr.write("error: interrupted\n")
        else:
            previous(kind, value, tb)

    sys.excepthook = hook


def _started_as_the_cli(argv: list[str], orig_argv: list[str]) -> bool:
    """The ``uavtl`` script, or ``python -m uavtl_cli``: while ``-m`` imports the package,
    ``sys.argv[0]`` is ``"-m"`` and only ``sys.orig_argv`` names the module."""
    if argv and Path(argv[0]).stem == "uavtl":
        return True
    if not argv or argv[0] != "-m":
        return False
    for i, arg in enumerate(orig_argv):
        if arg == "-m":
            return orig_argv[i + 1 : i + 2] == ["uavtl_cli"]
        if arg.startswith("-m"):  # python -muavtl_cli
            return arg[2:] == "uavtl_cli"
    return False


def _note_and_raise(signum, frame):
    _noted.append(signum)
    raise KeyboardInterrupt


def interrupted() -> bool:
    """Whether a SIGINT reached ``remembered_sigint``'s handler (raised or swallowed since)."""
    return bool(_noted)


def raise_if_interrupted() -> None:
    """Raise ``KeyboardInterrupt`` if a noted SIGINT may have been swallowed. A no-op outside
    ``remembered_sigint``, so library callers (a notebook that caught a Ctrl-C and goes on) are
    never interrupted twice."""
    if _noted:
        raise KeyboardInterrupt


@contextmanager
def remembered_sigint():
    """For the CLI process: Ctrl-C raises ``KeyboardInterrupt`` as usual and is also noted (see
    the module docstring). Off the main thread, or where SIGINT is ignored, nothing changes."""
    off_main = threading.current_thread() is not threading.main_thread()
    if off_main or signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        yield
        return
    previous = signal.signal(signal.SIGINT, _note_and_raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _noted.clear()


@contextmanager
def deferred_sigint():
    """Hold SIGINT until the block ends, then raise KeyboardInterrupt if one came. A process
    that ignores SIGINT (a background job of a non-interactive shell) keeps ignoring it."""
    off_main = threading.current_thread() is not threading.main_thread()
    if off_main or signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        yield
        return
    received: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if received:
        if previous is _note_and_raise:
            _noted.extend(received)
        raise KeyboardInterrupt
