"""Who the vehicle is and what time it keeps, for AUTOPILOT_VERSION and SYSTEM_TIME.

- flight_sw_version: the installed package's version (major, minor, patch) with FIRMWARE_VERSION_TYPE_OFFICIAL,
  as stations decode it (QGroundControl shows "0.1.0", MAVProxy's `version` prints it);
- flight_custom_version: the first 8 characters of the source tree's git commit when it is a checkout (what
  ArduPilot and PX4 put there), else zeros;
- uid / uid2: a hash of the computer's /etc/machine-id (the hostname without one) and the system id, so a vehicle
  keeps its identity across restarts and two vehicles, or two daemons of different system ids on one
  computer, do not share one;
- SYSTEM_TIME: the wall clock in microseconds since the epoch and the milliseconds since the daemon started."""
from __future__ import annotations

import hashlib
import importlib.metadata
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

FIRMWARE_VERSION_TYPE_OFFICIAL = 255


def _version() -> tuple[int, int, int]:
    try:
        text = importlib.metadata.version("auv-autopilot")
    except importlib.metadata.PackageNotFoundError:
        return (0, 0, 0)
    parts = [int(p) if p.isdigit() else 0 for p in text.split(".")[:3]]
    return tuple((parts + [0, 0, 0])[:3])  # type: ignore[return-value]


def _git_commit() -> bytes:
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return bytes(8)
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=2.0, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return bytes(8)
    return out[:8].encode("ascii").ljust(8, b"\0") if len(out) >= 8 else bytes(8)


def _machine() -> str:
    try:
        return Path("/etc/machine-id").read_text(encoding="ascii").strip() or socket.gethostname()
    except (OSError, UnicodeDecodeError):
        return socket.gethostname()


@dataclass(frozen=True)
class Identity:
    flight_sw_version: int
    custom_version: bytes  # 8 bytes
    uid: int  # uint64
    uid2: bytes  # 18 bytes
    boot_monotonic_s: float

    @classmethod
    def of(cls, system_id: int, boot_monotonic_s: float | None = None) -> Identity:
        major, minor, patch = _version()
        digest = hashlib.sha256(f"auv-autopilot:{_machine()}:{system_id}".encode()).digest()
        return cls(flight_sw_version=(major << 24) | (minor << 16) | (patch << 8) | FIRMWARE_VERSION_TYPE_OFFICIAL,
                   custom_version=_git_commit(), uid=int.from_bytes(digest[:8], "little") or 1,
                   uid2=digest[8:26], boot_monotonic_s=time.monotonic() if boot_monotonic_s is None
                   else boot_monotonic_s)

    def system_time(self, now_monotonic_s: float) -> tuple[int, int]:
        """SYSTEM_TIME arguments: (time_unix_usec, time_boot_ms)."""
        boot_ms = int(max(0.0, now_monotonic_s - self.boot_monotonic_s) * 1000.0) & 0xFFFFFFFF
        return int(time.time() * 1e6), boot_ms
