"""Sending MAVLink 2: pymavlink's own path (`send`), the same packets packed with a cached per-type header
(`pack_fast`, `send_fast`, `send_many`: several packets in one datagram), and `packet_encoder(link)`, whose
`<name>_encode` methods return the finished packet without a message object; `write` sends such bytes. Every
path gives pymavlink's bytes, seq included (tests/test_sitl_fast_paths.py checks every message of the
dialect)."""
from __future__ import annotations

import inspect
import struct
from collections.abc import Iterable
from typing import Any

from drivers.mavlink_state import dialect_of as _dialect_of
from drivers.mavlink_state import link_state, mavutil
from drivers.mavlink_state import mcrf4xx as _mcrf4xx

__all__ = ["PacketEncoder", "pack_fast", "packet_encoder", "send", "send_fast", "send_many", "write"]

_HDR = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")

def send(link: mavutil.mavfile, msg: Any) -> None:
    """pymavlink's own path: msg.pack() and link.write() (honours signing and send callbacks)."""
    link.mav.send(msg)


_packers: dict[type, tuple[Any, int, int, bytes]] = {}


def _packer(cls: type[Any]) -> tuple[Any, int, int, bytes]:
    """(payload packer, msgid low 16 bits, msgid high 8 bits, crc_extra as bytes) for a message class.

    The packer is the generated class's own struct called with the same arguments as its pack() method
    (fields in wire order, arrays element by element, char fields as their raw bytes)."""
    got = _packers.get(cls)
    if got is None:
        args: list[str] = []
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


def _encoder_maker(cls: type[Any], encode_fn: Any) -> Any:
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
    wire: list[str] = []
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


def packet_encoder(link: mavutil.mavfile) -> PacketEncoder:
    """The link's PacketEncoder (one per link, created on first use)."""
    st = link_state(link)
    enc = st.encoder
    if enc is None or enc._mav is not link.mav:
        enc = st.encoder = PacketEncoder(link)
    return enc
