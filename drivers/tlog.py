"""MAVLink telemetry log (.tlog), the format MAVProxy, mavlogdump.py and MAVExplorer read: for every packet an
8-byte big-endian time stamp in microseconds since the Unix epoch, then the packet's bytes."""
from __future__ import annotations

import struct
import time
from pathlib import Path

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Appends packets of both directions; buffered, flushed every flush_s and on close."""

    def __init__(self, path: Path | str, flush_s: float = 1.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = self.path.open("ab")
        self._flush_s = flush_s
        self._next_flush = time.monotonic() + flush_s
        self.packets = 0

    def write(self, packet: bytes, t_unix_s: float | None = None) -> None:
        t = time.time() if t_unix_s is None else t_unix_s
        self._fh.write(_STAMP.pack(int(t * 1e6)))
        self._fh.write(packet)
        self.packets += 1
        now = time.monotonic()
        if now >= self._next_flush:
            self._fh.flush()
            self._next_flush = now + self._flush_s

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            self._fh.close()
