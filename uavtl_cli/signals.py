"""Ctrl-C around compiled kernels.

A SIGINT that arrives while a Numba kernel runs can crash the interpreter when the kernel
returns (a pending exception meets a returned tuple of arrays). ``deferred_sigint`` records the
signal instead and raises ``KeyboardInterrupt`` once the kernel has returned.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager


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
        raise KeyboardInterrupt
