"""MAVLink 2 links for the simulator, the autopilot and the ground-station side: open, drain, send.

- `open_link(url, source_system=..., source_component=...)` opens a pymavlink `mavfile` on udpin:, udpout:,
  tcpin: or tcp: with the project dialect and MAVLink 2 forced. Hosts must be loopback unless
  `allow_remote=True`.
- `drain(link)` returns every message pending now without blocking. Bad bytes (junk, a truncated packet, a wrong
  CRC, a bad signature) never raise: they are skipped and counted in `link.auv_bad_packets`. On datagram links
  a partial packet left at the end of a datagram is dropped (and counted), so it cannot swallow the start of the
  next, good, datagram.
- `send(link, msg)` is pymavlink's own path (`link.mav.send`); `send_fast(link, msg)` packs with a cached
  per-type header and writes straight to the socket; `send_many(link, msgs)` packs several messages into one
  datagram (one system call per simulation step). All three produce byte-identical packets (same seq numbering).
- `packet_encoder(link)` has the `<name>_encode` methods of `link.mav` with the same arguments, but each returns
  the finished MAVLink 2 packet (bytes, seq advanced) without creating a pymavlink message object: one struct
  pack, the header and the CRC with the type's crc_extra, generated once per message type from the dialect's
  classes; byte-identical to pymavlink's pack. `write(link, buf)` sends such bytes (one datagram).
- `drain_fields(link, FieldReader(link, {type: fields}))` is drain for a receiver that wants a few fields of a
  few types: those come back as (type, values) tuples unpacked straight from the datagram (same checks, counters
  and values as drain's message objects), everything else as (None, message object).
"""
from __future__ import annotations

import collections
import inspect
import ipaddress
import os
import socket
import struct
from typing import Any, Iterable

# MAVLink 2 must be selected before pymavlink.mavutil picks its protocol version.
os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402

from drivers.mavlink_dialect import dialect_name, load_dialect  # noqa: E402

try:  # pymavlink depends on fastcrc; fall back to its own CRC class if it is missing
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
except Exception:  # pragma: no cover
    _mcrf4xx = None

SCHEMES = ("udpin", "udpout", "tcpin", "tcp")
_DATAGRAM = (mavutil.mavudp, mavutil.mavmcast)
_HDR = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")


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

    The returned mavfile carries auv_bad_packets (int), auv_recv_errors (int) and auv_last_bad (str).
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
    os.environ["MAVLINK20"] = "1"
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
    link.auv_bad_packets = 0
    link.auv_recv_errors = 0
    link.auv_last_bad = ""
    link.auv_pending = collections.deque()
    link.auv_dialect = mavutil.mavlink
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


# ------------------------------------------------------------------------------------------------- receive

def _reset_parser(mav: Any) -> None:
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = mavutil.mavlink.HEADER_LEN_V1 + 2
    mav.have_prefix_error = False


def _bad(link: mavutil.mavfile, reason: str) -> None:
    link.auv_bad_packets = getattr(link, "auv_bad_packets", 0) + 1
    link.auv_last_bad = reason


def _parse(link: mavutil.mavfile, data: bytes, out: collections.deque, post: bool) -> None:
    """Feed data to the link's parser; append every good message to out, count every bad one."""
    mav = link.mav
    chunk = data
    while True:
        try:
            m = mav.parse_char(chunk)
        except Exception as exc:  # robust parsing should not raise, but bad bytes must never escape
            _bad(link, f"parser error: {exc}")
            _reset_parser(mav)
            return
        chunk = b""
        if m is None:
            return
        if m.get_type() == "BAD_DATA":
            _bad(link, getattr(m, "reason", "bad data"))
            continue
        if post:
            try:
                link.post_message(m)
            except Exception as exc:  # pragma: no cover - bookkeeping must not lose the message
                link.auv_last_bad = f"post_message: {exc}"
        out.append(m)


_decoders: dict[type, Any] = {}


def _decoder(cls: type) -> Any:
    """Per message class: a function from the payload's unpacked tuple to the constructor's arguments, the same
    mapping as pymavlink's MAVLink.decode (wire order back to declaration order, arrays as lists, char fields
    as bytes with trailing NULs stripped)."""
    fn = _decoders.get(cls)
    if fn is None:
        lengths = cls.lengths
        arrays = cls.array_lengths
        args = []
        for order in cls.orders:
            tip = sum(lengths[:order])
            n = lengths[order]
            if n > 1:
                args.append(f"list(t[{tip}:{tip + n}])")
            elif arrays[order]:
                args.append(f"t[{tip}].rstrip(b'\\x00')")
            else:
                args.append(f"t[{tip}]")
        fn = eval(f"lambda t: _c({', '.join(args)})", {"_c": cls})  # noqa: S307 - built from the class
        _decoders[cls] = fn
    return fn


def _parse_datagram(link: mavutil.mavfile, data: bytes, out: collections.deque, post: bool) -> None:
    """Fast path for one datagram of unsigned MAVLink 2 packets of known types: the CRC check, the unpack and
    the message object are those of pymavlink's decode, without its byte-at-a-time buffer handling. Anything
    else (MAVLink 1, signed, unknown id, junk) from the first such packet on goes through pymavlink's parser."""
    mod = link.auv_dialect
    mav = link.mav
    mavmap = mod.mavlink_map
    header_cls = mod.MAVLink_header
    n = len(data)
    o = 0
    mav.total_bytes_received += n
    while o < n:
        if data[o] != 253 or n - o < 12 or data[o + 2] != 0:
            break
        end = o + 12 + data[o + 1]
        if end > n:
            _bad(link, f"truncated packet at the end of a datagram ({n - o} bytes)")
            mav.total_receive_errors += 1
            return
        msgid = data[o + 7] | (data[o + 8] << 8) | (data[o + 9] << 16)
        cls = mavmap.get(msgid)
        if cls is None:
            break
        crc = data[end - 2] | (data[end - 1] << 8)
        if _mcrf4xx(bytes((cls.crc_extra,)), _mcrf4xx(data[o + 1:end - 2], 0xFFFF)) != crc:
            _bad(link, f"invalid MAVLink CRC in msgID {msgid}")
            mav.total_receive_errors += 1
            o = end
            continue
        unpacker = cls.unpacker
        payload = data[o + 10:end - 2]
        size = unpacker.size
        if len(payload) < size:
            payload = payload + bytes(size - len(payload))
        elif len(payload) > size:
            payload = payload[:size]
        try:
            m = _decoder(cls)(unpacker.unpack(payload))
        except Exception as exc:
            _bad(link, f"cannot decode msgID {msgid}: {exc}")
            mav.total_receive_errors += 1
            o = end
            continue
        pkt = bytearray(data[o:end])
        m._msgbuf = pkt
        m._payload = pkt[6:-2]
        m._crc = crc
        m._header = header_cls(msgid, 0, data[o + 3], data[o + 1], data[o + 4], data[o + 5], data[o + 6])
        mav.total_packets_received += 1
        if post:
            try:
                link.post_message(m)
            except Exception as exc:  # pragma: no cover
                link.auv_last_bad = f"post_message: {exc}"
        out.append(m)
        o = end
    if o < n:
        mav.total_bytes_received -= n - o  # pymavlink's parser counts these itself
        _parse(link, data[o:], out, post)
        if mav.buf_len() > 0:
            _bad(link, f"truncated packet at the end of a datagram ({mav.buf_len()} bytes)")
            _reset_parser(mav)


def drain(link: mavutil.mavfile, max_messages: int = 10000, *, post: bool = True) -> list:
    """All messages pending on the link now, without blocking (at most max_messages; the rest stay queued for
    the next call). Bad packets are skipped and counted in link.auv_bad_packets; socket errors are counted in
    link.auv_recv_errors and end this call. post=True runs pymavlink's bookkeeping (link.messages, packet loss,
    target system from heartbeats, message hooks) for each message."""
    pending = getattr(link, "auv_pending", None)
    if pending is None:
        pending = link.auv_pending = collections.deque()
        link.auv_bad_packets = getattr(link, "auv_bad_packets", 0)
        link.auv_recv_errors = getattr(link, "auv_recv_errors", 0)
        link.auv_dialect = getattr(link, "auv_dialect", None) or mavutil.mavlink
    mav = link.mav
    datagram = isinstance(link, _DATAGRAM)
    fast = (datagram and _mcrf4xx is not None and mav.signing.secret_key is None and mav.callback is None
            and not getattr(link.auv_dialect, "MAVLINK_IGNORE_CRC", 0))
    if not pending and mav.buf_len() > 0 and not datagram:
        _parse(link, b"", pending, post)  # a stream may hold complete packets from the last read
    while len(pending) < max_messages:
        try:
            data = link.recv() if datagram else link.recv(65536)
        except Exception as exc:  # connection reset and the like: report, do not raise
            link.auv_recv_errors = getattr(link, "auv_recv_errors", 0) + 1
            link.auv_last_bad = f"recv: {exc}"
            break
        if not data:
            if isinstance(data, bytes) and isinstance(link, mavutil.mavtcpin) and link.port is not None:
                # EOF from the TCP client (pymavlink returns "" for "nothing yet", b"" for EOF): drop it so
                # the next call accepts a new client, as a ground station reconnecting expects
                link.port.close()
                link.port = None
                link.fd = link.listen.fileno()
                _reset_parser(mav)
            break
        if link.logfile_raw is not None:
            link.logfile_raw.write(data)
        if fast:
            _parse_datagram(link, data, pending, post)
        else:
            _parse(link, data, pending, post)
            if datagram and mav.buf_len() > 0:
                _bad(link, f"truncated packet at the end of a datagram ({mav.buf_len()} bytes)")
                _reset_parser(mav)
    k = min(max_messages, len(pending))
    return [pending.popleft() for _ in range(k)]


class FieldReader:
    """Decodes chosen fields of chosen message types straight from the wire, without pymavlink message objects.

    `FieldReader(link, {"ATTITUDE": ("roll", "pitch"), ...})`: for each named type one generated function from
    the packet's payload to the tuple of the requested fields, in the order asked: the values pymavlink's decode
    gives the message's attributes (the class's own struct, the payload zero-padded to its size as MAVLink 2
    truncation requires; array fields as tuples instead of lists, char fields as bytes without trailing NULs).
    Used by `drain_fields`."""

    def __init__(self, link: mavutil.mavfile, wanted: dict[str, Iterable[str]]) -> None:
        by_name = {cls.msgname: cls for cls in _dialect_of(link).mavlink_map.values()}
        self.by_id: dict[int, tuple[str, bytes, int, Any, Any]] = {}  # id -> name, crc_extra, size, unpack, pick
        for name, fields in wanted.items():
            cls = by_name.get(name)
            if cls is None:
                raise ValueError(f"no MAVLink message {name} in this link's dialect")
            self.by_id[cls.id] = (name, bytes((cls.crc_extra,)), cls.unpacker.size, cls.unpacker.unpack,
                                  _field_picker(cls, fields))


def _field_picker(cls: type, fields: Iterable[str]) -> Any:
    """t (the unpacked payload tuple, wire order) -> the requested fields' values."""
    offsets: dict[str, tuple[int, int, int]] = {}
    tip = 0
    for name, n, arr in zip(cls.ordered_fieldnames, cls.lengths, cls.array_lengths):
        offsets[name] = (tip, n, arr)
        tip += n
    exprs = []
    for f in fields:
        if f not in offsets:
            raise ValueError(f"{cls.msgname} has no field {f!r}")
        at, n, arr = offsets[f]
        if n > 1:
            exprs.append(f"t[{at}:{at + n}]")
        elif arr:
            exprs.append(f"t[{at}].rstrip(b'\\x00')")
        else:
            exprs.append(f"t[{at}]")
    return eval(f"lambda t: ({', '.join(exprs)},)")  # noqa: S307 - built from the class


def drain_fields(link: mavutil.mavfile, reader: FieldReader, max_messages: int = 10000,
                 max_datagrams: int | None = None) -> list:
    """As drain(link, post=False), but a message of a type the reader knows comes back as (type name, values)
    (FieldReader's tuple) instead of a message object; other messages come back as (None, message object).
    Same checks and counters as drain: on a datagram link, unsigned MAVLink 2 packets are checked (CRC with the
    type's crc_extra) and unpacked here; a bad CRC or a truncated packet is counted in link.auv_bad_packets and
    skipped; anything else (signed, MAVLink 1, junk, stream links) goes through drain's parser. Datagrams are
    read until none is pending, max_messages values are collected (a datagram is always taken whole) or
    max_datagrams were read (1: the lockstep daemon ticks on a step's datagram before it looks for another)."""
    mav = link.mav
    datagram = isinstance(link, _DATAGRAM)
    pending = getattr(link, "auv_pending", None)
    if (not datagram or _mcrf4xx is None or mav.signing.secret_key is not None or mav.callback is not None
            or getattr(_dialect_of(link), "MAVLINK_IGNORE_CRC", 0) or link.logfile_raw is not None
            or pending is None or pending):
        return [(None, m) for m in drain(link, max_messages, post=False)]
    out: list = []
    by_id = reader.by_id
    crc16 = _mcrf4xx
    left = -1 if max_datagrams is None else max_datagrams
    while len(out) < max_messages and left != 0:
        left -= 1
        try:
            data = link.recv()
        except Exception as exc:  # connection reset and the like: report, do not raise
            link.auv_recv_errors = getattr(link, "auv_recv_errors", 0) + 1
            link.auv_last_bad = f"recv: {exc}"
            break
        if not data:
            break
        n = len(data)
        o = 0
        while o < n:
            if data[o] != 253 or n - o < 12 or data[o + 2] != 0:
                break
            plen = data[o + 1]
            end = o + 12 + plen
            if end > n:
                break
            got = by_id.get(data[o + 7] | (data[o + 8] << 8) | (data[o + 9] << 16))
            if got is None:
                break
            name, extra, size, unpack, pick = got
            if crc16(extra, crc16(data[o + 1:end - 2], 0xFFFF)) != data[end - 2] | (data[end - 1] << 8):
                break  # drain's parser counts it
            payload = data[o + 10:end - 2]
            if plen < size:
                payload += bytes(size - plen)
            elif plen > size:
                payload = payload[:size]
            try:
                values = pick(unpack(payload))
            except Exception:  # noqa: BLE001 - as drain: counted, never raised
                break
            mav.total_bytes_received += end - o
            mav.total_packets_received += 1
            out.append((name, values))
            o = end
        if o < n:  # the rest of the datagram (other types, bad packets, junk) as drain would take it
            rest: collections.deque = collections.deque()
            _parse_datagram(link, data[o:], rest, False)
            out.extend((None, m) for m in rest)
    return out


# ---------------------------------------------------------------------------------------------------- send

def send(link: mavutil.mavfile, msg: Any) -> None:
    """pymavlink's own path: msg.pack() and link.write() (honours signing and send callbacks)."""
    link.mav.send(msg)


_packers: dict[type, tuple[Any, int, int, bytes]] = {}


def _packer(cls: type) -> tuple[Any, int, int, bytes]:
    """(payload packer, msgid low 16 bits, msgid high 8 bits, crc_extra as bytes) for a message class.

    The packer is the generated class's own struct called with the same arguments as its pack() method
    (fields in wire order, arrays element by element, char fields as their raw bytes)."""
    got = _packers.get(cls)
    if got is None:
        args = []
        for name, n, arr in zip(cls.ordered_fieldnames, cls.lengths, cls.array_lengths):
            if not name.isidentifier():  # pragma: no cover - mavgen names are identifiers
                raise ValueError(f"{cls.__name__}: field name {name!r}")
            if n > 1:
                args.extend(f"m.{name}[{i}]" for i in range(n))
            elif arr:
                args.append(f"m._{name}_raw")
            else:
                args.append(f"m.{name}")
        fn = eval(f"lambda m: _p({', '.join(args)})", {"_p": cls.unpacker.pack})  # noqa: S307 - built from the class
        got = (fn, cls.id & 0xFFFF, cls.id >> 16, bytes((cls.crc_extra,)))
        _packers[cls] = got
    return got


def pack_fast(link: mavutil.mavfile, msg: Any) -> bytes:
    """Pack msg as MAVLink 2 with the link's seq and ids and advance seq: the same bytes as pymavlink's
    msg.pack(link.mav). Uses pymavlink's pack when the link signs outgoing packets."""
    mav = link.mav
    if mav.signing.sign_outgoing or _mcrf4xx is None:
        buf = msg.pack(mav)
    else:
        fn, lo, hi, extra = _packer(type(msg))
        payload = fn(msg).rstrip(b"\x00")  # MAVLink 2 truncates trailing zeros, keeping at least one byte
        if not payload:
            payload = b"\x00"
        body = _HDR.pack(253, len(payload), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent, lo, hi)[1:] + payload
        buf = b"\xfd" + body + _CRC.pack(_mcrf4xx(extra, _mcrf4xx(body, 0xFFFF)))
    mav.seq = (mav.seq + 1) % 256
    mav.total_packets_sent += 1
    mav.total_bytes_sent += len(buf)
    return buf


def _write(link: mavutil.mavfile, buf: bytes) -> None:
    if isinstance(link, mavutil.mavudp):
        if not link.udp_server:
            if not link.broadcast:
                try:
                    link.port.sendto(buf, link.destination_addr)
                except OSError:
                    pass  # as pymavlink: a full socket buffer or an absent peer loses the datagram silently
                return
        elif link.timeout <= 0:  # udpin without client timeout: pymavlink's write sends to every client
            try:
                for address in link.clients:
                    link.port.sendto(buf, address)
            except OSError:
                pass
            return
    link.write(buf)


def write(link: mavutil.mavfile, buf: bytes) -> None:
    """Send already packed bytes (for example from packet_encoder) as one datagram / one write, the way
    send_many sends its joined packets. No send callback is called: there are no message objects."""
    _write(link, buf)


def _callback(link: mavutil.mavfile, msgs: Iterable[Any]) -> None:
    mav = link.mav
    if mav.send_callback is not None:  # as pymavlink's send: after the write, once per message
        args = mav.send_callback_args or ()
        kwargs = mav.send_callback_kwargs or {}
        for m in msgs:
            mav.send_callback(m, *args, **kwargs)


def send_fast(link: mavutil.mavfile, msg: Any) -> None:
    """Pack with pack_fast and write straight to the socket (udpout: one sendto; other links: link.write).
    Same bytes and the same send callback (a tlog writer) as send()."""
    _write(link, pack_fast(link, msg))
    if link.mav.send_callback is not None:
        _callback(link, (msg,))


def send_many(link: mavutil.mavfile, msgs: Iterable[Any]) -> None:
    """Pack several messages back to back and send them as one datagram (one write). MAVLink over UDP allows
    several packets per datagram; drain() on the other side returns them all, in order. Keep the total under
    the UDP payload limit (a step's ~6 sensor messages are about 300 bytes)."""
    msgs = list(msgs)
    _write(link, b"".join([pack_fast(link, m) for m in msgs]))
    if link.mav.send_callback is not None:
        _callback(link, msgs)


# ------------------------------------------------------------------------------------ packets without objects

_encoder_makers: dict[type, Any] = {}


def _encoder_maker(cls: type, encode_fn: Any) -> Any:
    """Per message class: make(mav, slow) -> encode(<the _encode method's arguments>) -> packet bytes.

    The generated function packs the payload with the class's own struct in pymavlink's argument order (wire
    order, arrays element by element, char fields as passed), truncates trailing zeros as MAVLink 2 does
    (keeping one byte), prepends the header with the link's seq and ids and appends the CRC-16/MCRF4XX of
    header and payload accumulated with crc_extra; then advances seq and the sent counters like mav.send.
    A link that signs its packets goes through slow(message object) instead (pymavlink's own pack)."""
    make = _encoder_makers.get(cls)
    if make is not None:
        return make
    params = []
    ns: dict[str, Any] = {}
    sig = inspect.signature(encode_fn)
    names = [n for n in sig.parameters if n != "self"]
    if sorted(names) != sorted(cls.fieldnames):  # pragma: no cover - mavgen keeps these in step
        raise ValueError(f"{cls.__name__}: encode arguments {names} do not match the fields {cls.fieldnames}")
    for name in names:
        if not name.isidentifier() or name.startswith("_"):  # pragma: no cover - mavgen names are identifiers
            raise ValueError(f"{cls.__name__}: field name {name!r}")
        default = sig.parameters[name].default
        if default is inspect.Parameter.empty:
            params.append(name)
        else:
            ns[f"_d_{name}"] = default
            params.append(f"{name}=_d_{name}")
    wire = []
    for name, n in zip(cls.ordered_fieldnames, cls.lengths):
        if n > 1:
            wire.extend(f"{name}[{i}]" for i in range(n))
        else:
            wire.append(name)  # a char field goes in as given, as pymavlink packs its _raw value
    args = ", ".join(params)
    src = (
        f"def _make(_mav, _slow):\n"
        f"    def encode({args}):\n"
        f"        if _mav.signing.sign_outgoing:\n"
        f"            return _slow(_cls({', '.join(f'{n}={n}' for n in names)}))\n"
        f"        _p = _pk({', '.join(wire)}).rstrip(b'\\x00') or b'\\x00'\n"
        f"        _s = _mav.seq\n"
        f"        _b = _hd(_len(_p), _s, _mav.srcSystem, _mav.srcComponent) + _id + _p\n"
        f"        _buf = b'\\xfd' + _b + _crc(_b + _x, 0xFFFF).to_bytes(2, 'little')\n"
        f"        _mav.seq = (_s + 1) % 256\n"
        f"        _mav.total_packets_sent += 1\n"
        f"        _mav.total_bytes_sent += _len(_buf)\n"
        f"        return _buf\n"
        f"    encode.__name__ = {cls.msgname.lower() + '_encode'!r}\n"
        f"    return encode\n"
    )
    ns.update(_cls=cls, _pk=cls.unpacker.pack, _hd=_PKT_HDR.pack, _crc=_mcrf4xx, _len=len,  # fields may be "len"
              _id=bytes((cls.id & 0xFF, (cls.id >> 8) & 0xFF, cls.id >> 16)), _x=bytes((cls.crc_extra,)))
    exec(compile(src, f"<mavlink encoder {cls.msgname}>", "exec"), ns)  # noqa: S102 - built from the class
    make = ns["_make"]
    make.source = src
    _encoder_makers[cls] = make
    return make


_PKT_HDR = struct.Struct("<BxxBBB")  # payload length, incompat 0, compat 0, seq, system, component


class PacketEncoder:
    """`link.mav`'s `<name>_encode(...)` methods, returning the packed MAVLink 2 packet instead of a message
    object: `enc.attitude_encode(t_ms, roll, ...)` == `pack_fast(link, link.mav.attitude_encode(t_ms, roll, ...))`
    byte for byte, seq included. Methods are generated on first use and cached. Without fastcrc every method
    takes the message-object path (pack_fast)."""

    def __init__(self, link: mavutil.mavfile) -> None:
        self._link = link
        self._mav = link.mav
        self._by_name = {cls.msgname.lower(): cls for cls in _dialect_of(link).mavlink_map.values()}

    def __getattr__(self, attr: str) -> Any:
        if not attr.endswith("_encode"):
            raise AttributeError(attr)
        name = attr[: -len("_encode")]
        cls = self._by_name.get(name)
        if cls is None:
            raise AttributeError(f"no MAVLink message {name.upper()} in this link's dialect")
        link = self._link

        def slow(msg: Any) -> bytes:
            return pack_fast(link, msg)

        if _mcrf4xx is None:  # pragma: no cover - fastcrc is a pymavlink dependency
            cls_ = cls

            def fn(*a: Any, **kw: Any) -> bytes:
                return slow(cls_(*a, **kw))
        else:
            fn = _encoder_maker(cls, getattr(type(self._mav), attr))(self._mav, slow)
        setattr(self, attr, fn)
        return fn


def _dialect_of(link: mavutil.mavfile) -> Any:
    mod = getattr(link, "auv_dialect", None)
    return mod if mod is not None else mavutil.mavlink


def packet_encoder(link: mavutil.mavfile) -> PacketEncoder:
    """The link's PacketEncoder (one per link, created on first use)."""
    enc = getattr(link, "auv_packet_encoder", None)
    if enc is None or enc._mav is not link.mav:
        enc = link.auv_packet_encoder = PacketEncoder(link)
    return enc
