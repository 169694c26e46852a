"""Test-session setup shared by every test module."""

from __future__ import annotations

import signal

# A shell that starts a job in the background without job control (`nohup cmd &`, a CI runner's
# script) sets SIGINT to "ignore", and every child inherits that: the tests that press Ctrl-C on
# a real `uavtl` process (or on this one) would then see nothing happen. Restoring Python's
# handler here gives the children the default disposition again (exec resets a handled signal).
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
