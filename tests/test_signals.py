"""deferred_sigint: a SIGINT inside the block is raised after it, and an ignored one stays
ignored. remembered_sigint: a SIGINT whose KeyboardInterrupt was swallowed is still raised by
raise_if_interrupted, inside the CLI's block only."""

import contextlib
import os
import signal
import subprocess
import sys
import time

import pytest

from uavtl_cli.signals import (
    deferred_sigint,
    interrupted,
    raise_if_interrupted,
    remembered_sigint,
)


def _send_sigint_and_wait() -> None:
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.05)  # the handler runs between bytecodes, inside the block


def test_a_sigint_inside_the_block_is_raised_after_it():
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    finished = False
    try:
        with pytest.raises(KeyboardInterrupt), deferred_sigint():
            _send_sigint_and_wait()
            finished = True
        assert finished, "the block was interrupted instead of running to its end"
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, previous)


def test_an_ignored_sigint_stays_ignored():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with deferred_sigint():
            _send_sigint_and_wait()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


def _swallow_a_sigint() -> None:
    """What ctypes does with an exception raised in a callback: print it and go on."""
    with contextlib.suppress(KeyboardInterrupt):
        _send_sigint_and_wait()


@pytest.fixture
def default_handler():
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_a_remembered_sigint_raises_as_usual(default_handler):
    with remembered_sigint():
        with pytest.raises(KeyboardInterrupt):
            _send_sigint_and_wait()
        assert interrupted()
    assert not interrupted()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_swallowed_sigint_is_raised_at_the_next_check(default_handler):
    with remembered_sigint():
        raise_if_interrupted()  # nothing noted yet
        _swallow_a_sigint()
        with pytest.raises(KeyboardInterrupt):
            raise_if_interrupted()
    raise_if_interrupted()  # the block's end forgets it


def test_outside_the_cli_block_nothing_is_noted(default_handler):
    _swallow_a_sigint()
    assert not interrupted()
    raise_if_interrupted()  # a library caller that caught its Ctrl-C goes on undisturbed


def test_a_deferred_sigint_inside_the_cli_block_is_noted(default_handler):
    with remembered_sigint():
        with pytest.raises(KeyboardInterrupt), deferred_sigint():
            _send_sigint_and_wait()
        assert interrupted()


def test_an_ignored_sigint_stays_ignored_by_the_cli_block():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with remembered_sigint():
            _send_sigint_and_wait()
            assert not interrupted()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize(
    ("argv0", "orig_argv", "one_line"),
    [
        ("/venv/bin/uavtl", None, True),
        ("/bin/other", None, False),
        ("-m", ["python", "-m", "uavtl_cli", "train"], True),
        ("-m", ["python", "-muavtl_cli"], True),
        ("-m", ["python", "-m", "pytest", "uavtl_cli"], False),
    ],
)
def test_an_early_ctrl_c_in_the_cli_is_one_line(argv0, orig_argv, one_line):
    """A Ctrl-C while the `uavtl` script (or `python -m uavtl_cli`, whose argv[0] is "-m" while
    the package is imported) still imports the package, before the CLI's handlers: the CLI
    prints its line; any other program keeps Python's traceback."""
    fake_orig = "" if orig_argv is None else f"sys.orig_argv = {orig_argv!r}; "
    src = (
        f"import sys; sys.argv[0] = {argv0!r}; {fake_orig}import uavtl_cli; raise KeyboardInterrupt"
    )
    res = subprocess.run([sys.executable, "-c", src], capture_output=True, text=True, timeout=120)
    assert res.returncode == -signal.SIGINT  # CPython's exit for an uncaught Ctrl-C
    if one_line:
        assert res.stderr == "error: interrupted\n"
    else:
        assert "Traceback" in res.stderr and res.stderr.rstrip().endswith("KeyboardInterrupt")
