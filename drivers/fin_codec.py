"""The fin protocol codec shared by the autopilot and the fin node (configs/fins.dbc).

Python side: SI units and radians (propeller in rpm); degrees exist only in the DBC. cantools reads the DBC
once; from its signal definitions (start bit, length, byte order, signedness, scale, offset, min, max) a fast
path is generated per frame: one straight-line Python function that packs or unpacks the frame with integer
shifts and masks and a table CRC, equal to cantools' encode/decode bit for bit (tests/test_fin_codec.py).
`python -m benchmarks.can` measures it against cantools side by side (the fast path is several times
faster). Inspect the generated code with FastFrame.source.

Policy
- encode: a finite set-point or measurement beyond the DBC [min|max] saturates to it (the fin node clamps
  further to its mechanical limits); NaN or infinity raises FrameError("range"); a counter or node state
  outside its range raises FrameError("range"); heartbeat counts and uptime saturate (as the DBC says).
- decode checks, in order, frame id and type ("id"), length ("length"), checksum ("checksum"), then every
  signal against its [min|max] ("range"); a failing frame is rejected whole with FrameError(kind).
- checksum (byte 7 of every frame): CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF, not reflected) over
  the arbitration id low byte, high byte, then data bytes 0..6 (AUTOSAR E2E profile 1 style, data id mixed in).
- counters are 4-bit rolling; CounterTracker flags repeated or older counters as FrameError("stale").
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Any, cast

import can
import cantools
from cantools.database.conversion import (
    IdentityConversion,
    LinearConversion,
    LinearIntegerConversion,
    NamedSignalConversion,
)

from configs.schema import CONFIG_DIR

DEFAULT_DBC = CONFIG_DIR / "fins.dbc"

FIN_CMD_ID = 0x120
FIN_STATUS_ID = 0x121
FIN_HEARTBEAT_ID = 0x122

# FinStatus.faults bit flags (one DBC signal each)
FAULT_TIMEOUT_NEUTRAL = 1 << 0  # no valid command within the timeout: fins and propeller at neutral
FAULT_FRAME_ERROR = 1 << 1  # a command with a bad length, checksum or range was rejected since the last status
FAULT_STALE_COUNTER = 1 << 2  # a command with a repeated or older counter was rejected since the last status
FAULT_ACTUATOR = 1 << 3  # an actuator does not follow its set-point
FAULT_SIGNALS = (
    ("fault_timeout_neutral", FAULT_TIMEOUT_NEUTRAL),
    ("fault_frame_error", FAULT_FRAME_ERROR),
    ("fault_stale_counter", FAULT_STALE_COUNTER),
    ("fault_actuator", FAULT_ACTUATOR),
)
ALL_FAULTS = FAULT_TIMEOUT_NEUTRAL | FAULT_FRAME_ERROR | FAULT_STALE_COUNTER | FAULT_ACTUATOR

COUNTER_MODULO = 16

FRAME_ERROR_KINDS = ("id", "length", "checksum", "range", "stale")

_R2D = 180.0 / math.pi  # the constants math.degrees / math.radians use
_D2R = math.pi / 180.0


class NodeState(IntEnum):
    BOOTING = 0
    OK = 1
    TIMEOUT_NEUTRAL = 2
    FAULT = 3


class FrameError(ValueError):
    """A frame that must be rejected. kind: "id", "length", "checksum", "range" or "stale"."""

    def __init__(self, kind: str, detail: str = "") -> None:
        self.kind = kind
        self.detail = detail
        super().__init__(f"{kind}: {detail}" if detail else kind)


def _fast_slots_init(cls: type[Any]) -> type:
    """Class decorator (above @dataclass(frozen=True, slots=True)): an __init__ that sets each slot through
    its member descriptor, as dataclasses' frozen __init__ does through object.__setattr__, at about half the
    cost (one of these is made per frame). Same signature, equality, hash, repr and immutability."""
    fields = dataclasses.fields(cls)
    if any(f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING or not f.init
           for f in fields):  # pragma: no cover - guarded for future fields
        raise TypeError(f"{cls.__name__}: _fast_slots_init supports plain fields without defaults")
    names = [f.name for f in fields]
    ns = {f"_set_{n}": cls.__dict__[n].__set__ for n in names}
    src = f"def __init__(self, {', '.join(names)}):\n" + "".join(f"    _set_{n}(self, {n})\n" for n in names)
    exec(src, ns)  # noqa: S102 - generated from the dataclass' own field names
    init = ns["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    cls.__init__ = init
    return cls


@_fast_slots_init
@dataclass(frozen=True, slots=True)
class FinCommand:
    """Set-points (rad, rpm) and the rolling counter 0..15."""

    rudder_rad: float
    stern_rad: float
    bow_port_rad: float
    bow_stbd_rad: float
    prop_rpm: float
    counter: int


@_fast_slots_init
@dataclass(frozen=True, slots=True)
class FinStatus:
    """Measured fin positions (rad) and propeller speed (rpm), fault flags (FAULT_*), the echoed counter."""

    rudder_rad: float
    stern_rad: float
    bow_port_rad: float
    bow_stbd_rad: float
    prop_rpm: float
    faults: int
    counter: int


@_fast_slots_init
@dataclass(frozen=True, slots=True)
class FinHeartbeat:
    """Fin node liveness: state, uptime (s), saturating counts of rejected commands, rolling counter."""

    state: NodeState
    uptime_s: int
    rejected_corrupt: int
    rejected_stale: int
    rejected_range: int
    counter: int


def next_counter(counter: int) -> int:
    return (counter + 1) % COUNTER_MODULO


# -- CRC-8/SAE-J1850 ------------------------------------------------------------------------------------------
CRC8_POLY = 0x1D
CRC8_INIT = 0xFF
CRC8_XOROUT = 0xFF


def _crc8_table(poly: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        c = byte
        for _ in range(8):
            c = ((c << 1) ^ poly) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        table.append(c)
    return tuple(table)


CRC8_TABLE = _crc8_table(CRC8_POLY)


def crc8_sae_j1850(data: Iterable[int], init: int = CRC8_INIT) -> int:
    """Plain CRC-8/SAE-J1850 (check value of b"123456789" is 0x4B)."""
    c = init
    for b in data:
        c = CRC8_TABLE[c ^ b]
    return c ^ CRC8_XOROUT


def frame_checksum(frame_id: int, payload: bytes | bytearray, checksum_byte: int = 7) -> int:
    """The checksum the DBC defines: CRC-8/SAE-J1850 over id low byte, id high byte and every data byte except
    the checksum byte (reference implementation; the fast path unrolls the same computation)."""
    body = [frame_id & 0xFF, (frame_id >> 8) & 0xFF]
    body += [b for i, b in enumerate(payload) if i != checksum_byte]
    return crc8_sae_j1850(body)


# -- fast path generated from the cantools definitions ---------------------------------------------------------
@dataclass(frozen=True)
class SignalLayout:
    """Where and how one signal sits in a frame, read from a cantools Signal."""

    name: str
    shift: int  # position of the raw value's least significant bit in the frame word
    length: int
    big_endian: bool  # the frame word is int.from_bytes(data, "big") for these, "little" otherwise
    signed: bool
    scale: float
    offset: float
    kind: str  # "identity", "linear_int" or "linear": which cantools conversion to mirror
    raw_min: int  # DBC [min|max] in raw units
    raw_max: int
    bits_min: int  # what the bits can hold
    bits_max: int


def _layout(signal: cantools.database.can.Signal, frame_bits: int) -> SignalLayout:
    conv = signal.conversion
    if isinstance(conv, NamedSignalConversion):
        conv = conv._conversion  # the numeric conversion under the value table
    if conv.is_float or signal.is_float:
        raise NotImplementedError(f"signal {signal.name}: IEEE float signals have no fast path")
    if signal.multiplexer_ids or signal.is_multiplexer:
        raise NotImplementedError(f"signal {signal.name}: multiplexed signals have no fast path")
    kind = {IdentityConversion: "identity", LinearIntegerConversion: "linear_int", LinearConversion: "linear"}.get(
        type(conv)
    )
    if kind is None:
        raise NotImplementedError(f"signal {signal.name}: conversion {conv!r} has no fast path")
    n = signal.length
    if signal.byte_order == "little_endian":
        shift, big = signal.start, False
    else:  # cantools' sawtooth start bit -> network (msb-first) bit number of the msb
        msb = 8 * (signal.start // 8) + (7 - signal.start % 8)
        shift, big = frame_bits - (msb + n), True
    bits_min, bits_max = (-(1 << (n - 1)), (1 << (n - 1)) - 1) if signal.is_signed else (0, (1 << n) - 1)
    scale, offset = conv.scale, conv.offset
    lo = bits_min if signal.minimum is None else math.ceil((signal.minimum - offset) / scale - 1e-6)
    hi = bits_max if signal.maximum is None else math.floor((signal.maximum - offset) / scale + 1e-6)
    if scale < 0:
        lo, hi = hi, lo
    return SignalLayout(
        signal.name, shift, n, big, signal.is_signed, scale, offset, kind,
        max(lo, bits_min), min(hi, bits_max), bits_min, bits_max,
    )


class FastFrame:
    """Straight-line pack/unpack of one DBC message, generated once from its cantools definition.

    pack(*values) takes the signals named in ``order`` (DBC units) and returns the frame bytes with the
    checksum filled in; unpack(data) checks length, checksum and ranges and returns the values in ``order``.
    Signals in ``reject`` raise FrameError("range") when out of [min|max] at pack time; the others saturate.
    """

    def __init__(self, message: cantools.database.can.Message, order: tuple[str, ...], *,
                 checksum: str | None = "checksum", reject: Iterable[str] = ()) -> None:
        self.name = message.name
        self.frame_id = message.frame_id
        self.length = message.length
        self.order = tuple(order)
        bits = 8 * self.length
        layouts = {s.name: _layout(s, bits) for s in message.signals}
        missing = [n for n in self.order if n not in layouts]
        if missing:
            raise KeyError(f"{message.name}: no signal(s) {missing} in the DBC")
        rest = set(layouts) - set(self.order) - ({checksum} if checksum else set())
        if rest:
            raise KeyError(f"{message.name}: signal(s) {sorted(rest)} not covered by the codec")
        self.layouts = layouts
        self.checksum_byte: int | None = None
        if checksum is not None:
            c = layouts[checksum]
            if c.length != 8 or c.shift % 8 or c.signed or c.kind != "identity" or c.big_endian:
                raise ValueError(f"{message.name}.{checksum}: the checksum must be a byte-aligned unsigned byte")
            self.checksum_byte = c.shift // 8
        self.source = self._generate(tuple(reject))
        ns: dict = {"FrameError": FrameError, "T": CRC8_TABLE, "round": round}
        for i, name in enumerate(self.order):
            ns[f"S{i}"] = layouts[name].scale
            ns[f"O{i}"] = layouts[name].offset
        exec(compile(self.source, f"<fast {message.name}>", "exec"), ns)
        self.pack: Callable[..., bytes] = ns["pack"]
        self.unpack: Callable[[bytes | bytearray], tuple] = ns["unpack"]

    def _generate(self, reject: tuple[str, ...]) -> str:
        n, L = self.length, self.layouts
        args = ", ".join(f"v{i}" for i in range(len(self.order)))
        pk = [f"def pack({args}):", "    try:"]
        words: dict[bool, list[str]] = {False: [], True: []}
        for i, name in enumerate(self.order):
            s = L[name]
            if s.kind == "identity":
                expr = f"round(v{i})"
            elif s.kind == "linear_int":  # mirror cantools' divmod precision guard
                d = f"(v{i} - O{i})" if s.offset else f"v{i}"
                expr = f"round(_q if _m == 0 else _d / S{i})"
                pk.append(f"        _d = {d}; _q, _m = divmod(_d, S{i})")
            else:
                expr = f"round((v{i} - O{i}) / S{i})" if s.offset else f"round(v{i} / S{i})"
            pk.append(f"        r{i} = {expr}")
            if name in reject:
                pk.append(f"        if not {s.raw_min} <= r{i} <= {s.raw_max}: "
                          f"raise FrameError('range', '{self.name}.{name} out of range')")
            else:
                pk.append(f"        if r{i} < {s.raw_min}: r{i} = {s.raw_min}")
                pk.append(f"        elif r{i} > {s.raw_max}: r{i} = {s.raw_max}")
            mask = (1 << s.length) - 1
            term = f"(r{i} & {mask:#x})" if s.signed else f"r{i}"
            words[s.big_endian].append(f"({term} << {s.shift})" if s.shift else term)
        pk.append("    except (ValueError, OverflowError, TypeError) as e:")
        pk.append("        if isinstance(e, FrameError): raise")
        pk.append(f"        raise FrameError('range', '{self.name}: ' + str(e)) from None")
        lw = " | ".join(words[False]) or "0"
        if words[True]:
            bw = " | ".join(words[True])
            pk.append(f"    w = {lw} | int.from_bytes(({bw}).to_bytes({n}, 'big'), 'little')")
        else:
            pk.append(f"    w = {lw}")
        cb = self.checksum_byte
        if cb is None:
            pk.append(f"    return w.to_bytes({n}, 'little')")
        else:
            pk.append(f"    b = w.to_bytes({n}, 'little')")
            pk.append(f"    c = {self._crc_seed()}")
            for k in range(n):
                if k != cb:
                    pk.append(f"    c = T[c ^ b[{k}]]")
            pk.append(f"    return b[:{cb}] + bytes((c ^ {CRC8_XOROUT},)) + b[{cb + 1}:]" if cb < n - 1
                      else f"    return b[:{cb}] + bytes((c ^ {CRC8_XOROUT},))")

        up = ["def unpack(data):",
              f"    if len(data) != {n}: raise FrameError('length', '{self.name}: %d bytes, expected {n}' % len(data))"]
        if cb is not None:
            up.append(f"    c = {self._crc_seed()}")
            for k in range(n):
                if k != cb:
                    up.append(f"    c = T[c ^ data[{k}]]")
            up.append(f"    if c ^ {CRC8_XOROUT} != data[{cb}]: "
                      f"raise FrameError('checksum', '{self.name}: checksum mismatch')")
        if words[False]:
            up.append("    w = int.from_bytes(data, 'little')")
        if words[True]:
            up.append("    bw = int.from_bytes(data, 'big')")
        outs = []
        for i, name in enumerate(self.order):
            s = L[name]
            src = "bw" if s.big_endian else "w"
            mask = (1 << s.length) - 1
            up.append(f"    r{i} = ({src} >> {s.shift}) & {mask:#x}" if s.shift else f"    r{i} = {src} & {mask:#x}")
            if s.signed:
                up.append(f"    if r{i} & {1 << (s.length - 1):#x}: r{i} -= {1 << s.length:#x}")
            checks = []
            if s.raw_min > s.bits_min:
                checks.append(f"r{i} < {s.raw_min}")
            if s.raw_max < s.bits_max:
                checks.append(f"r{i} > {s.raw_max}")
            if checks:
                up.append(f"    if {' or '.join(checks)}: raise FrameError('range', '{self.name}.{name} out of range')")
            if s.kind == "identity":
                outs.append(f"r{i}")
            else:
                outs.append(f"r{i} * S{i} + O{i}" if s.offset else f"r{i} * S{i}")
        up.append(f"    return ({', '.join(outs)},)")
        return "\n".join(pk + [""] + up) + "\n"

    def _crc_seed(self) -> int:
        """CRC state after the two id bytes (a constant per frame)."""
        c = CRC8_INIT
        for b in (self.frame_id & 0xFF, (self.frame_id >> 8) & 0xFF):
            c = CRC8_TABLE[c ^ b]
        return c


# -- the codec -------------------------------------------------------------------------------------------------
CMD_SIGNALS = ("rudder_deg", "stern_deg", "bow_port_deg", "bow_stbd_deg", "prop_rpm", "counter")
STATUS_SIGNALS = ("rudder_meas_deg", "stern_meas_deg", "bow_port_meas_deg", "bow_stbd_meas_deg",
                  "prop_meas_rpm") + tuple(n for n, _ in FAULT_SIGNALS) + ("counter",)
HEARTBEAT_SIGNALS = ("node_state", "uptime_s", "rejected_corrupt", "rejected_stale", "rejected_range", "counter")


class FinCodec:
    """Encode and decode the fin frames. Loads the DBC once; every call uses the generated fast path."""

    def __init__(self, dbc_path: Path | str = DEFAULT_DBC) -> None:
        self.dbc_path = str(dbc_path)
        # a .dbc file loads as a CAN database (load_file's diagnostics alternative is for .cdd files)
        self.db = cast(cantools.database.Database, cantools.database.load_file(self.dbc_path, strict=True))
        self.cmd_frame = FastFrame(self.db.get_message_by_frame_id(FIN_CMD_ID), CMD_SIGNALS, reject=("counter",))
        self.status_frame = FastFrame(self.db.get_message_by_frame_id(FIN_STATUS_ID), STATUS_SIGNALS,
                                      reject=("counter",))
        self.heartbeat_frame = FastFrame(self.db.get_message_by_frame_id(FIN_HEARTBEAT_ID), HEARTBEAT_SIGNALS,
                                         reject=("node_state", "counter"))
        for f in (self.cmd_frame, self.status_frame, self.heartbeat_frame):
            if f.length != 8:
                raise ValueError(f"{self.dbc_path}: {f.name} must be 8 bytes")
        self._pack_cmd = self.cmd_frame.pack
        self._unpack_cmd = self.cmd_frame.unpack
        self._pack_status = self.status_frame.pack
        self._unpack_status = self.status_frame.unpack

    # FIN_CMD
    def encode_command(self, cmd: FinCommand) -> can.Message:
        data = self._pack_cmd(cmd.rudder_rad * _R2D, cmd.stern_rad * _R2D, cmd.bow_port_rad * _R2D,
                              cmd.bow_stbd_rad * _R2D, cmd.prop_rpm, cmd.counter)
        return can.Message(arbitration_id=FIN_CMD_ID, is_extended_id=False, dlc=8, data=data, check=False)

    def command_data(self, rudder_rad: float, stern_rad: float, bow_port_rad: float, bow_stbd_rad: float,
                     prop_rpm: float, counter: int) -> bytes:
        """The 8 data bytes of FIN_CMD (what encode_command puts in its frame), without the dataclass and the
        can.Message: for a bus's data_frame_sender."""
        return self._pack_cmd(rudder_rad * _R2D, stern_rad * _R2D, bow_port_rad * _R2D, bow_stbd_rad * _R2D,
                              prop_rpm, counter)

    def decode_command(self, msg: can.Message) -> FinCommand:
        if (msg.arbitration_id != FIN_CMD_ID or msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame
                or msg.is_fd):
            _check_id(msg, FIN_CMD_ID, "FIN_CMD")  # raises
        r, s, bp, bs, rpm, counter = self._unpack_cmd(msg.data)
        return FinCommand(r * _D2R, s * _D2R, bp * _D2R, bs * _D2R, float(rpm), counter)

    # FIN_STATUS
    def encode_status(self, st: FinStatus) -> can.Message:
        data = self.status_data(st.rudder_rad, st.stern_rad, st.bow_port_rad, st.bow_stbd_rad, st.prop_rpm,
                                st.faults, st.counter)
        return can.Message(arbitration_id=FIN_STATUS_ID, is_extended_id=False, dlc=8, data=data, check=False)

    def status_data(self, rudder_rad: float, stern_rad: float, bow_port_rad: float, bow_stbd_rad: float,
                    prop_rpm: float, faults: int, counter: int) -> bytes:
        """The 8 data bytes of FIN_STATUS (what encode_status puts in its frame), without the dataclass."""
        f = faults
        if f != f & ALL_FAULTS:
            raise FrameError("range", f"FIN_STATUS: unknown fault bits {f & ~ALL_FAULTS:#x}")
        return self._pack_status(rudder_rad * _R2D, stern_rad * _R2D, bow_port_rad * _R2D, bow_stbd_rad * _R2D,
                                 prop_rpm, f & 1, (f >> 1) & 1, (f >> 2) & 1, (f >> 3) & 1, counter)

    def decode_status(self, msg: can.Message) -> FinStatus:
        _check_id(msg, FIN_STATUS_ID, "FIN_STATUS")
        r, s, bp, bs, rpm, f0, f1, f2, f3, counter = self._unpack_status(msg.data)
        return FinStatus(r * _D2R, s * _D2R, bp * _D2R, bs * _D2R, float(rpm),
                         f0 | (f1 << 1) | (f2 << 2) | (f3 << 3), counter)

    # FIN_HEARTBEAT
    def encode_heartbeat(self, hb: FinHeartbeat) -> can.Message:
        data = self.heartbeat_frame.pack(int(hb.state), hb.uptime_s, hb.rejected_corrupt, hb.rejected_stale,
                                         hb.rejected_range, hb.counter)
        return can.Message(arbitration_id=FIN_HEARTBEAT_ID, is_extended_id=False, dlc=8, data=data, check=False)

    def decode_heartbeat(self, msg: can.Message) -> FinHeartbeat:
        _check_id(msg, FIN_HEARTBEAT_ID, "FIN_HEARTBEAT")
        state, up, rc, rs, rr, counter = self.heartbeat_frame.unpack(msg.data)
        return FinHeartbeat(NodeState(state), up, rc, rs, rr, counter)

    def decode(self, msg: can.Message) -> FinCommand | FinStatus | FinHeartbeat:
        """Decode any fin frame by its id; other ids raise FrameError("id")."""
        fid = msg.arbitration_id
        if fid == FIN_CMD_ID:
            return self.decode_command(msg)
        if fid == FIN_STATUS_ID:
            return self.decode_status(msg)
        if fid == FIN_HEARTBEAT_ID:
            return self.decode_heartbeat(msg)
        raise FrameError("id", f"{fid:#x} is not a fin frame")


def _check_id(msg: can.Message, frame_id: int, name: str) -> None:
    if (msg.arbitration_id != frame_id or msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame
            or msg.is_fd):
        raise FrameError("id", f"expected {name} ({frame_id:#x}, standard data frame), got {msg.arbitration_id:#x}"
                               f"{' extended' if msg.is_extended_id else ''}{' remote' if msg.is_remote_frame else ''}"
                               f"{' error' if msg.is_error_frame else ''}{' fd' if msg.is_fd else ''}")


class CounterTracker:
    """Receiver-side check of a 4-bit rolling counter.

    A frame is accepted when its counter advances the last accepted one by 1..max_delta (mod 16): a delta of
    k > 1 means k - 1 frames were lost. A repeated counter (delta 0) or one further ahead (which, mod 16, is an
    older frame) raises FrameError("stale") and is not adopted. After a burst of lost frames (a delta of
    max_delta + 1 .. 7: ahead, not behind), two consecutive such frames resynchronise the tracker on the
    second. Frames behind the last accepted one (a delta of 0 or 8..15: repeats, replays, a stale spoofer)
    never resynchronise it, even two consecutive ones: a sender that restarted is taken back by `reset`, which
    the receiver calls when the sender has been silent for its command timeout (sitl.fin_node).
    """

    def __init__(self, max_delta: int = 3, modulo: int = COUNTER_MODULO) -> None:
        if not 1 <= max_delta < modulo // 2:
            raise ValueError(f"max_delta must be in 1..{modulo // 2 - 1}")
        self.max_delta = max_delta
        self.modulo = modulo
        self.last: int | None = None
        self._candidate: int | None = None
        self.lost = 0
        self.stale = 0

    def reset(self) -> None:
        self.last = None
        self._candidate = None

    def check(self, counter: int) -> int:
        """Accept `counter` and return how many frames were lost before it, or raise FrameError("stale")."""
        if not 0 <= counter < self.modulo:
            raise FrameError("range", f"counter {counter} outside 0..{self.modulo - 1}")
        if self.last is None:
            self.last, self._candidate = counter, None
            return 0
        delta = (counter - self.last) % self.modulo
        if 1 <= delta <= self.max_delta:
            self.last, self._candidate = counter, None
            self.lost += delta - 1
            return delta - 1
        ahead = delta < self.modulo // 2  # (delta 0 is a repeat: behind)
        if ahead and delta and self._candidate is not None and (counter - self._candidate) % self.modulo == 1:
            self.last, self._candidate = counter, None
            return 0
        self._candidate = counter if ahead and delta else None
        self.stale += 1
        why = "repeated" if delta == 0 else "out of sequence"
        raise FrameError("stale", f"counter {counter} after {self.last} ({why})")
