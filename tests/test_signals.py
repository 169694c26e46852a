"""deferred_sigint: a SIGINT inside the block is raised after it, and an ignored one stays
ignored."""

import os
import signal
import time

import pytest

from uavtl_cli.signals import deferred_sigint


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
