"""MAVLink 2 links for the simulator, the autopilot and the ground-station side: open them, and the ports.

- `open_link(url, source_system=..., source_component=...)` opens a pymavlink `mavfile` on udpin:, udpout:,
  tcpin: or tcp: with the project dialect and MAVLink 2 forced. Hosts must be loopback unless
  `allow_remote=True`. The link owns a `LinkState` (drivers.mavlink_state: its counters and caches).
- Receiving (drivers.mavlink_rx, re-exported here): `drain(link)` returns every message pending now without
  blocking; bad bytes (junk, a truncated packet, a wrong CRC, a bad signature) never raise: they are skipped
  and counted in `link_state(link).bad_packets`. On datagram links a partial packet left at the end of a
  datagram is dropped (and counted), so it cannot swallow the start of the next, good, datagram.
  `drain_fields(link, FieldReader(link, {type: fields}))` is drain for a receiver that wants a few fields of a
  few types: those come back as (type, values) tuples unpacked straight from the datagram (same checks,
  counters and values as drain's message objects), everything else as (None, message object).
- Sending (drivers.mavlink_tx, re-exported here): `send(link, msg)` is pymavlink's own path; `send_fast` packs
  with a cached per-type header and writes straight to the socket; `send_many` packs several messages into one
  datagram (one system call per simulation step); `packet_encoder(link)` has the `<name>_encode` methods of
  `link.mav`, each returning the finished packet without a message object, and `write(link, buf)` sends such
  bytes. All produce pymavlink's bytes (same seq numbering).
"""
from __future__ import annotations

import ipaddress
import socket
from typing import Any

from drivers.mavlink_dialect import dialect_name, load_dialect
from drivers.mavlink_rx import FieldReader, drain, drain_fields
from drivers.mavlink_state import DATAGRAM as _DATAGRAM
from drivers.mavlink_state import LinkState, link_state, mavutil
from drivers.mavlink_tx import PacketEncoder, pack_fast, packet_encoder, send, send_fast, send_many, write

__all__ = ["FieldReader", "LinkState", "PacketEncoder", "bound_port", "drain", "drain_fields", "free_tcp_port",
           "free_udp_port", "link_state", "open_link", "pack_fast", "packet_encoder", "parse_url", "send",
           "send_fast", "send_many", "write"]

SCHEMES = ("udpin", "udpout", "tcpin", "tcp")


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def parse_url(url: str) -> tuple[str, str, int]:
    """'udpin:127.0.0.1:14550' -> ('udpin', '127.0.0.1', 14550). ValueError on anything else."""
    parts = url.split(":")
    if len(parts) != 3 or parts[0] not in SCHEMES:
        raise ValueError(f"MAVLink URL {url!r}: expected <{'|'.join(SCHEMES)}>:<host>:<port>")
    scheme, host, port_s = parts
    try:
        port = int(port_s)
    except ValueError:
        raise ValueError(f"MAVLink URL {url!r}: port {port_s!r} is not an integer") from None
    if not 0 <= port <= 65535 or (port == 0 and scheme not in ("udpin", "tcpin")):
        raise ValueError(f"MAVLink URL {url!r}: port {port} out of range")
    if not host:
        raise ValueError(f"MAVLink URL {url!r}: empty host")
    return scheme, host, port


def open_link(url: str, *, source_system: int, source_component: int, dialect: str = "auv",
              allow_remote: bool = False, rcvbuf: int | None = 1 << 21, **kwargs: Any) -> mavutil.mavfile:
    """Open a MAVLink 2 link.

    url: udpin:HOST:PORT (bind and listen; replies go to whoever sent last), udpout:HOST:PORT (send to),
    tcpin:HOST:PORT (listen for one TCP client), tcp:HOST:PORT (connect). Port 0 for udpin/tcpin binds an
    ephemeral port: read it back with `bound_port(link)`.
    dialect: defaults to the project dialect ("auv"), generated and loaded on first use; any dialect shipped
    with pymavlink ("common", "ardupilotmega", ...) also works.
    allow_remote: hosts other than loopback (127.0.0.0/8, localhost) are refused unless this is True.
    rcvbuf: receive buffer asked for on UDP sockets (best effort; the kernel caps it at net.core.rmem_max),
    so a burst of small datagrams is not dropped while the receiver is busy. None keeps the default.
    kwargs go to mavutil.mavlink_connection (e.g. retries, autoreconnect for tcp).

    The returned mavfile owns a LinkState (`link_state(link)`: bad_packets, recv_errors, last_bad).
    """
    scheme, host, _port = parse_url(url)
    if not allow_remote and not _is_loopback(host):
        raise ValueError(f"MAVLink URL {url!r}: host {host!r} is not loopback (pass allow_remote=True to allow it)")
    if not (0 <= source_system <= 255 and 0 <= source_component <= 255):
        raise ValueError(f"source_system/source_component must be 0-255, got {source_system}/{source_component}")
    if scheme == "udpin" and _port != 0:
        _check_udp_port_free(url, host, _port)
    if dialect == dialect_name():
        load_dialect()
    link = mavutil.mavlink_connection(url, source_system=source_system, source_component=source_component,
                                      dialect=dialect, **kwargs)
    if link.WIRE_PROTOCOL_VERSION != "2.0":  # pragma: no cover - guarded by MAVLINK20 above
        link.close()
        raise RuntimeError(f"{url}: pymavlink did not select MAVLink 2")
    if rcvbuf and isinstance(link, _DATAGRAM):
        try:
            link.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(rcvbuf))
        except OSError:
            pass
    link.first_byte = False  # no protocol auto-switching: this link speaks MAVLink 2 only
    link.auv = LinkState(mavutil.mavlink)  # the counters and caches of drivers.mavlink_rx / mavlink_tx
    return link


def _check_udp_port_free(url: str, host: str, port: int) -> None:
    """pymavlink binds udpin sockets with SO_REUSEADDR, so on Linux a second udpin on a taken port succeeds
    and the two receivers share (interleave) the traffic silently. Probe without SO_REUSEADDR first."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind((socket.gethostbyname(host), port))
    except OSError as exc:
        raise OSError(exc.errno, f"MAVLink URL {url!r}: UDP port {port} is already in use ({exc.strerror})") from None
    finally:
        probe.close()


def bound_port(link: mavutil.mavfile) -> int:
    """The local port a link's socket is bound to (useful after udpin:127.0.0.1:0)."""
    sock = getattr(link, "listen", None) or link.port
    return sock.getsockname()[1]


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port that was free a moment ago on host (bind to port 0, read it, close). Another process can take
    it before you bind it: prefer udpin:127.0.0.1:0 + bound_port() where the protocol allows."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def free_tcp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]
