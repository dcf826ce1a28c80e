"""A read-only MAVLink FTP server (https://mavlink.io/en/services/ftp.html) over one folder, the vehicle's log
folder, so MAVProxy's `ftp list` / `ftp get`, MAVSDK's ftp plugin and QGroundControl's file browser can fetch
the flight logs and the parameter metadata file.

Served: ListDirectory, OpenFileRO, ReadFile, BurstReadFile, TerminateSession, ResetSessions, CalcFileCRC32.
Everything that writes (CreateFile, WriteFile, RemoveFile, CreateDirectory, RemoveDirectory, OpenFileWO,
TruncateFile, Rename) is refused with NAK FileProtected: the logs are erased with LOG_ERASE only. A path is
resolved inside the folder; one that leaves it (`..`, a symbolic link out) is FileNotFound. A session is the
number the OpenFileRO request names (MAVProxy chooses its own); they are few (MAX_SESSIONS) and each holds a
file; a request for a session that is not open is InvalidSession.

`handle(payload) -> list[reply payloads]`: pure apart from reading the folder, no socket (the ground-station
server sends the replies); a burst read returns its whole burst (at most BURST_MAX packets)."""
from __future__ import annotations

import struct
import zlib
from pathlib import Path

OP_NONE, OP_TERMINATE, OP_RESET, OP_LIST, OP_OPEN_RO, OP_READ = 0, 1, 2, 3, 4, 5
OP_CREATE, OP_WRITE, OP_REMOVE, OP_MKDIR, OP_RMDIR, OP_OPEN_WO, OP_TRUNCATE, OP_RENAME = 6, 7, 8, 9, 10, 11, 12, 13
OP_CRC32, OP_BURST = 14, 15
ACK, NAK = 128, 129
ERR_FAIL, ERR_INVALID_SIZE, ERR_INVALID_SESSION, ERR_NO_SESSIONS, ERR_EOF = 1, 3, 4, 5, 6
ERR_UNKNOWN, ERR_PROTECTED, ERR_NOT_FOUND = 7, 9, 10
WRITES = frozenset({OP_CREATE, OP_WRITE, OP_REMOVE, OP_MKDIR, OP_RMDIR, OP_OPEN_WO, OP_TRUNCATE, OP_RENAME})
HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, padding, offset
DATA_MAX = 239
PAYLOAD = 251
MAX_SESSIONS = 4
BURST_MAX = 32  # packets in one burst reply (7.6 kB: encoding more would cost the control loop its deadline;
# the station asks for the next burst where this one ended)


def _payload(seq: int, session: int, opcode: int, req: int, offset: int, data: bytes = b"",
             burst_complete: int = 0) -> list[int]:
    raw = HEADER.pack(seq & 0xFFFF, session, opcode, len(data), req, burst_complete, 0, offset) + data
    return list(raw.ljust(PAYLOAD, b"\0"))


class FtpServer:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.sessions: dict[int, Path] = {}
        self.counters = {"requests": 0, "naks": 0, "refused_writes": 0, "bytes_read": 0}

    def _resolve(self, raw: bytes) -> Path | None:
        """A request's path inside the root (None if it leaves it or does not exist)."""
        text = raw.split(b"\0", 1)[0].decode("utf-8", "replace").strip()
        for prefix in ("@ROOT", "@SYS"):  # ArduPilot's / PX4's virtual roots: the same folder here
            text = text.removeprefix(prefix)
        try:
            root = self.root.resolve()
            p = (root / text.lstrip("/")).resolve()
            if p != root and root not in p.parents:
                return None
            return p if p.exists() else None
        except (OSError, ValueError):  # a name the file system refuses (too long, a NUL byte ...)
            return None

    def handle(self, payload: bytes | list[int]) -> list[list[int]]:
        """Reply payloads for one request payload (module docstring)."""
        raw = bytes(payload).ljust(PAYLOAD, b"\0")
        seq, session, op, size, _req, _burst, _pad, offset = HEADER.unpack_from(raw)
        data = raw[HEADER.size:HEADER.size + min(size, DATA_MAX)]
        self.counters["requests"] += 1
        reply_seq = seq + 1

        def nak(code: int) -> list[list[int]]:
            self.counters["naks"] += 1
            return [_payload(reply_seq, session, NAK, op, 0, bytes([code]))]

        if op in WRITES:
            self.counters["refused_writes"] += 1
            return nak(ERR_PROTECTED)
        if op == OP_RESET:
            self.sessions.clear()
            return [_payload(reply_seq, 0, ACK, op, 0)]
        if op == OP_TERMINATE:
            if self.sessions.pop(session, None) is None:
                return nak(ERR_INVALID_SESSION)
            return [_payload(reply_seq, session, ACK, op, 0)]
        if op == OP_LIST:
            return self._list(reply_seq, session, op, offset, data, nak)
        if op in (OP_OPEN_RO, OP_CRC32):
            p = self._resolve(data)
            if p is None or not p.is_file():
                return nak(ERR_NOT_FOUND)
            if op == OP_CRC32:
                return [_payload(reply_seq, session, ACK, op, 0, struct.pack("<I", zlib.crc32(p.read_bytes())))]
            # the session is the one the request names (MAVProxy picks its own numbers, and drops a reply for
            # another); re-opening it replaces its file
            if session not in self.sessions and len(self.sessions) >= MAX_SESSIONS:
                return nak(ERR_NO_SESSIONS)
            self.sessions[session] = p
            return [_payload(reply_seq, session, ACK, op, 0, struct.pack("<I", p.stat().st_size))]
        if op in (OP_READ, OP_BURST):
            p = self.sessions.get(session)
            if p is None:
                return nak(ERR_INVALID_SESSION)
            want = max(1, min(size or DATA_MAX, DATA_MAX)) if op == OP_READ else DATA_MAX * BURST_MAX
            try:
                with open(p, "rb") as f:
                    f.seek(offset)
                    blob = f.read(want)
            except OSError:
                return nak(ERR_FAIL)
            if not blob:
                return nak(ERR_EOF)
            self.counters["bytes_read"] += len(blob)
            if op == OP_READ:
                return [_payload(reply_seq, session, ACK, op, offset, blob)]
            parts = [blob[i:i + DATA_MAX] for i in range(0, len(blob), DATA_MAX)]
            return [_payload(reply_seq + k, session, ACK, op, offset + k * DATA_MAX, part,
                             burst_complete=int(k == len(parts) - 1)) for k, part in enumerate(parts)]
        if op == OP_NONE:
            return [_payload(reply_seq, session, ACK, op, 0)]
        return nak(ERR_UNKNOWN)

    def _list(self, reply_seq: int, session: int, op: int, offset: int, data: bytes, nak) -> list[list[int]]:
        p = self._resolve(data) if data.strip(b"\0") else self.root.resolve()
        if p is None or not p.is_dir():
            return nak(ERR_NOT_FOUND)
        entries = []
        for child in sorted(p.iterdir()):
            if child.is_dir():
                entries.append(f"D{child.name}".encode() + b"\0")
            elif child.is_file():
                entries.append(f"F{child.name}\t{child.stat().st_size}".encode() + b"\0")
        if offset >= len(entries):
            return nak(ERR_EOF)
        out = b""
        for e in entries[offset:]:
            if len(out) + len(e) > DATA_MAX:
                break
            out += e
        return [_payload(reply_seq, session, ACK, op, offset, out)]
