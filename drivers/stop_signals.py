"""SIGINT and SIGTERM as a request to stop, for a process main that has outputs to write on its way out.

Held from before the loop starts until the last output is written: a signal inside the block only records the
request (the loop polls `requested`), so a stop never lands between the end of the loop and the writes. With the
default handlers back in place before the writes, a SIGTERM sent just as a run ended by itself killed the
simulator before its truth log was written (tests/test_gcs_raw.py, a CI run: the mission done, the run folder
without truth.npz).
"""
from __future__ import annotations

import signal
from types import FrameType, TracebackType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """A context manager: installs the recording handlers on entry and puts the previous ones back on exit."""

    def __init__(self) -> None:
        self.signal: int | None = None  # the first stop signal received
        self._old: dict[int, object] = {}

    @property
    def requested(self) -> bool:
        return self.signal is not None

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        if self.signal is None:
            self.signal = signum

    def __enter__(self) -> StopSignals:
        self._old = {s: signal.signal(s, self._on_signal) for s in STOP_SIGNALS}
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)  # type: ignore[arg-type]  # what signal.signal returned
        self._old = {}
