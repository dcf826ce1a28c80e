"""The flight logs over MAVLink's log protocol (LOG_REQUEST_LIST / LOG_ENTRY, LOG_REQUEST_DATA / LOG_DATA,
LOG_ERASE, LOG_REQUEST_END), as MAVProxy's `log list` / `log download` and QGroundControl's log download page
use it, over the vehicle's log folder: its flight logs (*.tlog, which MAVExplorer and mavlogdump read, and the
*.npz the launcher's report reads), numbered 1.. by age.

A download is a transfer that the ground-station server advances a few packets at every service period
(`pending(n)`), so that a large log never costs the control loop its deadline; a new request replaces it.
LOG_ERASE removes the logs (only they: the folder's other files, such as the parameter metadata, stay)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

LOG_SUFFIXES = (".tlog", ".npz")
DATA_LEN = 90  # LOG_DATA.data


@dataclass
class Transfer:
    log_id: int
    path: Path
    offset: int
    end: int  # exclusive


class LogFolder:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.transfer: Transfer | None = None
        self.counters = {"lists": 0, "downloads": 0, "bytes_sent": 0, "erased": 0, "bad_requests": 0}

    def logs(self) -> list[Path]:
        """The log files, oldest first (log id = index + 1)."""
        try:
            files = [p for p in self.root.iterdir() if p.is_file() and p.suffix in LOG_SUFFIXES]
        except OSError:
            return []
        return sorted(files, key=lambda p: (p.stat().st_mtime, p.name))

    def entries(self, start: int, end: int) -> list[tuple]:
        """LOG_ENTRY arguments (id, num_logs, last_log_num, time_utc, size) for ids start..end (0xFFFF: all)."""
        self.counters["lists"] += 1
        logs = self.logs()
        n = len(logs)
        lo, hi = max(1, start), min(n, end if end != 0xFFFF else n)
        if n == 0:
            return [(0, 0, 0, 0, 0)]  # the protocol's "no logs" answer
        return [(i, n, n, int(logs[i - 1].stat().st_mtime), logs[i - 1].stat().st_size) for i in range(lo, hi + 1)]

    def request(self, log_id: int, offset: int, count: int) -> bool:
        """Start sending log `log_id` from `offset`, `count` bytes (to its end at most); False: no such log."""
        logs = self.logs()
        if not 1 <= log_id <= len(logs):
            self.counters["bad_requests"] += 1
            self.transfer = None
            return False
        path = logs[log_id - 1]
        size = path.stat().st_size
        self.transfer = Transfer(log_id, path, min(offset, size), min(size, offset + count))
        self.counters["downloads"] += 1
        return True

    def pending(self, max_packets: int) -> list[tuple]:
        """Up to max_packets LOG_DATA argument tuples (id, ofs, count, data) of the transfer in progress; the
        last one of a log may be empty (count 0 at its size: the end, as ArduPilot marks it)."""
        t = self.transfer
        if t is None:
            return []
        try:
            with open(t.path, "rb") as f:
                f.seek(t.offset)
                blob = f.read(min(t.end - t.offset, DATA_LEN * max_packets))
        except OSError:
            self.transfer = None
            return []
        out = []
        for i in range(0, len(blob), DATA_LEN):
            part = blob[i:i + DATA_LEN]
            out.append((t.log_id, t.offset + i, len(part), list(part.ljust(DATA_LEN, b"\0"))))
        t.offset += len(blob)
        self.counters["bytes_sent"] += len(blob)
        if t.offset >= t.end:
            if len(blob) % DATA_LEN == 0 and t.end == t.path.stat().st_size:
                out.append((t.log_id, t.offset, 0, [0] * DATA_LEN))
            self.transfer = None
        return out

    def end(self) -> None:
        self.transfer = None

    def erase(self) -> int:
        n = 0
        for p in self.logs():
            try:
                p.unlink()
                n += 1
            except OSError:
                pass
        self.counters["erased"] += n
        self.transfer = None
        return n
