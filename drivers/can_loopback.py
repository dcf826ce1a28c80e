"""A loopback-only cross-process CAN bus: python-can interface ``auv_loopback``.

Every process that opens the same multicast group and port shares one virtual CAN bus. Frames travel as
IPv4 multicast datagrams in python-can's stock ``udp_multicast`` wire format (one msgpack map per frame), but
unlike the stock bus nothing can leave the host:

- the receive socket is bound to (group, port), joins the group on 127.0.0.1 only, and sets
  IP_MULTICAST_ALL = 0 so it hears only memberships it made itself (no frames from other interfaces);
- the send socket is bound to 127.0.0.1:0, sends through IP_MULTICAST_IF = 127.0.0.1 with
  IP_MULTICAST_TTL = 0 (the kernel's local loop-back copy is delivered, the wire copy is dropped);
- the channel must be an IPv4 multicast address, so a unicast address can never be routed off the host.

The send socket's address identifies this bus instance's own frames, which gives real
``receive_own_messages`` semantics (like SocketCAN's per-socket ones): own frames are dropped, or delivered
with ``is_rx = False`` when asked for. Datagrams that do not decode to a valid classical CAN frame are counted
in ``rejected_datagrams`` and skipped, never raised.

Registered through the ``can.interface`` entry point (pyproject.toml), so
``can.Bus(interface="auv_loopback", channel=GROUP, port=PORT, ignore_config=True)``,
``python -m can.logger -i auv_loopback -c GROUP --bus-kwargs port=PORT`` and ``python -m can.viewer`` work.

``python -m drivers.can_loopback echo --port PORT`` runs an echo node (tests, benchmarks, diagnostics).
"""
from __future__ import annotations

import argparse
import ipaddress
import math
import select
import socket
import struct
import sys
import time
from collections.abc import Callable
from typing import Any, cast

import can
from can import BusABC, CanProtocol, Message
from can.bus import LOG as _BUS_LOG
from can.interfaces.udp_multicast.utils import is_msgpack_installed, pack_message
from can.typechecking import AutoDetectedConfig

try:
    import msgpack
except ImportError:  # pragma: no cover - msgpack is a declared dependency (python-can[multicast])
    msgpack = None

DEFAULT_GROUP = "239.74.163.2"
DEFAULT_PORT = 43120  # = configs/can.toml default profile; not the stock udp_multicast 43113
LOOPBACK = "127.0.0.1"

IP_MULTICAST_ALL = getattr(socket, "IP_MULTICAST_ALL", 49)  # Linux, not exported by Python 3.11
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
_TIMESPEC = struct.Struct("@ll")
# plain ints: socket's IntFlag members make every `flags & MSG_TRUNC` an enum operation (about 1 us)
_MSG_TRUNC, _MSG_DONTWAIT, _SOL_SOCKET = int(socket.MSG_TRUNC), int(socket.MSG_DONTWAIT), int(socket.SOL_SOCKET)
MAX_DATAGRAM = 4096
RCVBUF_BYTES = 1 << 20  # room for bursts (replayed logs, a slow reader) before the kernel drops datagrams

# the keys python-can's pack_message writes; anything else in a datagram is malformed
_WIRE_KEYS = frozenset(
    "timestamp arbitration_id is_extended_id is_remote_frame is_error_frame channel dlc data is_fd "
    "bitrate_switch error_state_indicator".split()
)


def _timestamp(anc: list) -> float:
    """The kernel's receive time (SO_TIMESTAMPNS) from recvmsg's ancillary data, else now."""
    for level, kind, value in anc:
        if level == _SOL_SOCKET and kind == SO_TIMESTAMPNS and len(value) == _TIMESPEC.size:
            sec, nsec = _TIMESPEC.unpack(value)
            return sec + nsec * 1e-9
    return time.time()


# python-can's pack_message of a classical data frame (float64 timestamp, no channel, not remote, error or FD):
# the fixed bytes around the variable ones (timestamp, id, extended flag, dlc, data)
_FP_HEAD = b"\x8b\xa9timestamp\xcb"  # map of 11; + 8 bytes of timestamp
_FP_ARB = b"\xaearbitration_id"  # + a msgpack unsigned integer
_FP_EXT = b"\xaeis_extended_id"  # + false / true
_FP_MID = b"\xafis_remote_frame\xc2\xaeis_error_frame\xc2\xa7channel\xc0\xa3dlc"  # + fixint dlc
_FP_DATA = b"\xa4data\xc4"  # + bin 8 length and the data
_FP_TAIL = b"\xa5is_fd\xc2\xaebitrate_switch\xc2\xb5error_state_indicator\xc2"
_O_ARB = len(_FP_HEAD) + 8
_O_ARB_VALUE = _O_ARB + len(_FP_ARB)


def _classical_frame(data: bytes) -> tuple[int, bool, bytes] | None:
    """(arbitration id, extended, data) when the datagram is exactly python-can's encoding of a classical data
    frame that Message(check=True) accepts; None for anything else (the msgpack path then decides)."""
    if not data.startswith(_FP_HEAD) or not data.startswith(_FP_ARB, _O_ARB):
        return None
    try:
        o = _O_ARB_VALUE
        b = data[o]
        if b < 0x80:
            arb, o = b, o + 1
        elif b == 0xCD:
            arb, o = (data[o + 1] << 8) | data[o + 2], o + 3
        elif b == 0xCE:
            arb, o = int.from_bytes(data[o + 1:o + 5], "big"), o + 5
        elif b == 0xCC:
            arb, o = data[o + 1], o + 2
        else:
            return None
        if not data.startswith(_FP_EXT, o):
            return None
        o += len(_FP_EXT)
        e = data[o]
        if e == 0xC2:
            if arb >= 0x800:
                return None
            ext = False
        elif e == 0xC3:
            if arb >= 0x20000000:
                return None
            ext = True
        else:
            return None
        o += 1
        if not data.startswith(_FP_MID, o):
            return None
        o += len(_FP_MID)
        dlc = data[o]
        o += 1
        if dlc > 8 or not data.startswith(_FP_DATA, o) or data[o + len(_FP_DATA)] != dlc:
            return None
        o += len(_FP_DATA) + 1
        end = o + dlc
        if len(data) != end + len(_FP_TAIL) or not data.startswith(_FP_TAIL, end):
            return None
        return arb, ext, data[o:end]
    except IndexError:
        return None


def _fast_wire_ok() -> bool:
    """The fast parse agrees with python-can's pack_message here (else only the msgpack path is used)."""
    try:
        for arb, ext, payload in ((0x121, False, bytes(range(8))), (5, False, b""), (0x7F, False, b"\x01"),
                                  (0xFF, False, b"ab"), (0x7FF, False, bytes(8)), (0x1ABCDEF, True, b"xyz"),
                                  (0x1FFFFFFF, True, bytes(8))):
            m = Message(arbitration_id=arb, is_extended_id=ext, data=payload, dlc=len(payload))
            if _classical_frame(pack_message(m)) != (arb, ext, payload):
                return False
        m = Message(arbitration_id=0x121, is_extended_id=False, is_remote_frame=True, dlc=4)
        return _classical_frame(pack_message(m)) is None
    except Exception:  # pragma: no cover
        return False


_FAST_WIRE = msgpack is not None and _fast_wire_ok()


def free_port() -> int:
    """A UDP port no socket on this host is bound to right now (the kernel's ephemeral pick).

    Use one per test session or launcher run so that parallel runs never share a bus."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("", 0))
        return s.getsockname()[1]


def _multicast_group(channel: Any) -> str:
    try:
        addr = ipaddress.ip_address(str(channel))
    except ValueError:
        raise can.CanInitializationError(
            f"auv_loopback: channel {channel!r} is not an IP address; "
            f"give an IPv4 multicast group such as {DEFAULT_GROUP}"
        ) from None
    if addr.version != 4:
        raise can.CanInterfaceNotImplementedError("auv_loopback: only IPv4 multicast groups are supported")
    if not addr.is_multicast:
        raise can.CanInitializationError(
            f"auv_loopback: channel {channel} is not a multicast group (224.0.0.0/4); a unicast address could "
            "be routed off the host"
        )
    return str(addr)


class LoopbackMulticastBus(BusABC):
    """A python-can bus shared by all processes on this host that use the same multicast group and port.

    :param channel: IPv4 multicast group (default 239.74.163.2, administratively scoped).
    :param port: UDP port; every (group, port) pair is a separate bus.
    :param receive_own_messages: deliver this instance's own sent frames back to it (with ``is_rx=False``).
    :param fd: accept and send CAN FD frames (default False: FD datagrams are rejected and counted).
    :param can_filters: see :meth:`can.BusABC.set_filters` (applied in user space).
    :param hop_limit: accepted for compatibility with ``udp_multicast`` profiles; only 0 is allowed.
    """

    def __init__(
        self,
        channel: str = DEFAULT_GROUP,
        port: int = DEFAULT_PORT,
        receive_own_messages: bool = False,
        fd: bool = False,
        can_filters: Any = None,
        hop_limit: int = 0,
        **kwargs: Any,
    ) -> None:
        is_msgpack_installed()
        group = _multicast_group(channel)
        if isinstance(port, bool) or not isinstance(port, int):
            try:
                port = int(port)  # can.logger passes --bus-kwargs as strings
            except (TypeError, ValueError):
                raise can.CanInitializationError(f"auv_loopback: port {port!r} is not an integer") from None
        if not 1 <= port <= 65535:
            raise can.CanInitializationError(f"auv_loopback: port {port} is out of range 1..65535")
        if str(hop_limit).strip() != "0":
            raise can.CanInitializationError("auv_loopback: hop_limit/TTL is fixed at 0 (frames never leave the host)")

        self.group = group
        self.port = port
        self.receive_own_messages = bool(receive_own_messages)
        self.rejected_datagrams = 0
        self._fd = bool(fd)
        self._can_protocol = CanProtocol.CAN_FD if self._fd else CanProtocol.CAN_20
        self._destination = (group, port)
        self._send_timeout: float | None = None

        rx = tx = None
        try:
            rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            rx.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if hasattr(socket, "SO_REUSEPORT"):
                rx.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            rx.setsockopt(socket.IPPROTO_IP, IP_MULTICAST_ALL, 0)
            rx.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
            rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)  # capped by net.core.rmem_max
            rx.bind((group, port))
            mreq = socket.inet_aton(group) + socket.inet_aton(LOOPBACK)
            rx.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)

            tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(LOOPBACK))
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            tx.bind((LOOPBACK, 0))
        except OSError as exc:
            for s in (rx, tx):
                if s is not None:
                    s.close()
            raise can.CanInitializationError(
                f"auv_loopback: could not open the loopback multicast bus {group}:{port}: {exc}"
            ) from exc

        self.rx_socket: socket.socket = rx
        self.tx_socket: socket.socket = tx
        self.own_address: tuple[str, int] = tx.getsockname()
        self._poll = select.poll()
        self._poll.register(rx, select.POLLIN)
        self._anc_size = socket.CMSG_SPACE(_TIMESPEC.size)
        self.channel = group
        self.channel_info = f"auv_loopback {group}:{port} (127.0.0.1 only)"
        super().__init__(channel=group, can_filters=can_filters, **kwargs)

    # -- receive ------------------------------------------------------------------------------------------
    def recv(self, timeout: float | None = None) -> Message | None:
        """As BusABC.recv. Without filters it is one _recv_internal call (which itself waits out the timeout
        and skips own and malformed datagrams), without BusABC's loop and clock reads: the simulator polls
        this with timeout=0 while it waits for a command."""
        if self._filters is not None:
            return super().recv(timeout)
        msg = self._recv_internal(timeout)[0]
        if msg is not None:
            _BUS_LOG.log(self.RECV_LOGGING_LEVEL, "Received: %s", msg)
        return msg

    def _recv_internal(self, timeout: float | None) -> tuple[Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + max(timeout, 0.0)
        rx = self.rx_socket
        while True:
            try:
                data, anc, flags, addr = rx.recvmsg(MAX_DATAGRAM, self._anc_size, _MSG_DONTWAIT)
            except BlockingIOError:
                if deadline is None:
                    wait_ms = None
                else:
                    left = deadline - time.monotonic()
                    if left <= 0.0:
                        return None, False
                    wait_ms = math.ceil(left * 1000.0)
                try:
                    if not self._poll.poll(wait_ms):
                        if deadline is not None and time.monotonic() >= deadline:
                            return None, False
                    continue
                except OSError as exc:
                    raise can.CanOperationError(f"auv_loopback: waiting for the socket failed: {exc}") from exc
            except OSError as exc:
                raise can.CanOperationError(f"auv_loopback: receive failed: {exc}") from exc

            own = addr == self.own_address
            if own and not self.receive_own_messages:
                continue
            msg = self._unpack(data, anc, flags)
            if msg is None:
                self.rejected_datagrams += 1
                continue
            if own:
                msg.is_rx = False
            return msg, False

    def _unpack(self, data: bytes, anc: list, flags: int) -> Message | None:
        """The frame in a datagram, or None for anything malformed (truncated, not msgpack, wrong keys or types,
        an invalid frame, or an FD frame on a classical bus)."""
        if flags & _MSG_TRUNC:
            return None
        frame = _classical_frame(data) if _FAST_WIRE else None
        if frame is not None:  # python-can's own encoding of a valid classical data frame: no msgpack map
            arb, ext, payload = frame
            return Message(timestamp=_timestamp(anc), arbitration_id=arb, is_extended_id=ext, channel=self.channel,
                           dlc=len(payload), data=payload)  # what check=True would accept, checked by the parse
        try:
            fields = msgpack.unpackb(data, raw=False)
        except Exception:  # msgpack raises several unrelated types on garbage
            return None
        if type(fields) is not dict or not fields.keys() <= _WIRE_KEYS:
            return None
        payload = fields.get("data", b"")
        arb_id = fields.get("arbitration_id")
        if not isinstance(payload, (bytes, bytearray)) or type(arb_id) is not int:
            return None
        fields["timestamp"] = _timestamp(anc)
        fields["channel"] = self.channel
        try:
            msg = Message(check=True, **fields)
        except (TypeError, ValueError):
            return None
        if msg.is_fd and not self._fd:
            return None
        return msg

    # -- send ---------------------------------------------------------------------------------------------
    def send(self, msg: Message, timeout: float | None = None) -> None:
        if msg.is_fd and not self._fd:
            raise can.CanOperationError("auv_loopback: cannot send a CAN FD frame on a bus opened with fd=False")
        if timeout != self._send_timeout:
            self._send_timeout = timeout
            self.tx_socket.settimeout(timeout)
        data = pack_message(msg)
        try:
            sent = self.tx_socket.sendto(data, self._destination)
        except TimeoutError:
            raise can.CanTimeoutError("auv_loopback: send timed out") from None
        except OSError as exc:
            raise can.CanOperationError(f"auv_loopback: send failed: {exc}") from exc
        if sent != len(data):
            raise can.CanOperationError("auv_loopback: datagram sent partially")

    def data_frame_sender(self, arbitration_id: int, dlc: int = 8, *,
                          is_extended_id: bool = False) -> Callable[[bytes], None]:
        """A function ``send(data)`` that sends a classical data frame with this id and ``dlc`` bytes of data:
        the datagram is byte for byte the one ``send(Message(arbitration_id=..., is_extended_id=..., dlc=dlc,
        data=data))`` sends (python-can's msgpack wire format, timestamp 0.0, no channel), built from a packed
        prefix and suffix instead of a Message and a msgpack map per frame. For a node's periodic frames."""
        template = Message(arbitration_id=arbitration_id, is_extended_id=is_extended_id, dlc=dlc,
                           data=bytes(dlc), check=True)
        if template.is_fd or dlc > 8:
            raise ValueError("data_frame_sender: classical frames only (dlc 0..8)")
        marker = bytes(range(0xF0, 0xF0 + dlc))
        template.data = bytearray(marker)
        packed = pack_message(template)
        head = bytes((0xC4, dlc)) + marker  # msgpack bin 8 holding the data
        at = packed.find(head)
        if at < 0 or packed.find(head, at + 1) >= 0:  # pragma: no cover - the wire format is fixed
            raise RuntimeError("data_frame_sender: unexpected python-can wire format")
        prefix, suffix = packed[: at + 2], packed[at + 2 + dlc:]
        sock, dest = self.tx_socket, self._destination

        def send(data: bytes) -> None:
            if len(data) != dlc:
                raise ValueError(f"data_frame_sender: {len(data)} data bytes, expected {dlc}")
            if self._send_timeout is not None:  # as send(msg) with its default timeout=None
                self._send_timeout = None
                sock.settimeout(None)
            buf = prefix + data + suffix
            try:
                sent = sock.sendto(buf, dest)
            except TimeoutError:  # pragma: no cover - blocking socket
                raise can.CanTimeoutError("auv_loopback: send timed out") from None
            except OSError as exc:
                raise can.CanOperationError(f"auv_loopback: send failed: {exc}") from exc
            if sent != len(buf):  # pragma: no cover
                raise can.CanOperationError("auv_loopback: datagram sent partially")

        return send

    # -- misc ---------------------------------------------------------------------------------------------
    def fileno(self) -> int:
        return self.rx_socket.fileno()

    def shutdown(self) -> None:
        """Close both sockets (safe to call more than once)."""
        if self._is_shutdown:
            return
        super().shutdown()
        for s in (self.rx_socket, self.tx_socket):
            try:
                s.close()
            except OSError:
                pass

    @staticmethod
    def _detect_available_configs() -> list[AutoDetectedConfig]:
        # python-can's AutoDetectedConfig TypedDict has no "port" key; the dict is passed on as bus kwargs
        return [cast(AutoDetectedConfig, {"interface": "auv_loopback", "channel": DEFAULT_GROUP, "port": DEFAULT_PORT})]


# ---------------------------------------------------------------------------------------------------------
def echo(group: str, port: int, count: int | None = None, idle_s: float = 10.0, out=sys.stdout) -> int:
    """Echo every frame heard on the bus back onto it, unchanged (id, flags, data). Prints a ``ready`` line
    once joined, stops after ``count`` frames or ``idle_s`` seconds without traffic; returns frames echoed."""
    n = 0
    with LoopbackMulticastBus(channel=group, port=port) as bus:
        print(f"ready {bus.own_address[0]}:{bus.own_address[1]}", file=out, flush=True)
        while count is None or n < count:
            msg = bus.recv(timeout=idle_s)
            if msg is None:
                break
            bus.send(
                Message(
                    arbitration_id=msg.arbitration_id,
                    is_extended_id=msg.is_extended_id,
                    is_remote_frame=msg.is_remote_frame,
                    is_error_frame=msg.is_error_frame,
                    dlc=msg.dlc,
                    data=msg.data,
                    check=False,
                )
            )
            n += 1
    return n


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m drivers.can_loopback", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("echo", help="echo every frame back onto the bus")
    e.add_argument("--channel", default=DEFAULT_GROUP, help="multicast group (default %(default)s)")
    e.add_argument("--port", type=int, required=True)
    e.add_argument("--count", type=int, default=None, help="stop after this many frames")
    e.add_argument("--idle", type=float, default=10.0, help="stop after this many idle seconds (default %(default)s)")
    a = p.parse_args(argv)
    echo(a.channel, a.port, a.count, a.idle)
    return 0


if __name__ == "__main__":
    sys.exit(main())
