"""The process mains' stop signals: inside the block a SIGTERM or SIGINT only records the request (so the
outputs written after the loop cannot be lost to it); on exit the previous handlers are back."""
from __future__ import annotations

import os
import signal

from drivers.stop_signals import StopSignals


def test_a_signal_inside_the_block_is_recorded_not_fatal_and_the_old_handlers_come_back():
    seen: list[int] = []

    def before(signum, _frame):
        seen.append(signum)

    old = signal.signal(signal.SIGTERM, before)
    try:
        with StopSignals() as stop:
            assert not stop.requested and stop.signal is None
            os.kill(os.getpid(), signal.SIGTERM)  # handled at the next bytecode boundary, in this thread
            assert stop.requested and stop.signal == signal.SIGTERM
            os.kill(os.getpid(), signal.SIGINT)  # a second one keeps the first on record, and raises nothing
            assert stop.signal == signal.SIGTERM
            assert seen == []  # the handler from before did not run inside the block
        assert signal.getsignal(signal.SIGTERM) is before
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        os.kill(os.getpid(), signal.SIGTERM)
        assert seen == [signal.SIGTERM]  # after the block: the old handler again
    finally:
        signal.signal(signal.SIGTERM, old)
