"""The simulator's fast wire paths against the reference ones, byte for byte: MAVLink packets packed without
message objects (drivers.mavlink_link.PacketEncoder, sitl.sim_link step packets) against pymavlink's pack;
CAN datagrams sent without a can.Message (LoopbackMulticastBus.data_frame_sender) against python-can's
pack_message; the loopback bus' direct parse of python-can's encoding against the msgpack path; the fin node's
status data and deferred truth rows against the objects and rows they replace; the scripted peer's HIL_SENSOR
scan."""
from __future__ import annotations

import dataclasses
import math
import random
import socket
import struct
import time

import can
import numpy as np
import pytest
from can.interfaces.udp_multicast.utils import pack_message

from configs.scenario import DEFAULT_SCENARIO, load_scenario
from drivers import can_loopback as cl
from drivers import mavlink_dialect as md
from drivers import mavlink_link as ml
from drivers.fin_codec import (
    ALL_FAULTS,
    FIN_CMD_ID,
    FIN_STATUS_ID,
    FinCodec,
    FinCommand,
    FinStatus,
)
from harness.scripted_peer import hil_sensor_counter
from sitl.dock import DockReport, UsblFix
from sitl.fin_node import FinNode
from sitl.sim_link import step_messages, step_packets, usec
from sitl.world import World, truth_row

SIM_TYPES = {"ATTITUDE", "SCALED_PRESSURE", "AUV_DVL", "AUV_LBL_RANGE", "AUV_DOCK_BEACONS", "AUV_DOCK_USBL",
             "AUV_POSITION_FIX", "AUV_SIM_STATUS", "HIL_SENSOR"}


@pytest.fixture
def link():
    rx = ml.open_link("udpin:127.0.0.1:0", source_system=1, source_component=1)
    tx = ml.open_link(f"udpout:127.0.0.1:{ml.bound_port(rx)}", source_system=1, source_component=220)
    yield tx, rx
    tx.close()
    rx.close()


def _args(cls, variant: str, rng: random.Random) -> list:
    """Arguments for cls in declaration order: arrays with a trailing zero, char fields, all-zero payloads."""
    args = []
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes):
        j = cls.ordered_fieldnames.index(name)
        n = cls.lengths[j]
        if ftype == "char":
            value: object = b"" if variant == "zero" else bytes(rng.randrange(32, 127) for _ in range(3))
        elif variant == "zero":
            value = 0.0 if ftype in ("float", "double") else 0
        elif ftype in ("float", "double"):
            value = rng.choice([rng.uniform(-1e4, 1e4), math.nan, -0.0, math.inf])
        else:
            bits = int("".join(c for c in ftype if c.isdigit()) or 8)
            lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if not ftype.startswith("u") else (0, (1 << bits) - 1)
            value = rng.randint(lo, hi)
        if n > 1:
            value = [value] * (n - 1) + [0 * value if not isinstance(value, bytes) else value]
        args.append(value)
    return args


def test_packet_encoder_equals_pymavlink_for_every_dialect_message(link):
    tx, _ = link
    enc = ml.packet_encoder(tx)
    assert ml.packet_encoder(tx) is enc
    mod = md.load_dialect()
    rng = random.Random(5)
    checked = 0
    for _mid, cls in sorted(mod.mavlink_map.items()):
        name = cls.msgname.lower()
        encode = getattr(enc, f"{name}_encode")
        for variant in ("nonzero", "zero", "random"):
            args = _args(cls, variant, rng)
            seq, sent, nbytes = tx.mav.seq, tx.mav.total_packets_sent, tx.mav.total_bytes_sent
            ref = getattr(tx.mav, f"{name}_encode")(*args).pack(tx.mav)  # pymavlink itself (seq not advanced)
            got = encode(*args)
            assert got == ref, cls.msgname
            assert tx.mav.seq == (seq + 1) % 256 and tx.mav.total_packets_sent == sent + 1
            assert tx.mav.total_bytes_sent == nbytes + len(ref)
            checked += 1
    assert checked > 600
    # keyword arguments and the encode methods' defaults (HEARTBEAT's mavlink_version=3) as pymavlink has them
    hb = enc.heartbeat_encode(type=12, autopilot=0, base_mode=0, custom_mode=0, system_status=4)
    tx.mav.seq = (tx.mav.seq - 1) % 256
    assert hb == tx.mav.heartbeat_encode(12, 0, 0, 0, 4).pack(tx.mav)
    with pytest.raises(AttributeError):
        enc.no_such_message_encode  # noqa: B018


def test_packet_encoder_seq_wraps_and_follows_link_ids(link):
    tx, rx = link
    enc = ml.packet_encoder(tx)
    tx.mav.seq = 254
    pkts = [enc.attitude_encode(i, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6) for i in range(3)]
    assert [p[4] for p in pkts] == [254, 255, 0]
    tx.mav.srcSystem, tx.mav.srcComponent = 7, 9
    p = enc.attitude_encode(1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    m = rx.mav.decode(bytearray(p))
    assert (m.get_srcSystem(), m.get_srcComponent(), m.get_seq()) == (7, 9, 1)


def test_packet_encoder_signed_link_takes_pymavlink_path(link):
    tx, rx = link
    key = b"\x42" * 32
    tx.mav.signing.secret_key = key
    tx.mav.signing.sign_outgoing = True
    tx.mav.signing.link_id = 1
    tx.mav.signing.timestamp = 1
    rx.mav.signing.secret_key = key
    try:
        enc = ml.packet_encoder(tx)
        p = enc.hil_sensor_encode(123, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1013.0, 0.0, 0.0, 10.0, 520, 0)
        assert p[2] & 1 and len(p) == 12 + p[1] + 13  # signed: incompat flag and the 13-byte signature
        m = rx.mav.decode(bytearray(p))
        assert m.get_type() == "HIL_SENSOR" and m.time_usec == 123 and m.fields_updated == 520
    finally:
        tx.mav.signing.sign_outgoing = False
        tx.mav.signing.secret_key = None
        rx.mav.signing.secret_key = None


def _sensed_samples() -> list:
    """Sensed steps of the default scenario, with every message type the simulator sends, plus variants: a
    dock report with fewer than four nodes (NaN padding), a USBL fix, an invalid DVL."""
    world = World(load_scenario(DEFAULT_SCENARIO))
    cmd = np.array([0.05, 0.0, 0.0, 0.0, 1200.0])
    out = []
    while world.t_s < 25.0 and world.result is None:
        s = world.sense()
        if s.readings.dvl is not None or s.ranges or s.dock.report is not None or s.dock.usbl is not None \
                or world.step_index % 17 == 0:
            out.append(s)
        world.advance(cmd)
    rep = next(s.dock.report for s in out if s.dock.report is not None)
    base = out[-1]
    few = DockReport(rep.time_s, rep.measured_time_s, rep.position_ned, rep.heading_rad, rep.nodes[:2],
                     rep.docking_node_id, rep.position_sigma_m, rep.heading_sigma_rad)
    fix = UsblFix(base.t_s, 123.456, -2.5, 0.125, 0.5, 0.01, 0.02)
    out.append(dataclasses.replace(base, dock=dataclasses.replace(base.dock, report=few, usbl=fix)))
    dvl = next(s.readings.dvl for s in out if s.readings.dvl is not None)
    bad = dataclasses.replace(dvl, velocity_body_m_s=(math.nan,) * 3, valid=False, altitude_m=math.nan)
    out.append(dataclasses.replace(base, readings=dataclasses.replace(base.readings, dvl=bad, depth=None, ahrs=None)))
    return out


def test_step_packets_equal_pymavlink_for_every_simulator_message(link):
    tx, _ = link
    samples = _sensed_samples()
    seen: set[str] = set()
    for i, s in enumerate(samples):
        status = (usec(s.t_s), i, 2, 0, 123.5, 1) if i % 3 == 0 else None
        msgs = step_messages(tx.mav, s, 1500.0, status=status)
        seen.update(m.get_type() for m in msgs)
        assert msgs[-1].get_type() == "HIL_SENSOR"
        seq = tx.mav.seq
        ref = b""
        for k, m in enumerate(msgs):  # pymavlink's pack with the seq each packet gets
            tx.mav.seq = (seq + k) % 256
            ref += m.pack(tx.mav)
        tx.mav.seq = seq
        fast = step_packets(tx, s, 1500.0, status=status)
        assert fast == ref, i
        assert tx.mav.seq == (seq + len(msgs)) % 256
        # and what send_many puts in its datagram
        tx.mav.seq = seq
        assert b"".join(ml.pack_fast(tx, m) for m in msgs) == fast
    assert seen == SIM_TYPES


def test_write_sends_one_datagram_to_the_udpin_client(link):
    tx, rx = link
    ml.send(tx, tx.mav.heartbeat_encode(12, 0, 0, 0, 0))  # rx learns its client
    deadline = time.monotonic() + 2.0
    while not ml.drain(rx) and time.monotonic() < deadline:
        time.sleep(0.001)
    enc = ml.packet_encoder(rx)
    buf = enc.attitude_encode(5, 0.5, 0.25, 0.125, 0.0, 0.0, 0.0) + enc.hil_sensor_encode(
        5000, *([0.0] * 13), 0, 0)
    ml.write(rx, buf)
    got: list = []
    while len(got) < 2 and time.monotonic() < deadline:
        got += ml.drain(tx)
        time.sleep(0.001)
    assert [m.get_type() for m in got] == ["ATTITUDE", "HIL_SENSOR"] and got[0].roll == 0.5


# ---------------------------------------------------------------------------------------------------- CAN

def _raw_reader(port: int) -> socket.socket:
    """A plain socket on the bus' group, to see the datagrams as sent."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    s.setsockopt(socket.IPPROTO_IP, cl.IP_MULTICAST_ALL, 0)
    s.bind((cl.DEFAULT_GROUP, port))
    s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                 socket.inet_aton(cl.DEFAULT_GROUP) + socket.inet_aton("127.0.0.1"))
    s.settimeout(2.0)
    return s


def test_data_frame_sender_datagrams_equal_pack_message():
    port = cl.free_port()
    raw = _raw_reader(port)
    rng = random.Random(11)
    try:
        with cl.LoopbackMulticastBus(port=port) as bus, cl.LoopbackMulticastBus(port=port) as other:
            cases = [(FIN_STATUS_ID, False, 8), (FIN_CMD_ID, False, 8), (0x7F, False, 3), (0xFF, False, 0),
                     (0x7FF, False, 8), (0x1ABCDEF, True, 8), (0x10, True, 1)]
            for arb, ext, dlc in cases:
                send = bus.data_frame_sender(arb, dlc, is_extended_id=ext)
                for _ in range(3):
                    data = rng.randbytes(dlc)
                    send(data)
                    ref = pack_message(can.Message(arbitration_id=arb, is_extended_id=ext, dlc=dlc, data=data))
                    assert raw.recv(4096) == ref
                    got = other.recv(timeout=2.0)
                    assert (got.arbitration_id, got.is_extended_id, got.dlc, bytes(got.data)) == (arb, ext, dlc, data)
                    assert got.is_rx and not got.is_remote_frame and not got.is_fd
                with pytest.raises(ValueError):
                    send(bytes(dlc + 1))
            assert bus.recv(timeout=0.02) is None  # own frames still not delivered back
            with pytest.raises(ValueError):
                bus.data_frame_sender(0x800)  # not a standard id
    finally:
        raw.close()


def _anc(t: float) -> list:
    sec = int(t)
    return [(socket.SOL_SOCKET, cl.SO_TIMESTAMPNS, cl._TIMESPEC.pack(sec, int((t - sec) * 1e9)))]


def _fields(m: can.Message) -> tuple:
    return (m.timestamp, m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.is_error_frame, m.channel,
            m.dlc, bytes(m.data), type(m.data), m.is_fd, m.is_rx, m.bitrate_switch, m.error_state_indicator)


def test_direct_parse_equals_msgpack_path(monkeypatch):
    assert cl._FAST_WIRE
    rng = random.Random(3)
    frames = []
    for arb in (0, 1, 0x7F, 0x80, 0xFF, 0x100, 0x120, 0x7FF):
        frames += [can.Message(arbitration_id=arb, is_extended_id=False, data=rng.randbytes(n)) for n in (0, 1, 8)]
    for arb in (0, 0x7F, 0x800, 0xFFFF, 0x10000, 0x1FFFFFFF):
        frames.append(can.Message(arbitration_id=arb, is_extended_id=True, data=rng.randbytes(8)))
    frames.append(can.Message(arbitration_id=0x7FF, is_extended_id=False, is_remote_frame=True, dlc=4))
    frames.append(can.Message(arbitration_id=0x12, is_extended_id=False, is_error_frame=True, dlc=0))
    frames.append(can.Message(arbitration_id=0x12, is_extended_id=False, is_fd=True, data=bytes(12)))
    frames.append(can.Message(arbitration_id=0x12, is_extended_id=False, channel="x", data=b"ab"))
    frames.append(can.Message(timestamp=12.5, arbitration_id=0x12, is_extended_id=False, data=b"ab"))
    datagrams = [pack_message(f) for f in frames]
    good = pack_message(can.Message(arbitration_id=0x120, is_extended_id=False, data=b"\x01\x02\x03"))
    assert b"\xa3dlc\x03" in good
    datagrams += [good[:-1], good + b"\x00", good[:30], b"", b"\x8b", good.replace(b"\xa3dlc\x03", b"\xa3dlc\x09")]
    # a dlc that does not match the data, an id too large for a standard frame, a negative id
    fields = {"timestamp": 0.0, "arbitration_id": 0x12, "is_extended_id": False, "is_remote_frame": False,
              "is_error_frame": False, "channel": None, "dlc": 3, "data": b"ab", "is_fd": False,
              "bitrate_switch": False, "error_state_indicator": False}
    import msgpack
    datagrams.append(msgpack.packb(fields, use_bin_type=True))
    datagrams.append(msgpack.packb({**fields, "dlc": 2, "arbitration_id": 0x800}, use_bin_type=True))
    datagrams.append(msgpack.packb({**fields, "dlc": 2, "arbitration_id": 0x20000000, "is_extended_id": True},
                                   use_bin_type=True))
    datagrams.append(msgpack.packb({**fields, "dlc": 2, "arbitration_id": -1}, use_bin_type=True))
    with cl.LoopbackMulticastBus(port=cl.free_port()) as bus:
        anc = _anc(1_700_000_000.25)
        fast = [bus._unpack(d, anc, 0) for d in datagrams]
        monkeypatch.setattr(cl, "_FAST_WIRE", False)
        slow = [bus._unpack(d, anc, 0) for d in datagrams]
    assert [f is None for f in fast] == [s is None for s in slow]
    for f, s in zip(fast, slow):
        if s is not None:
            assert _fields(f) == _fields(s)
    assert sum(s is not None for s in slow) == 34  # the valid frames decode
    assert sum(cl._classical_frame(d) is not None for d in datagrams) == 31  # classical data frames: directly


# ------------------------------------------------------------------------------------------ fin node, truth

def test_fin_node_status_data_equals_status_frame():
    codec = FinCodec()
    a, b = FinNode(codec, 0.2), FinNode(codec, 0.2)
    rng = random.Random(9)
    for k in range(200):
        t = 0.02 * k
        if k % 7 != 3:  # some steps without a command, then timeouts
            cmd = codec.encode_command(FinCommand(0.1, -0.1, 0.0, 0.0, 1000.0, (k + 1) % 16))
            if k % 11 == 5:
                cmd.data = bytearray(cmd.data[:7]) + bytes((cmd.data[7] ^ 1,))  # a bad checksum: fault bit
            a.on_frame(cmd, t)
            b.on_frame(cmd, t)
        if 100 < k < 130:
            t += 1.0
        act = np.array([rng.uniform(-0.6, 0.6) for _ in range(4)] + [rng.uniform(-2500, 2500)])
        frame = a.status_frame(act, t)
        data = b.status_data(act, t)
        assert bytes(frame.data) == data
        assert (frame.arbitration_id, frame.is_extended_id, frame.dlc) == (FIN_STATUS_ID, False, 8)
    assert a.counters == b.counters


def test_codec_status_data_equals_encode_status():
    codec = FinCodec()
    rng = random.Random(4)
    for _ in range(300):
        st = FinStatus(rng.uniform(-0.7, 0.7), rng.uniform(-0.7, 0.7), rng.uniform(-0.7, 0.7), rng.uniform(-0.7, 0.7),
                       rng.uniform(-2500, 2500), rng.randrange(ALL_FAULTS + 1), rng.randrange(16))
        assert codec.status_data(st.rudder_rad, st.stern_rad, st.bow_port_rad, st.bow_stbd_rad, st.prop_rpm,
                                 st.faults, st.counter) == bytes(codec.encode_status(st).data)


def test_truth_parts_give_the_row_of_before_the_step():
    world = World(load_scenario(DEFAULT_SCENARIO))
    rng = random.Random(2)
    for _ in range(300):
        world.sense()
        cmd = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), 0.0, 0.0, 1200.0])
        before = world.truth_row(cmd)
        parts = world.truth_parts(cmd)
        world.advance(cmd)
        row = truth_row(*parts)
        assert struct.pack(f"{len(row)}d", *row) == struct.pack(f"{len(before)}d", *before)
        if world.result is not None:
            break


def test_scripted_peer_counts_valid_hil_sensor_packets(link):
    tx, _ = link
    s = _sensed_samples()[0]
    count = hil_sensor_counter(md.load_dialect())
    one = step_packets(tx, s, 1500.0)
    assert count(one) == 1 and count(one + one) == 2
    bad = bytearray(one)
    bad[-3] ^= 0x40  # the HIL_SENSOR payload: its CRC no longer matches
    assert count(bytes(bad)) == 0
    assert count(b"") == 0 and count(one[:-1]) == 0 and count(b"junk" + one) == 0
    only_attitude = ml.packet_encoder(tx).attitude_encode(1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert count(only_attitude) == 0
