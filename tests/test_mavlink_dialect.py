"""Project MAVLink dialect (configs/mavlink/auv.xml), its loader (drivers/mavlink_dialect.py) and the link
helpers (drivers/mavlink_link.py): generation into a cache, concurrent first use, UDP/TCP round trips on
loopback, bad packets, the loopback guard."""
from __future__ import annotations

import os
import socket
import struct
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from drivers import mavlink_dialect as md
from drivers import mavlink_link as ml
from drivers import mavlink_rx

XML = md.DEFAULT_XML

# name -> (id, {field: units}) as the brief and the consumers (sitl, autopilot) rely on them
EXPECTED = {
    "AUV_LBL_RANGE": (52100, {"time_usec": "us", "ping_time_usec": "us", "range_m": "m", "sigma_m": "m",
                              "beacon_north": "m", "beacon_east": "m", "beacon_down": "m",
                              "sound_speed_m_s": "m/s"}),
    "AUV_DVL": (52101, {"time_usec": "us", "vx": "m/s", "vy": "m/s", "vz": "m/s", "sigma": "m/s",
                        "altitude": "m"}),
    "AUV_DOCK_BEACONS": (52102, {"time_usec": "us", "beacon_north": "m", "beacon_east": "m", "beacon_down": "m",
                                 "dock_north": "m", "dock_east": "m", "dock_down": "m", "dock_heading_rad": "rad",
                                 "position_sigma_m": "m", "heading_sigma_rad": "rad"}),
    "AUV_DOCK_USBL": (52103, {"time_usec": "us", "range_m": "m", "bearing_rad": "rad", "elevation_rad": "rad",
                              "sigma_range_m": "m", "sigma_bearing_rad": "rad", "sigma_elevation_rad": "rad",
                              "dock_heading_rad": "rad", "sigma_dock_heading_rad": "rad"}),
    "AUV_SIM_STATUS": (52104, {"time_usec": "us"}),
    "AUV_POSITION_FIX": (52105, {"time_usec": "us", "north": "m", "east": "m", "sigma_m": "m"}),
}
# standard messages (common.xml) pymavlink 2.4.50 lacks: name -> (id, CRC extra of the standard definition)
BACKPORTS = {"COMPONENT_METADATA": (397, 182)}


def sample_messages(mav) -> list:
    """One of each dialect message, values exactly representable in float32 so equality is exact."""
    t = 123_456_789_012
    return [
        mav.auv_lbl_range_encode(time_usec=t, ping_time_usec=t - 687_500, range_m=512.25, sigma_m=0.5,
                                 beacon_north=100.5, beacon_east=-200.25, beacon_down=30.0,
                                 sound_speed_m_s=1500.0, beacon_id=3, flags=0),
        mav.auv_dvl_encode(time_usec=t, vx=1.5, vy=-0.125, vz=0.0625, sigma=0.00390625, altitude=12.5,
                           reference=md.load_dialect().AUV_DVL_REFERENCE_BOTTOM, valid=1),
        mav.auv_dock_beacons_encode(time_usec=t, beacon_north=[10.0, -20.5, 30.25, 0.0],
                                    beacon_east=[1.0, 2.0, 3.0, 0.0], beacon_down=[40.0, 41.0, 42.5, 0.0],
                                    dock_north=150.25, dock_east=-75.5, dock_down=40.0, dock_heading_rad=-2.5,
                                    position_sigma_m=1.5, heading_sigma_rad=0.0078125, beacon_id=[7, 8, 9, 0],
                                    count=3, docking_beacon_id=9, dock_id=1),
        mav.auv_dock_usbl_encode(time_usec=t, range_m=80.5, bearing_rad=0.75, elevation_rad=-0.125,
                                 sigma_range_m=0.25, sigma_bearing_rad=0.015625, sigma_elevation_rad=0.03125,
                                 dock_id=1, valid=1, dock_heading_rad=-1.25, sigma_dock_heading_rad=0.0078125),
        mav.auv_sim_status_encode(time_usec=t, step=6_172_839, late_commands=2, missed_commands=1,
                                  real_time_factor=37.5, lockstep=1),
        mav.auv_position_fix_encode(time_usec=t, north=-12.5, east=300.25, sigma_m=3.0, source=0),
    ]


def recv_until(link, n: int, timeout: float = 2.0) -> list:
    got: list = []
    deadline = time.monotonic() + timeout
    while len(got) < n and time.monotonic() < deadline:
        got += ml.drain(link)
        if len(got) < n:
            time.sleep(0.001)
    return got


@pytest.fixture()
def udp_pair():
    rx = ml.open_link("udpin:127.0.0.1:0", source_system=1, source_component=1)
    tx = ml.open_link(f"udpout:127.0.0.1:{ml.bound_port(rx)}", source_system=42, source_component=200)
    yield rx, tx
    tx.close()
    rx.close()


def _tree_state(root: Path) -> dict[str, float]:
    """Files and folders under root with their mtimes, bytecode caches left out (Python's own business)."""
    return {str(p): p.stat().st_mtime for p in root.rglob("*") if "__pycache__" not in p.parts}


# ------------------------------------------------------------------------------------------------ dialect

def test_ids_in_range_and_no_collision_with_all_xml():
    mod = md.load_dialect()
    from pymavlink.dialects.v20 import all as mav_all

    root = ET.parse(XML).getroot()
    xml_ids = {m.attrib["name"]: int(m.attrib["id"]) for m in root.iter("message")}
    backports = {k: xml_ids.pop(k) for k in list(xml_ids) if k in BACKPORTS}
    assert {k: v[0] for k, v in EXPECTED.items()} == xml_ids
    # standard messages newer than pymavlink's dialects: their standard id and CRC extra (wire-compatible with
    # a station that knows them), and not in pymavlink's all.xml (else mavgen would have two definitions)
    assert backports == {k: v[0] for k, v in BACKPORTS.items()}
    for name, (mid, crc_extra) in BACKPORTS.items():
        assert mod.mavlink_map[mid].msgname == name and mod.mavlink_map[mid].crc_extra == crc_extra
        assert mid not in mav_all.mavlink_map
    for name, mid in xml_ids.items():
        assert 52100 <= mid <= 52199
        assert getattr(mod, f"MAVLINK_MSG_ID_{name}") == mid
        assert mod.mavlink_map[mid].msgname == name
        assert mid not in mav_all.mavlink_map, f"{name} ({mid}) collides with {mav_all.mavlink_map[mid].msgname}"
        assert not hasattr(mav_all, f"MAVLINK_MSG_ID_{name}")
    enum_names = {e.attrib["name"] for e in root.iter("enum")}
    assert enum_names and not enum_names & set(mav_all.enums)
    # every field has a description; the units the consumers rely on are declared
    for msg in root.iter("message"):
        for f in msg.iter("field"):
            assert (f.text or "").strip(), f"{msg.attrib['name']}.{f.attrib['name']} has no description"
        units = {f.attrib["name"]: f.attrib["units"] for f in msg.iter("field") if "units" in f.attrib}
        if msg.attrib["name"] in BACKPORTS:
            continue
        assert units == EXPECTED[msg.attrib["name"]][1]
        assert mod.mavlink_map[xml_ids[msg.attrib["name"]]].fieldunits_by_name == units
    # the outlier bit is not defined: flags is reserved
    lbl = root.find("messages/message[@name='AUV_LBL_RANGE']")
    assert "reserved" in lbl.find("field[@name='flags']").text.lower()


def test_load_dialect_idempotent_and_usable_by_mavutil():
    mod = md.load_dialect()
    assert md.load_dialect() is mod and md.dialect_name() == "auv"
    assert mod.__name__ == "pymavlink.dialects.v20.auv" and mod.WIRE_PROTOCOL_VERSION == "2.0"
    import pymavlink.dialects.v20 as v20
    from pymavlink import mavutil

    assert str(Path(mod.__file__).parent) in list(v20.__path__)
    site = Path(v20.__file__).resolve().parent
    assert site not in Path(mod.__file__).resolve().parents  # never under site-packages
    link = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="auv", source_system=3)
    try:
        assert type(link.mav).__module__ == "pymavlink.dialects.v20.auv"
    finally:
        link.close()

@pytest.mark.slow
def test_generation_into_temporary_cache(tmp_path, monkeypatch):
    import pymavlink

    site = Path(pymavlink.__file__).resolve().parent
    before = _tree_state(site)
    top = sorted(p.name for p in site.parent.iterdir())  # site-packages itself
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    folder = md.generate()
    assert folder.parent == tmp_path / "cache" / "auv-autopilot" / "mavlink"
    assert folder == md.cache_dir()
    assert (folder / "auv.py").is_file() and (folder / "manifest.json").is_file()
    assert list((folder / "__pycache__").glob("auv.*.pyc"))  # pre-compiled: works under PYTHONDONTWRITEBYTECODE
    assert sorted(p.name for p in (folder / "xml").iterdir()) == ["auv.xml", "common.xml", "development.xml",
                                                                   "minimal.xml", "standard.xml"]
    mtime = (folder / "auv.py").stat().st_mtime_ns
    assert md.generate() == folder and (folder / "auv.py").stat().st_mtime_ns == mtime  # cached, not redone
    assert [p.name for p in folder.parent.iterdir()] == [folder.name]  # no temp dir left behind
    assert _tree_state(site) == before  # nothing written (or touched) under site-packages
    assert not list(site.rglob("auv.py")) and not list(site.rglob("auv.*.pyc"))
    assert sorted(p.name for p in site.parent.iterdir()) == top


@pytest.mark.slow
def test_concurrent_first_load_in_two_processes(tmp_path):
    go = tmp_path / "go"
    script = textwrap.dedent(f"""
        import os, sys, time
        while not os.path.exists({str(go)!r}):
            time.sleep(0.001)
        from drivers.mavlink_dialect import load_dialect
        m = load_dialect()
        print(m.__file__, m.MAVLINK_MSG_ID_AUV_DOCK_USBL)
    """)
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"))
    procs = [subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    try:
        time.sleep(0.3)  # both interpreters up and polling
        go.touch()
        outs = [p.communicate(timeout=60) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    for p, (_out, err) in zip(procs, outs):
        assert p.returncode == 0, err
    files = {out.split()[0] for out, _ in outs}
    assert len(files) == 1 and all(out.split()[1] == "52103" for out, _ in outs)
    root = tmp_path / "cache" / "auv-autopilot" / "mavlink"
    assert len(list(root.iterdir())) == 1  # one generated folder, the loser's temp dir removed
    assert Path(files.pop()).parent.parent == root


def test_generation_failure_names_the_xml(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    bad = tmp_path / "broken.xml"
    bad.write_text('<?xml version="1.0"?><mavlink><include>common.xml</include><messages>'
                   '<message id="0" name="CLASHES_WITH_HEARTBEAT"><description>x</description>'
                   '<field type="uint8_t" name="a">a</field></message></messages></mavlink>')
    with pytest.raises(md.DialectError, match="broken.xml"):
        md.generate(bad)
    with pytest.raises(md.DialectError, match="nothere.xml"):
        md.load_dialect(tmp_path / "nothere.xml")
    root = tmp_path / "cache" / "auv-autopilot" / "mavlink"
    assert not root.exists() or not list(root.iterdir())  # the failed attempt left nothing


# ------------------------------------------------------------------------------------------------- links

@pytest.mark.parametrize("how", ["send", "send_fast", "send_many"])
def test_round_trip_every_dialect_message_over_udp(udp_pair, how):
    rx, tx = udp_pair
    msgs = sample_messages(tx.mav)
    if how == "send_many":
        ml.send_many(tx, msgs)
    else:
        for m in msgs:
            getattr(ml, how)(tx, m)
    got = recv_until(rx, len(msgs))
    assert [g.get_type() for g in got] == [m.get_type() for m in msgs]
    for sent, recv in zip(msgs, got):
        assert recv.to_dict() == sent.to_dict()
        assert recv.get_srcSystem() == 42 and recv.get_srcComponent() == 200
        assert recv.get_msgId() == EXPECTED[recv.get_type()][0]
        assert recv.fieldunits_by_name == {k: v for k, v in EXPECTED[recv.get_type()][1].items()}
    assert [g.get_seq() for g in got] == list(range(len(msgs)))
    assert ml.link_state(rx).bad_packets == 0 and rx.sysid_state[42].messages["AUV_DVL"].vx == 1.5  # bookkeeping ran
    usbl = next(g for g in got if g.get_type() == "AUV_DOCK_USBL")
    assert (usbl.range_m, usbl.bearing_rad, usbl.elevation_rad) == (80.5, 0.75, -0.125)
    assert (usbl.dock_heading_rad, usbl.sigma_dock_heading_rad) == (-1.25, 0.0078125)  # the extension fields
    beacons = next(g for g in got if g.get_type() == "AUV_DOCK_BEACONS")
    assert beacons.beacon_id[:beacons.count] == [7, 8, 9] and beacons.beacon_east == [1.0, 2.0, 3.0, 0.0]
    assert (beacons.dock_north, beacons.dock_heading_rad, beacons.docking_beacon_id) == (150.25, -2.5, 9)


def test_fast_pack_and_decode_equal_pymavlink_for_every_message(udp_pair):
    """pack_fast and drain's datagram decoder against pymavlink's own pack and decode, for all ~220 types of
    the dialect (common.xml included): arrays, char fields, extensions, trailing-zero truncation."""
    rx, tx = udp_pair
    mod = md.load_dialect()
    checked = 0
    for mid, cls in sorted(mod.mavlink_map.items()):
        for variant in ("nonzero", "zero"):  # all zero: MAVLink 2 truncates the payload to one byte
            args = []
            for name, ftype in zip(cls.fieldnames, cls.fieldtypes):
                j = cls.ordered_fieldnames.index(name)
                n = cls.lengths[j]
                if ftype == "char":
                    value: object = b"ab" if variant == "nonzero" else b""
                elif variant == "zero":
                    value = 0.0 if ftype in ("float", "double") else 0
                else:
                    value = 1.5 if ftype in ("float", "double") else (mid + j) % 100 + 1
                if n > 1:
                    value = [value] * (n - 1) + [0 * value]  # a trailing zero element
                args.append(value)
            msg = cls(*args)
            seq = tx.mav.seq
            ref = msg.pack(tx.mav)
            fast = ml.pack_fast(tx, msg)
            assert fast == ref, msg.get_type()
            assert tx.mav.seq == (seq + 1) % 256
            out: list = []
            mavlink_rx._parse_datagram(rx, fast, out, post=False)
            slow = rx.mav.decode(bytearray(ref))
            assert len(out) == 1, (msg.get_type(), ml.link_state(rx).last_bad)
            a = out[0]
            assert type(a) is type(slow) and a.to_dict() == slow.to_dict(), msg.get_type()
            assert a.get_msgbuf() == slow.get_msgbuf() and a.get_crc() == slow.get_crc()
            assert a.get_payload() == slow.get_payload()
            assert vars(a.get_header()) == vars(slow.get_header())
            checked += 1
    assert checked > 400 and ml.link_state(rx).bad_packets == 0


def test_send_callback_called_by_every_send_path(udp_pair):
    rx, tx = udp_pair
    seen = []
    tx.mav.set_send_callback(lambda m, tag: seen.append((tag, m.get_type())), "cb")
    msgs = sample_messages(tx.mav)
    ml.send(tx, msgs[0])
    ml.send_fast(tx, msgs[1])
    ml.send_many(tx, msgs[2:])
    assert seen == [("cb", m.get_type()) for m in msgs]
    assert [g.get_type() for g in recv_until(rx, len(msgs))] == [m.get_type() for m in msgs]


def test_bad_packets_are_skipped_and_counted(udp_pair):
    rx, tx = udp_pair
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    dest = ("127.0.0.1", ml.bound_port(rx))
    good = sample_messages(tx.mav)
    try:
        sock.sendto(b"\x00\x01 this is not mavlink \xfe\x07", dest)  # junk, with stray markers
        pkt = bytearray(ml.pack_fast(tx, good[0]))
        corrupt = bytearray(pkt)
        corrupt[-1] ^= 0x5A  # wrong CRC
        sock.sendto(bytes(corrupt), dest)
        payload_flip = bytearray(pkt)
        payload_flip[14] ^= 0x01  # a bit error in the payload: the CRC no longer matches
        sock.sendto(bytes(payload_flip), dest)
        sock.sendto(bytes(pkt[:20]), dest)  # truncated: the header promises more than the datagram holds
        sock.sendto(b"\xfd\xff", dest)  # two bytes of a header
        # junk then a good packet in one datagram: pymavlink's parser resynchronises on the marker
        sock.sendto(b"\x13\x37junk" + ml.pack_fast(tx, good[1]), dest)
        ml.send(tx, good[2])  # the next good message
        got = recv_until(rx, 2)
        assert [g.get_type() for g in got] == ["AUV_DVL", "AUV_DOCK_BEACONS"]
        assert got[0].to_dict() == good[1].to_dict() and got[1].to_dict() == good[2].to_dict()
        assert ml.link_state(rx).bad_packets >= 6 and ml.link_state(rx).recv_errors == 0
        # the slow path (a link that checks signatures) survives the same bytes
        rx.mav.signing.secret_key = b"\x01" * 32
        before = ml.link_state(rx).bad_packets
        for b in (b"\x00junk\xfd", bytes(corrupt), bytes(pkt[:20]), bytes(pkt)):  # last one: unsigned
            sock.sendto(b, dest)
        time.sleep(0.05)
        assert ml.drain(rx) == [] and ml.link_state(rx).bad_packets >= before + 4
        rx.mav.signing.secret_key = None
        ml.send(tx, good[3])
        got = recv_until(rx, 1)
        assert [g.get_type() for g in got] == ["AUV_DOCK_USBL"]
    finally:
        sock.close()


def test_tcp_round_trip_and_max_messages():
    port = ml.free_tcp_port()
    server = ml.open_link(f"tcpin:127.0.0.1:{port}", source_system=1, source_component=1)
    client = ml.open_link(f"tcp:127.0.0.1:{port}", source_system=2, source_component=1, retries=2)
    try:
        msgs = sample_messages(client.mav)
        for m in msgs:
            ml.send(client, m)
        got = []
        deadline = time.monotonic() + 2.0
        while len(got) < len(msgs) and time.monotonic() < deadline:
            got += ml.drain(server, max_messages=2)  # at most two per call, the rest stay queued
            time.sleep(0.001)
        assert [g.to_dict() for g in got] == [m.to_dict() for m in msgs]
        ml.send(server, msgs[0])  # and back
        back = recv_until(client, 1)
        assert back[0].to_dict() == msgs[0].to_dict() and back[0].get_srcSystem() == 1
        # the client goes away and another connects (a ground station reconnecting): the server takes it
        client.close()
        time.sleep(0.05)
        assert ml.drain(server) == [] and server.port is None
        client = ml.open_link(f"tcp:127.0.0.1:{port}", source_system=3, source_component=1, retries=2)
        ml.send_fast(client, msgs[1])
        again = recv_until(server, 1)
        assert again[0].to_dict() == msgs[1].to_dict() and again[0].get_srcSystem() == 3
    finally:
        client.close()
        server.close()


def test_loopback_guard_and_url_checks(monkeypatch):
    for url in ("udpin:0.0.0.0:14550", "udpout:10.1.2.3:14550", "tcp:192.168.1.1:5760", "udpout:example.com:9",
                "tcpin:0.0.0.0:5760"):
        with pytest.raises(ValueError, match="not loopback"):
            ml.open_link(url, source_system=1, source_component=1)
    for url in ("udp:127.0.0.1:14550", "/dev/ttyUSB0", "udpout:127.0.0.1", "udpout:127.0.0.1:x",
                "udpout:127.0.0.1:70000", "udpout:127.0.0.1:0"):
        with pytest.raises(ValueError):
            ml.open_link(url, source_system=1, source_component=1)
    with pytest.raises(ValueError):
        ml.open_link("udpin:127.0.0.1:0", source_system=256, source_component=1)
    # allow_remote lets a remote URL through to pymavlink (stubbed: no socket is opened here)
    seen = []

    class Stub:
        WIRE_PROTOCOL_VERSION = "2.0"

    monkeypatch.setattr(ml.mavutil, "mavlink_connection", lambda url, **kw: seen.append(url) or Stub())
    ml.open_link("udpout:192.0.2.7:14550", source_system=1, source_component=1, allow_remote=True)
    assert seen == ["udpout:192.0.2.7:14550"]
    monkeypatch.undo()
    for host in ("localhost", "127.0.0.2"):
        link = ml.open_link(f"udpin:{host}:0", source_system=1, source_component=1)
        link.close()


def test_udpin_refuses_a_port_in_use(udp_pair):
    rx, _ = udp_pair
    with pytest.raises(OSError, match="already in use"):
        ml.open_link(f"udpin:127.0.0.1:{ml.bound_port(rx)}", source_system=1, source_component=1)


def test_free_udp_port_is_bindable():
    port = ml.free_udp_port()
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
    finally:
        s.close()
    assert 1024 <= port <= 65535


def test_mavlink2_forced():
    link = ml.open_link("udpin:127.0.0.1:0", source_system=1, source_component=1)
    try:
        assert os.environ.get("MAVLINK20") == "1" and link.WIRE_PROTOCOL_VERSION == "2.0"
        buf = ml.pack_fast(link, link.mav.heartbeat_encode(12, 0, 0, 0, 0))
        assert buf[0] == 0xFD and struct.unpack("<H", buf[-2:])[0] == link.mav.decode(bytearray(buf)).get_crc()
        assert link.mav.decode(bytearray(buf)).type == 12
    finally:
        link.close()


def test_drain_fields_gives_what_drain_and_feed_give(udp_pair):
    """The autopilot's wire path (FieldReader + drain_fields + InputCollector.feed_fields) against pymavlink's
    message objects (drain + feed) on the same datagrams: the same snapshots, the same other messages, the same
    bad-packet count, for good steps, every sensor type, NaNs that must be rejected, a wrong CRC in the middle of
    a datagram, a truncated tail, junk and a message type the reader does not know."""
    from autopilot.inputs import FIELDS, InputCollector

    rx, tx = udp_pair
    reader = ml.FieldReader(rx, FIELDS)
    enc = ml.packet_encoder(tx)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    dest = ("127.0.0.1", ml.bound_port(rx))
    nan = float("nan")

    def step(k: int, roll: float = 0.125) -> list[bytes]:
        t = 20_000 * k
        return [enc.attitude_encode(t // 1000, roll, -0.0625, 1.5 + k, 0.001, -0.002, 0.25),
                enc.scaled_pressure_encode(t // 1000, 1100.5 + k, 0.0, 1000),
                enc.auv_dvl_encode(t, 1.5, -0.125, 0.0625, 0.02, 12.5, 0, k % 2),
                enc.auv_lbl_range_encode(t + 400_000, t, 300.5 + k, 0.5, 10.0, -20.0, 30.0, 1500.0, k % 4, 0),
                enc.auv_dock_beacons_encode(t, [10.0, -20.5, 30.25, nan], [1.0, 2.0, 3.0, nan], [40.0, 41.0, 42.5, nan],
                                            150.25, -75.5, 10.0, -2.5, 1.5, 0.0078125, [7, 8, 9, 0], 3, 9, 1),
                enc.auv_dock_usbl_encode(t, 80.5, 0.75, -0.125, 0.25, 0.015625, 0.03125, 1, 1),
                enc.heartbeat_encode(12, 0, 0, 0, 0),
                enc.hil_sensor_encode(t, 0.0, 0.0, 0.0, 0.001, -0.002, 0.25, 0.0, 0.0, 0.0, 1100.5, 0.0, 0.0, 10.0,
                                      0, 0)]

    def datagrams() -> list[bytes]:
        out = [b"".join(step(1)), b"".join(step(2, roll=nan))]  # a rejected attitude
        s3 = step(3)
        bad = bytearray(s3[3])
        bad[-1] ^= 0x5A  # the range packet's CRC
        out.append(b"".join(s3[:3]) + bytes(bad) + b"".join(s3[4:]))
        s4 = step(4)
        out.append(b"".join(s4[:-1]) + s4[-1][:15])  # truncated HIL_SENSOR: no tick
        out.append(b"\x13\x37junk" + b"".join(step(5)))
        out.append(b"".join(step(6)))
        return out

    try:
        results = []
        for wire in (False, True):
            coll = InputCollector()
            before = ml.link_state(rx).bad_packets
            for d in datagrams():
                sock.sendto(d, dest)
            time.sleep(0.05)
            items = ml.drain_fields(rx, reader) if wire else [(None, m) for m in ml.drain(rx, post=False)]
            snaps, others = [], []
            for name, m in items:
                if name is None:
                    if m.get_type() not in FIELDS:
                        others.append(m.get_type())
                    coll.feed(m)
                else:
                    coll.feed_fields(name, m)
                if coll.tick_ready:
                    snaps.append(coll.take())
            results.append((snaps, others, ml.link_state(rx).bad_packets - before))
        assert results[0] == results[1]
        snaps, others, bad = results[1]
        assert len(snaps) == 5 and others.count("HEARTBEAT") >= 5 and bad >= 2
        assert snaps[1].rejected == 1 and snaps[1].attitude == snaps[0].attitude  # NaN roll: refused, held
        assert snaps[0].attitude_new and not snaps[1].attitude_new and snaps[1].pressure_new  # (held, not new)
        assert len(snaps[2].ranges) == 0 and len(snaps[0].ranges) == 1 and snaps[0].dock_reports[0].nodes[2] == (
            9, (30.25, 3.0, 42.5))
        assert [s.t_s for s in snaps] == pytest.approx([0.02, 0.04, 0.06, 0.1, 0.12], abs=1e-12)  # no tick at 0.08
    finally:
        sock.close()
