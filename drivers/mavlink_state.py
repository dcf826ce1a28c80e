"""What the project keeps about a pymavlink link, in one object the link owns: its counters (bad packets,
receive errors, the last bad packet's reason), the messages parsed but not yet returned, the dialect module
and the packet encoder. `link_state(link)` is the link's (created on first use for a link this package did
not open). The receive and send fast paths (drivers.mavlink_rx, drivers.mavlink_tx) keep their state here and
nowhere else on the mavfile."""
from __future__ import annotations

import collections
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

# MAVLink 2 must be selected before pymavlink.mavutil picks its protocol version.
os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402

mcrf4xx: Callable[[bytes, int], int] | None
try:  # a pymavlink dependency, declared by this project too; without it the paths fall back to pymavlink's
    from fastcrc.crc16 import mcrf4xx
except Exception:  # pragma: no cover
    mcrf4xx = None

DATAGRAM = (mavutil.mavudp, mavutil.mavmcast)


@dataclass
class LinkState:
    """The counters and caches of one link (see the module docstring)."""

    dialect: Any  # the generated dialect module the link decodes with
    bad_packets: int = 0  # junk, truncated packets, bad CRCs, bad signatures: skipped and counted
    recv_errors: int = 0  # socket errors on receive (each ends that drain)
    last_bad: str = ""  # why the last bad packet or error was bad
    pending: collections.deque[Any] = field(default_factory=collections.deque)  # parsed, not yet returned
    encoder: Any = None  # its drivers.mavlink_tx.PacketEncoder, made on first use


def link_state(link: mavutil.mavfile) -> LinkState:
    """The link's state; a link opened elsewhere (a plain mavutil connection) gets one on first use."""
    st = link.__dict__.get("auv")
    if st is None:
        st = link.auv = LinkState(mavutil.mavlink)
    return st


def dialect_of(link: mavutil.mavfile) -> Any:
    return link_state(link).dialect
