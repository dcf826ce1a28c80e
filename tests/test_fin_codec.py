"""The fin DBC and codec: layout, round trips, fast path == cantools bit for bit, checksum, rejections,
saturation, counters, and cantools' own candump decoding."""
from __future__ import annotations

import io
import math
import random
import sys
import time

import can
import cantools
import pytest

from drivers.fin_codec import (
    ALL_FAULTS,
    DEFAULT_DBC,
    FAULT_ACTUATOR,
    FAULT_FRAME_ERROR,
    FAULT_STALE_COUNTER,
    FAULT_TIMEOUT_NEUTRAL,
    FIN_CMD_ID,
    FIN_HEARTBEAT_ID,
    FIN_STATUS_ID,
    CounterTracker,
    FastFrame,
    FinCodec,
    FinCommand,
    FinHeartbeat,
    FinStatus,
    FrameError,
    NodeState,
    crc8_sae_j1850,
    frame_checksum,
    next_counter,
)

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def codec() -> FinCodec:
    return FinCodec()


@pytest.fixture(scope="module")
def db(codec) -> cantools.database.can.Database:
    return codec.db


# -- the DBC ---------------------------------------------------------------------------------------------------
def test_dbc_layout_meets_the_requirements(db):
    cmd, status, hb = (db.get_message_by_frame_id(i) for i in (FIN_CMD_ID, FIN_STATUS_ID, FIN_HEARTBEAT_ID))
    assert (cmd.name, status.name, hb.name) == ("FIN_CMD", "FIN_STATUS", "FIN_HEARTBEAT")
    for m in (cmd, status, hb):
        assert m.length == 8 and not m.is_extended_frame and m.comment
        assert sum(s.length for s in m.signals) <= 64
        for s in m.signals:
            assert s.comment, f"{m.name}.{s.name} has no comment"
            assert s.minimum is not None and s.maximum is not None
        chk = m.get_signal_by_name("checksum")
        assert (chk.start, chk.length) == (56, 8) and "CRC-8/SAE-J1850" in chk.comment
        assert "0x1D" in chk.comment and "init 0xFF" in chk.comment and "xorout 0xFF" in chk.comment
        assert m.get_signal_by_name("counter").length == 4
    for name in ("rudder_deg", "stern_deg", "bow_port_deg", "bow_stbd_deg"):
        s = cmd.get_signal_by_name(name)
        assert s.unit == "deg" and s.scale <= 0.05 and s.is_signed
        assert s.minimum <= -25 and s.maximum >= 25
        assert -(2 ** (s.length - 1)) * s.scale <= s.minimum and (2 ** (s.length - 1) - 1) * s.scale >= s.maximum
    rpm = cmd.get_signal_by_name("prop_rpm")
    assert rpm.unit == "rpm" and rpm.is_signed and rpm.minimum <= -1600 and rpm.maximum >= 1600
    assert (2 ** (rpm.length - 1) - 1) * rpm.scale >= rpm.maximum
    faults = {s.name for s in status.signals if s.name.startswith("fault_")}
    assert faults == {"fault_timeout_neutral", "fault_frame_error", "fault_stale_counter", "fault_actuator"}
    assert hb.get_signal_by_name("node_state").choices == {0: "booting", 1: "ok", 2: "timeout_neutral", 3: "fault"}
    assert (cmd.cycle_time, status.cycle_time, hb.cycle_time) == (20, 20, 1000)


def test_crc8_is_sae_j1850_with_the_id_mixed_in(codec):
    assert crc8_sae_j1850(b"123456789") == 0x4B  # the catalogue check value of CRC-8/SAE-J1850
    msg = codec.encode_command(FinCommand(0.1, -0.1, 0.0, 0.2, 900.0, 3))
    assert msg.data[7] == frame_checksum(FIN_CMD_ID, msg.data)
    assert msg.data[7] == crc8_sae_j1850(bytes([0x20, 0x01]) + bytes(msg.data[:7]))
    # the same payload under another id fails: the id is part of the checksum
    with pytest.raises(FrameError) as err:
        codec.decode_status(can.Message(arbitration_id=FIN_STATUS_ID, is_extended_id=False, data=msg.data))
    assert err.value.kind == "checksum"


# -- round trips -----------------------------------------------------------------------------------------------
LIMIT_COMMANDS = [
    FinCommand(0.0, 0.0, 0.0, 0.0, 0.0, 0),
    FinCommand(25 * DEG, -25 * DEG, 25 * DEG, -25 * DEG, 2000.0, 15),
    FinCommand(-25 * DEG, 25 * DEG, -25 * DEG, 25 * DEG, -2000.0, 0),
    FinCommand(20 * DEG, -20 * DEG, 0.05 * DEG, -0.05 * DEG, 1500.0, 7),
    FinCommand(0.025 * DEG, -0.0249 * DEG, 1e-9, -1e-9, 1.0, 8),
]


@pytest.mark.parametrize("cmd", LIMIT_COMMANDS)
def test_command_round_trip_at_limits(codec, cmd):
    back = codec.decode_command(codec.encode_command(cmd))
    for f in ("rudder_rad", "stern_rad", "bow_port_rad", "bow_stbd_rad"):
        assert abs(getattr(back, f) - getattr(cmd, f)) <= 0.025 * DEG + 1e-12
    assert back.prop_rpm == round(cmd.prop_rpm) and back.counter == cmd.counter
    assert isinstance(back.prop_rpm, float) and isinstance(back.counter, int)


def test_random_round_trips_within_half_a_resolution(codec):
    rng = random.Random(1)
    for _ in range(2000):
        fins = [rng.uniform(-25, 25) * DEG for _ in range(4)]
        cmd = FinCommand(*fins, rng.uniform(-2000, 2000), rng.randrange(16))
        back = codec.decode_command(codec.encode_command(cmd))
        assert max(abs(a - b) for a, b in zip(fins, (back.rudder_rad, back.stern_rad, back.bow_port_rad,
                                                       back.bow_stbd_rad))) <= 0.025 * DEG + 1e-12
        assert abs(back.prop_rpm - cmd.prop_rpm) <= 0.5 and back.counter == cmd.counter
        meas = [rng.uniform(-25.6, 25.5) * DEG for _ in range(4)]
        st = FinStatus(*meas, rng.uniform(-2000, 2000), rng.randrange(16), rng.randrange(16))
        sb = codec.decode_status(codec.encode_status(st))
        assert max(abs(a - b) for a, b in zip(meas, (sb.rudder_rad, sb.stern_rad, sb.bow_port_rad,
                                                     sb.bow_stbd_rad))) <= 0.05 * DEG + 1e-12
        assert abs(sb.prop_rpm - st.prop_rpm) <= 0.5 and (sb.faults, sb.counter) == (st.faults, st.counter)


def test_resolution_is_one_step(codec):
    a = codec.decode_command(codec.encode_command(FinCommand(10 * DEG, 0, 0, 0, 0, 0)))
    b = codec.decode_command(codec.encode_command(FinCommand(10.05 * DEG, 0, 0, 0, 0, 0)))
    assert b.rudder_rad - a.rudder_rad == pytest.approx(0.05 * DEG, abs=1e-12)


@pytest.mark.parametrize("flag", [FAULT_TIMEOUT_NEUTRAL, FAULT_FRAME_ERROR, FAULT_STALE_COUNTER, FAULT_ACTUATOR,
                                  ALL_FAULTS, 0])
def test_status_fault_flags_round_trip(codec, flag):
    st = FinStatus(0.1, 0.2, -0.3, 0.0, -350.0, flag, 9)
    msg = codec.encode_status(st)
    assert codec.decode_status(msg).faults == flag
    decoded = codec.db.decode_message(FIN_STATUS_ID, msg.data, decode_choices=False)
    assert decoded["fault_actuator"] == bool(flag & FAULT_ACTUATOR)
    assert decoded["fault_timeout_neutral"] == bool(flag & FAULT_TIMEOUT_NEUTRAL)


def test_heartbeat_round_trip(codec):
    hb = FinHeartbeat(NodeState.TIMEOUT_NEUTRAL, 86400 * 30, 3, 0, 255, 14)
    back = codec.decode_heartbeat(codec.encode_heartbeat(hb))
    assert back == hb and isinstance(back.state, NodeState)
    assert codec.decode(codec.encode_heartbeat(hb)) == hb


# -- fast path == cantools -------------------------------------------------------------------------------------
def _random_raw(layout, rng):
    return rng.randint(layout.raw_min, layout.raw_max)


@pytest.mark.parametrize("attr", ["cmd_frame", "status_frame", "heartbeat_frame"])
def test_fast_path_equals_cantools_bit_for_bit(codec, attr):
    frame: FastFrame = getattr(codec, attr)
    msg = codec.db.get_message_by_name(frame.name)
    rng = random.Random(hash(attr) & 0xFFFF)
    for i in range(1500):
        values = []
        for name in frame.order:
            s, lay = msg.get_signal_by_name(name), frame.layouts[name]
            raw = _random_raw(lay, rng)
            if i % 2 and lay.kind != "identity":  # off-grid physical values: both must round alike
                lo, hi = sorted((s.minimum, s.maximum))
                values.append(rng.uniform(lo, hi))
            else:
                values.append(s.conversion.raw_to_scaled(raw, decode_choices=False))
        ours = frame.pack(*values)
        signals = dict(zip(frame.order, values))
        signals["checksum"] = 0
        body = msg.encode(signals, strict=True)
        signals["checksum"] = frame_checksum(frame.frame_id, body)
        theirs = msg.encode(signals, strict=True)
        assert ours == theirs, (frame.name, values)
        decoded = msg.decode(theirs, decode_choices=False)
        back = frame.unpack(theirs)
        assert back == tuple(decoded[n] for n in frame.order)
        assert [type(x) for x in back] == [type(decoded[n]) for n in frame.order]

    # arbitrary payloads with a valid checksum: decoded identically, or rejected exactly when out of range
    for _ in range(1500):
        body = bytearray(rng.randbytes(8))
        body[7] = frame_checksum(frame.frame_id, body)
        decoded = msg.decode(bytes(body), decode_choices=False)
        out_of_range = any(not msg.get_signal_by_name(n).minimum - 1e-9 <= decoded[n]
                           <= msg.get_signal_by_name(n).maximum + 1e-9 for n in frame.order)
        if out_of_range:
            with pytest.raises(FrameError) as err:
                frame.unpack(body)
            assert err.value.kind == "range"
        else:
            assert frame.unpack(body) == tuple(decoded[n] for n in frame.order)


MIXED_DBC = """VERSION ""
NS_ :
BS_:
BU_: A B
BO_ 1809 MIXED: 8 A
 SG_ be_signed : 7|11@0- (0.25,-3) [-259|252.75] "x" B
 SG_ be_small : 12|3@0+ (1,0) [0|7] "" B
 SG_ le_word : 16|16@1+ (2,100) [100|131170] "y" B
 SG_ le_neg : 32|9@1- (0.5,0) [-128|127.5] "z" B
 SG_ be_tail : 55|16@0+ (1,-5) [-5|65530] "" B
"""


def test_fast_path_reads_big_endian_and_offsets_from_cantools(tmp_path):
    path = tmp_path / "mixed.dbc"
    path.write_text(MIXED_DBC)
    msg = cantools.database.load_file(str(path)).get_message_by_name("MIXED")
    order = tuple(s.name for s in msg.signals)
    frame = FastFrame(msg, order, checksum=None)
    rng = random.Random(7)
    for _ in range(1000):
        values = [s.conversion.raw_to_scaled(_random_raw(frame.layouts[s.name], rng), False) for s in msg.signals]
        theirs = msg.encode(dict(zip(order, values)))
        assert frame.pack(*values) == theirs
        assert frame.unpack(theirs) == tuple(msg.decode(theirs)[n] for n in order)


# -- checksum, length, id --------------------------------------------------------------------------------------
def test_checksum_catches_every_single_bit_flip(codec):
    frames = [
        (codec.encode_command(FinCommand(0.2, -0.1, 0.05, -0.3, 1234.0, 11)), codec.decode_command),
        (codec.encode_command(FinCommand(0, 0, 0, 0, 0, 0)), codec.decode_command),
        (codec.encode_status(FinStatus(0.1, 0.1, -0.1, 0.2, -800.0, FAULT_ACTUATOR, 4)), codec.decode_status),
        (codec.encode_heartbeat(FinHeartbeat(NodeState.OK, 1000, 1, 2, 3, 5)), codec.decode_heartbeat),
    ]
    for msg, decode in frames:
        for bit in range(64):
            data = bytearray(msg.data)
            data[bit // 8] ^= 1 << (bit % 8)
            bad = can.Message(arbitration_id=msg.arbitration_id, is_extended_id=False, data=data)
            with pytest.raises(FrameError) as err:
                decode(bad)
            assert err.value.kind == "checksum", bit


@pytest.mark.parametrize("n", [0, 1, 7, 9])
def test_wrong_length_is_rejected(codec, n):
    good = codec.encode_command(FinCommand(0.1, 0, 0, 0, 100.0, 1)).data
    data = (bytes(good) + b"\x00")[:n] if n <= 9 else bytes(n)
    with pytest.raises(FrameError) as err:
        codec.decode_command(can.Message(arbitration_id=FIN_CMD_ID, is_extended_id=False, data=data,
                                         is_fd=n > 8))
    assert err.value.kind == ("id" if n > 8 else "length")
    with pytest.raises(FrameError) as err:
        codec.cmd_frame.unpack(bytes(n))
    assert err.value.kind == "length"


@pytest.mark.parametrize("kw", [dict(arbitration_id=FIN_STATUS_ID), dict(arbitration_id=0x7FF),
                                dict(is_extended_id=True), dict(is_remote_frame=True),
                                dict(is_error_frame=True)])
def test_wrong_id_or_frame_type_is_rejected(codec, kw):
    good = codec.encode_command(FinCommand(0.1, 0, 0, 0, 100.0, 1))
    fields = dict(arbitration_id=FIN_CMD_ID, is_extended_id=False, data=good.data)
    fields.update(kw)
    if kw.get("is_remote_frame"):
        fields.update(data=None, dlc=8)
    with pytest.raises(FrameError) as err:
        codec.decode_command(can.Message(**fields))
    assert err.value.kind == "id"
    if "arbitration_id" in kw and kw["arbitration_id"] == 0x7FF:
        with pytest.raises(FrameError):
            codec.decode(can.Message(**fields))


# -- range policy: senders saturate finite values, receivers reject --------------------------------------------
def test_encoder_saturates_finite_values_to_the_dbc_range(codec):
    back = codec.decode_command(codec.encode_command(FinCommand(40 * DEG, -1e9, 25.03 * DEG, -3.0, 1e6, 2)))
    assert back.rudder_rad == pytest.approx(25 * DEG) and back.stern_rad == pytest.approx(-25 * DEG)
    assert back.bow_port_rad == pytest.approx(25 * DEG) and back.bow_stbd_rad == pytest.approx(-25 * DEG)
    assert back.prop_rpm == 2000.0
    st = codec.decode_status(codec.encode_status(FinStatus(1.0, -1.0, 0, 0, -9999.0, 0, 0)))
    assert st.rudder_rad == pytest.approx(25.5 * DEG) and st.stern_rad == pytest.approx(-25.6 * DEG)
    assert st.prop_rpm == -2000.0
    hb = codec.decode_heartbeat(codec.encode_heartbeat(FinHeartbeat(NodeState.OK, 10**9, 300, 256, 10**6, 0)))
    assert (hb.uptime_s, hb.rejected_corrupt, hb.rejected_stale, hb.rejected_range) == (2**24 - 1, 255, 255, 255)


@pytest.mark.parametrize("cmd", [
    FinCommand(math.nan, 0, 0, 0, 0, 0),
    FinCommand(0, math.inf, 0, 0, 0, 0),
    FinCommand(0, 0, 0, 0, -math.inf, 0),
    FinCommand(0, 0, 0, 0, 0, 16),
    FinCommand(0, 0, 0, 0, 0, -1),
])
def test_encoder_rejects_nonfinite_values_and_bad_counters(codec, cmd):
    with pytest.raises(FrameError) as err:
        codec.encode_command(cmd)
    assert err.value.kind == "range"


def test_encoder_rejects_unknown_fault_bits_and_states(codec):
    with pytest.raises(FrameError) as err:
        codec.encode_status(FinStatus(0, 0, 0, 0, 0, 0x10, 0))
    assert err.value.kind == "range"
    with pytest.raises(FrameError) as err:
        codec.encode_heartbeat(FinHeartbeat(7, 0, 0, 0, 0, 0))  # type: ignore[arg-type]
    assert err.value.kind == "range"


def _with_checksum(frame_id, data):
    data = bytearray(data)
    data[7] = frame_checksum(frame_id, data)
    return can.Message(arbitration_id=frame_id, is_extended_id=False, data=data)


def test_decoder_rejects_out_of_range_raw_values(codec, db):
    m = db.get_message_by_name("FIN_CMD")
    raw = m.encode({"rudder_deg": 0, "stern_deg": 0, "bow_port_deg": 0, "bow_stbd_deg": 0, "prop_rpm": 0,
                    "counter": 0, "checksum": 0})
    word = int.from_bytes(raw, "little") | 510  # rudder raw 510 = 25.5 deg > 25
    with pytest.raises(FrameError) as err:
        codec.decode_command(_with_checksum(FIN_CMD_ID, word.to_bytes(8, "little")))
    assert err.value.kind == "range" and "rudder" in str(err.value)
    word = int.from_bytes(raw, "little") | (2047 << 40)  # prop 2047 rpm > 2000
    with pytest.raises(FrameError) as err:
        codec.decode_command(_with_checksum(FIN_CMD_ID, word.to_bytes(8, "little")))
    assert err.value.kind == "range"
    with pytest.raises(FrameError) as err:  # node state 5 is not defined
        codec.decode_heartbeat(_with_checksum(FIN_HEARTBEAT_ID, bytes([5, 0, 0, 0, 0, 0, 0, 0])))
    assert err.value.kind == "range"


# -- counters --------------------------------------------------------------------------------------------------
def test_counter_tracker_flags_repeated_and_old_counters():
    t = CounterTracker(max_delta=3)
    assert t.check(14) == 0 and t.check(15) == 0 and t.check(0) == 0  # wraps
    for stale in (0, 15, 13, 8, 4):  # repeated, or older (ahead by more than max_delta mod 16)
        with pytest.raises(FrameError) as err:
            t.check(stale)
        assert err.value.kind == "stale"
        t._candidate = None  # independent probes
    assert t.check(3) == 2 and t.lost == 2  # two frames lost, then accepted
    assert t.check(next_counter(3)) == 0
    assert t.stale == 5


def test_counter_tracker_resynchronises_after_a_burst_loss_but_never_on_frames_behind():
    t = CounterTracker()
    for c in (5, 6, 7):
        t.check(c)
    with pytest.raises(FrameError):
        t.check(13)  # 6 ahead: 5 frames lost in a burst
    assert t.check(14) == 0 and t.last == 14  # the next consecutive one resynchronises
    for pair in ((12, 13), (13, 14)):  # behind (replays, a stale spoofer): never, even in sequence
        for c in pair:
            with pytest.raises(FrameError, match="stale"):
                t.check(c)
    assert t.last == 14 and t.check(15) == 0
    t.reset()  # a restarted sender, after its silence (the node's command timeout)
    assert t.check(3) == 0 and t.last == 3


def test_fin_node_takes_a_restarted_sender_back_after_the_timeout(codec):
    from sitl.fin_node import FinNode

    node = FinNode(codec, timeout_s=0.2)
    for k, c in enumerate((5, 6, 7)):
        assert node.on_frame(codec.encode_command(FinCommand(0, 0, 0, 0, 1000.0, c)), 0.02 * k) is not None
    assert node.on_frame(codec.encode_command(FinCommand(0, 0, 0, 0, 1000.0, 0)), 0.1) is None  # behind: stale
    assert node.on_frame(codec.encode_command(FinCommand(0, 0, 0, 0, 1000.0, 1)), 0.12) is None
    assert node.on_frame(codec.encode_command(FinCommand(0, 0, 0, 0, 1000.0, 0)), 0.5) is not None  # after 0.2 s


# -- cantools' own tooling reads our frames --------------------------------------------------------------------
@pytest.mark.slow
def test_cantools_decode_cli_reads_a_candump_log(codec, monkeypatch, capsys, tmp_path):
    frames = [codec.encode_command(FinCommand(5.75 * DEG, -11.45 * DEG, 0, 20 * DEG, 1200.0, 5)),
              codec.encode_status(FinStatus(5.7 * DEG, 0, 0, 0, 1190.0, FAULT_STALE_COUNTER, 5)),
              codec.encode_heartbeat(FinHeartbeat(NodeState.OK, 42, 0, 1, 0, 3))]
    log = tmp_path / "fins.log"
    with can.CanutilsLogWriter(log, channel="vcan0") as w:  # candump -l format, written by python-can
        for i, f in enumerate(frames):
            f.timestamp = 1.0 + i
            w.on_message_received(f)
    text = log.read_text()
    assert "vcan0 120#" in text
    screen = "".join(f"  vcan0  {f.arbitration_id:03X}   [8]  " + " ".join(f"{b:02X}" for b in f.data) + "\n"
                     for f in frames)  # candump's screen format

    def decode(lines: str) -> list[str]:
        monkeypatch.setattr(sys, "argv", ["cantools", "decode", "--single-line", str(DEFAULT_DBC)])
        monkeypatch.setattr(sys, "stdin", io.StringIO(lines))
        cantools._main()
        return capsys.readouterr().out.splitlines()

    out = decode(text)
    assert len(out) == 3, out
    assert "FIN_CMD(rudder_deg: 5.75 deg" in out[0] and "bow_stbd_deg: 20.0 deg" in out[0]
    assert "prop_rpm: 1200 rpm" in out[0] and "counter: 5" in out[0]
    assert "FIN_STATUS(" in out[1] and "fault_stale_counter: stale_counter_seen" in out[1]
    assert "FIN_HEARTBEAT(node_state: ok" in out[2] and "uptime_s: 42 s" in out[2]
    assert [x.split("::")[1] for x in decode(screen)] == [x.split("::")[1] for x in out]


def test_fast_path_is_fast(codec):
    cmd = FinCommand(0.1, -0.2, 0.05, 0.3, 1200.0, 5)
    enc, dec = codec.encode_command, codec.decode_command
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(2000):
            dec(enc(cmd))
        best = min(best, (time.perf_counter() - t0) / 2000)
    assert best < 30e-6, f"{best * 1e6:.1f} us per encode+decode"  # ~4-5 us here; loose against noisy machines


def test_command_data_is_the_data_of_encode_command(codec):
    rng = random.Random(3)
    cases = LIMIT_COMMANDS + [FinCommand(*[rng.uniform(-30, 30) * DEG for _ in range(4)], rng.uniform(-3000, 3000),
                                         rng.randrange(16)) for _ in range(500)]
    for cmd in cases:
        data = codec.command_data(cmd.rudder_rad, cmd.stern_rad, cmd.bow_port_rad, cmd.bow_stbd_rad, cmd.prop_rpm,
                                  cmd.counter)
        assert isinstance(data, bytes) and data == bytes(codec.encode_command(cmd).data)
    for bad in ((math.nan, 0.0, 0.0, 0.0, 0.0, 1), (0.0, 0.0, 0.0, 0.0, math.inf, 1), (0.0, 0.0, 0.0, 0.0, 0.0, 16)):
        with pytest.raises(FrameError) as e1:
            codec.command_data(*bad)
        with pytest.raises(FrameError) as e2:
            codec.encode_command(FinCommand(*bad))
        assert e1.value.kind == e2.value.kind == "range"
