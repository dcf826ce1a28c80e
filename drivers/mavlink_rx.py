"""Receiving MAVLink 2: `drain(link)` (every message pending now, never raising on bad bytes, bad packets
counted in the link's state) and `drain_fields(link, FieldReader(...))` (chosen fields of chosen types straight
from the datagram). The fast paths are checked against pymavlink's decoder on every message of the dialect
(tests/test_mavlink_dialect.py)."""
from __future__ import annotations

import collections
from collections.abc import Iterable, Mapping
from typing import Any, cast

from drivers.mavlink_state import DATAGRAM as _DATAGRAM
from drivers.mavlink_state import dialect_of as _dialect_of
from drivers.mavlink_state import link_state, mavutil
from drivers.mavlink_state import mcrf4xx as _mcrf4xx

__all__ = ["FieldReader", "drain", "drain_fields"]

def _reset_parser(mav: Any) -> None:
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = mavutil.mavlink.HEADER_LEN_V1 + 2
    mav.have_prefix_error = False


def _bad(link: mavutil.mavfile, reason: str) -> None:
    st = link_state(link)
    st.bad_packets += 1
    st.last_bad = reason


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
                link_state(link).last_bad = f"post_message: {exc}"
        out.append(m)


_decoders: dict[type, Any] = {}


def _decoder(cls: type[Any]) -> Any:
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
    assert _mcrf4xx is not None  # both callers (drain's fast path, drain_fields) take this path only with it
    mod = link_state(link).dialect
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
                link_state(link).last_bad = f"post_message: {exc}"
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
    the next call). Bad packets are skipped and counted in link_state(link).bad_packets; socket errors are
    counted in its recv_errors and end this call. post=True runs pymavlink's bookkeeping (link.messages, packet loss,
    target system from heartbeats, message hooks) for each message."""
    st = link_state(link)
    pending = st.pending
    mav = link.mav
    datagram = isinstance(link, _DATAGRAM)
    fast = (datagram and _mcrf4xx is not None and mav.signing.secret_key is None and mav.callback is None
            and not getattr(st.dialect, "MAVLINK_IGNORE_CRC", 0))
    if not pending and mav.buf_len() > 0 and not datagram:
        _parse(link, b"", pending, post)  # a stream may hold complete packets from the last read
    while len(pending) < max_messages:
        try:
            data = link.recv() if datagram else link.recv(65536)
        except Exception as exc:  # connection reset and the like: report, do not raise
            st.recv_errors += 1
            st.last_bad = f"recv: {exc}"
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

    def __init__(self, link: mavutil.mavfile, wanted: Mapping[str, Iterable[str]]) -> None:
        by_name = {cls.msgname: cls for cls in _dialect_of(link).mavlink_map.values()}
        self.by_id: dict[int, tuple[str, bytes, int, Any, Any]] = {}  # id -> name, crc_extra, size, unpack, pick
        for name, fields in wanted.items():
            cls = by_name.get(name)
            if cls is None:
                raise ValueError(f"no MAVLink message {name} in this link's dialect")
            self.by_id[cls.id] = (name, bytes((cls.crc_extra,)), cls.unpacker.size, cls.unpacker.unpack,
                                  _field_picker(cls, fields))


def _field_picker(cls: type[Any], fields: Iterable[str]) -> Any:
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
    type's crc_extra) and unpacked here; a bad CRC or a truncated packet is counted in the link's state and
    skipped; anything else (signed, MAVLink 1, junk, stream links) goes through drain's parser. Datagrams are
    read until none is pending, max_messages values are collected (a datagram is always taken whole) or
    max_datagrams were read (1: the lockstep daemon ticks on a step's datagram before it looks for another)."""
    mav = link.mav
    datagram = isinstance(link, _DATAGRAM)
    st = link_state(link)
    pending = st.pending
    if (not datagram or _mcrf4xx is None or mav.signing.secret_key is not None or mav.callback is not None
            or cast(Any, getattr(_dialect_of(link), "MAVLINK_IGNORE_CRC", 0)) or link.logfile_raw is not None
            or pending):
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
            st.recv_errors += 1
            st.last_bad = f"recv: {exc}"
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
