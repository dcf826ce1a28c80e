"""Ground-station link edge cases with a raw pymavlink client against the real daemon (no simulator: the daemon
serves its ground stations while it waits for sensors): MAVLink 2 signing, malformed and misdirected input.
Everything is counted, nothing crashes. Processes are ended by pid."""
from __future__ import annotations

import json
import os
import re
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from drivers.can_loopback import free_port as free_can_port  # noqa: E402
from drivers.mavlink_link import free_udp_port  # noqa: E402

pytestmark = pytest.mark.slow  # the daemon and the simulator over real sockets

ROOT = Path(__file__).resolve().parents[1]
KEY = bytes(range(32))
OTHER_KEY = bytes(32 - i for i in range(32))


def start(out: Path, gcs_port: int, extra: list[str] | None = None) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "autopilot", "--sim-url", f"udpout:127.0.0.1:{free_udp_port()}", "--can-port",
           str(free_can_port()), "--gcs", f"udpout:127.0.0.1:{gcs_port}", "--out", str(out),
           "--params", str(out / "params.json"), "--mission-store", str(out / "mission.json"), "--quiet"]
    return subprocess.Popen(cmd + (extra or []), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.kill(p.pid, signal.SIGTERM)
    try:
        p.wait(timeout=10)
    except subprocess.TimeoutExpired:
        os.kill(p.pid, signal.SIGKILL)
        p.wait()


def client(port: int, key: bytes | None = None):
    c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    assert c.wait_heartbeat(timeout=20) is not None
    if key is not None:
        c.setup_signing(key, sign_outgoing=True)
    return c


def read_param(c, name: bytes) -> float | None:
    c.mav.param_request_read_send(1, 1, name, -1)
    end = time.time() + 3
    while time.time() < end:  # skip echoes of earlier writes
        pv = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
        if pv is not None and pv.param_id == name.decode():
            return pv.param_value
    return None


def gcs_counters(p: subprocess.Popen, out: Path) -> dict:
    """Stop the daemon (if still running) and read the ground-station counters of its summary."""
    stop(p)
    assert p.returncode == 0, p.stderr.read().decode()
    return json.loads((out / "autopilot.json").read_text())["gcs"]


def arm_accepted(c) -> bool:
    c.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    ack = wait_ack(c, 400)
    return ack is not None and ack.result == 0


def wait_ack(c, command: int, timeout: float = 2.0):
    end = time.time() + timeout
    while time.time() < end:
        m = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if m is not None and m.command == command:
            return m
    return None


def test_signing_rejects_unsigned_and_wrongly_signed_state_changes(tmp_path):
    (tmp_path / "key").write_text(KEY.hex())
    (tmp_path / "key").chmod(0o600)
    port = free_udp_port()
    p = start(tmp_path, port, ["--signing-key-file", str(tmp_path / "key")])
    try:
        c = client(port)
        assert c.messages["HEARTBEAT"].get_header().incompat_flags & 1  # the vehicle signs what it sends
        assert read_param(c, b"LOS_LOOKAHEAD") == 20.0  # reading is allowed unsigned
        c.mav.param_set_send(1, 1, b"LOS_LOOKAHEAD", 33.0, 9)  # unsigned write
        c.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # unsigned arm
        assert wait_ack(c, 400) is None
        assert read_param(c, b"LOS_LOOKAHEAD") == 20.0
        c.setup_signing(OTHER_KEY, sign_outgoing=True, allow_unsigned_callback=lambda *_: True)
        c.mav.param_set_send(1, 1, b"LOS_LOOKAHEAD", 34.0, 9)  # signed with the wrong key
        c.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        assert wait_ack(c, 400) is None
        c.setup_signing(KEY, sign_outgoing=True)
        assert read_param(c, b"LOS_LOOKAHEAD") == 20.0
        c.mav.param_set_send(1, 1, b"LOS_LOOKAHEAD", 35.0, 9)  # signed: accepted
        pv = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
        assert pv is not None and pv.param_value == 35.0
        assert arm_accepted(c)
        c.close()
    finally:
        stop(p)
    g = gcs_counters(p, tmp_path)
    assert g["signature_rejected"] == 4 and g["handler_errors"] == 0, g  # 2 unsigned + 2 wrongly signed
    assert json.loads((tmp_path / "params.json").read_text())["parameters"] == {"LOS_LOOKAHEAD": 35.0}


def _frame(mav, msg) -> bytes:
    return bytes(msg.pack(mav))


def test_malformed_input_is_counted_and_never_crashes(tmp_path):
    port = free_udp_port()
    p = start(tmp_path, port)
    try:
        c = client(port)
        enc = mavutil.mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        good = _frame(enc, enc.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        c.write(good[: len(good) // 2])  # truncated
        bad_crc = bytearray(_frame(enc, enc.param_set_encode(1, 1, b"LOS_LOOKAHEAD", 44.0, 9)))
        bad_crc[-1] ^= 0xFF
        c.write(bytes(bad_crc))  # bad CRC
        payload = b"\x01\x02\x03\x04"
        hdr = struct.pack("<BBBBBBBHB", 253, len(payload), 0, 0, 0, 255, 190, 59999 & 0xFFFF, 59999 >> 16)
        c.write(hdr + payload + b"\x00\x00")  # unknown message id
        c.write(b"\x00garbage\xff" * 10)  # junk
        c.write(_frame(enc, enc.command_long_encode(42, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)))  # wrong system
        c.write(_frame(enc, enc.param_set_encode(42, 1, b"LOS_LOOKAHEAD", 45.0, 9)))
        c.write(_frame(enc, enc.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, 9)))  # unknown name
        c.write(_frame(enc, enc.param_set_encode(1, 1, b"CTL_LAW", 2.5, 9)))  # not a choice
        c.write(_frame(enc, enc.param_set_encode(1, 1, b"CTL_LAW", 1.0, 6)))  # wrong type (INT32)
        time.sleep(0.5)
        # still alive and unchanged
        assert read_param(c, b"LOS_LOOKAHEAD") == 20.0
        assert read_param(c, b"CTL_LAW") == 4.0  # sdre_hosmc
        hb = c.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
        assert hb is not None and not hb.base_mode & 128
        assert arm_accepted(c)  # a good command still works
        c.close()
    finally:
        stop(p)
    g = gcs_counters(p, tmp_path)
    assert g["bad_packets"] >= 3, g  # truncated, bad CRC, junk
    assert g["wrong_target"] == 2 and g["param_refused"] == 3 and g["handler_errors"] == 0, g
    assert g["unknown_message"] + g["bad_packets"] >= 4, g


def test_gcs_loss_failsafe_runs_on_the_wall_clock_in_a_fast_lockstep_run(tmp_path):
    """Lockstep runs many times faster than real time: a ground station heartbeating at 1 Hz of wall time must
    not look lost, and one that stops must trip the failsafe after FS_GCS_TIMEOUT wall seconds, with the action
    the parameter sets. The mission would dock within a few wall seconds at 100x real time, so the vehicle
    drifts instead (MANUAL, from rest, heading away from the obstacles) on a long time limit: the run outlasts
    the test's ten wall seconds."""
    sim_port, can_port, gcs_port = free_udp_port(), free_can_port(), free_udp_port()
    text = (ROOT / "configs" / "scenarios" / "dock.toml").read_text()
    drift = re.sub(r"(?m)^heading_deg = 30\.0 .*$", "heading_deg = 210.0", text, count=1)
    drift = re.sub(r"(?m)^speed_m_s = 1\.5 .*$", "speed_m_s = 0.0", drift, count=1)
    assert drift.count("210.0") == 1 and "speed_m_s = 0.0" in drift
    (tmp_path / "drift.toml").write_text(drift)
    (tmp_path / "params.json").write_text(json.dumps({"parameters": {"FS_GCS_TIMEOUT": 2.0,
                                                                     "FS_GCS_ACTION": 0.0}}))  # surface
    sitl = subprocess.Popen([sys.executable, "-m", "sitl", "--scenario", str(tmp_path / "drift.toml"), "--sim-url",
                             f"udpin:127.0.0.1:{sim_port}", "--can-port", str(can_port), "--out", str(tmp_path),
                             "--quiet", "--time-limit", "20000"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    ap = subprocess.Popen([sys.executable, "-m", "autopilot", "--sim-url", f"udpout:127.0.0.1:{sim_port}",
                           "--can-port", str(can_port), "--arm", "--mode", "MANUAL", "--gcs",
                           f"udpout:127.0.0.1:{gcs_port}", "--out", str(tmp_path), "--params",
                           str(tmp_path / "params.json"), "--no-state", "--quiet", "--idle-timeout", "2"],
                          cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255, source_component=190)
    try:
        assert c.wait_heartbeat(timeout=20) is not None
        t_hb_end = time.time() + 3.0
        modes = []
        while time.time() < t_hb_end:  # a live ground station: 1 Hz heartbeats
            c.mav.heartbeat_send(6, 8, 0, 0, 0)
            end = time.time() + 1.0
            while time.time() < end:
                m = c.recv_match(type=["HEARTBEAT", "ATTITUDE"], blocking=True, timeout=0.1)
                if m is not None:
                    modes.append((time.time(), m))
        sim_ms_at_silence = max(m.time_boot_ms for _, m in modes if m.get_type() == "ATTITUDE")
        assert all(m.custom_mode != 9 for _, m in modes if m.get_type() == "HEARTBEAT")  # no failsafe yet
        trip = None
        end = time.time() + 6.0
        while time.time() < end and trip is None:  # silence: the failsafe must come after ~2 s of wall time
            m = c.recv_match(type="STATUSTEXT", blocking=True, timeout=0.1)
            if m is not None and m.text.startswith("FAILSAFE gcs"):
                trip = time.time()
        time.sleep(1.0)  # let the vehicle act on it
    finally:
        for p in (ap, sitl):
            stop(p)
        c.close()
    assert trip is not None
    silent_s = trip - (t_hb_end - 1.0)  # the last heartbeat went out a second before t_hb_end
    assert 1.8 <= silent_s <= 3.5, silent_s
    summary = json.loads((tmp_path / "autopilot.json").read_text())
    t_fs = next(t for t, e in summary["events"] if e.startswith("FAILSAFE gcs"))
    assert t_fs * 1000.0 - sim_ms_at_silence > 10_000.0  # many simulated seconds passed without a false trip
    assert any(e == "mode SURFACE" and t >= t_fs for t, e in summary["events"])


def _upload(c, items) -> int:
    """Upload (frame, command, x, y, z) items with the mission protocol; the MISSION_ACK type."""
    c.mav.mission_count_send(1, 1, len(items), 0)
    end = time.time() + 10
    while time.time() < end:
        m = c.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=0.5)
        if m is None:
            continue
        if m.get_type() == "MISSION_ACK":
            return m.type
        frame, cmd, x, y, z = items[m.seq]
        c.mav.mission_item_int_send(1, 1, m.seq, frame, cmd, 0, 1, 0, 0, 0, 0, x, y, z, 0)
    raise AssertionError("no MISSION_ACK")


def _lockstep_daemon(out: Path, sim_port: int, can_port: int, gcs_port: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "autopilot", "--sim-url", f"udpout:127.0.0.1:{sim_port}",
                             "--can-port", str(can_port), "--gcs", f"udpout:127.0.0.1:{gcs_port}", "--out", str(out),
                             "--params", str(out / "params.json"), "--mission-store", str(out / "mission.json"),
                             "--quiet", "--idle-timeout", "2"], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)


def _sitl(out: Path, sim_port: int, can_port: int, time_limit_s: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sitl", "--sim-url", f"udpin:127.0.0.1:{sim_port}", "--can-port",
                             str(can_port), "--out", str(out), "--quiet", "--time-limit", f"{time_limit_s:g}"],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def test_uploaded_waypoints_are_flown_and_reported_then_homing(tmp_path):
    """A mission of two waypoints with depth (LOCAL_NED), homing and docking, uploaded before the simulator
    starts; in AUTO the vehicle reports each waypoint reached (MISSION_ITEM_REACHED, MISSION_CURRENT) and
    hands over to homing."""
    sim_port, can_port, gcs_port = free_udp_port(), free_can_port(), free_udp_port()
    ap = _lockstep_daemon(tmp_path, sim_port, can_port, gcs_port)
    c = client(gcs_port)
    sitl = None
    try:
        wp = [(1, 16, 40 * 10_000, -10 * 10_000, 10.0), (1, 16, 100 * 10_000, -10 * 10_000, 12.0), (2, 20, 0, 0, 0.0),
              (2, 21, 0, 0, 0.0)]
        assert _upload(c, wp) == mavutil.mavlink.MAV_MISSION_ACCEPTED
        assert _upload(c, [(1, 16, 0, 0, -3.0)]) == mavutil.mavlink.MAV_MISSION_INVALID_PARAM7  # above the surface
        assert arm_accepted(c)
        c.mav.command_long_send(1, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0)  # AUTO
        assert wait_ack(c, 176).result == 0
        sitl = _sitl(tmp_path, sim_port, can_port, 200.0)
        reached, current, texts = [], [], []
        end = time.time() + 60
        while time.time() < end and (len(reached) < 2 or "mode HOMING" not in texts):
            m = c.recv_match(type=["MISSION_ITEM_REACHED", "MISSION_CURRENT", "STATUSTEXT"], blocking=True,
                             timeout=0.5)
            if m is None:
                if time.time() > end:
                    break
                continue
            if m.get_type() == "MISSION_ITEM_REACHED":
                reached.append(m.seq)
            elif m.get_type() == "MISSION_CURRENT":
                current.append(m.seq)
            else:
                texts.append(m.text)
    finally:
        c.close()
        for p in [x for x in (sitl, ap) if x is not None]:
            stop(p)
    assert reached[:2] == [0, 1], reached  # the two waypoints (item 0 in a local frame is flown, not home)
    assert current and current[0] <= reached[0] < current[-1], (current, reached)
    assert "mode HOMING" in texts
    summary = json.loads((tmp_path / "autopilot.json").read_text())
    modes = [m for _, m in summary["modes"]]
    assert modes[:2] == ["AUTO", "HOMING"], modes


def test_a_signing_key_open_to_others_is_refused_naming_the_file(tmp_path):
    """Anyone who can read the key can sign commands to the vehicle: like ssh with a private key, a key file
    that group or others can read or write is refused, with the chmod that fixes it; a bad key is named too."""
    from drivers.gcs_link import load_signing_key

    key = tmp_path / "key"
    key.write_text(KEY.hex())
    for mode in (0o644, 0o640, 0o604, 0o620):
        key.chmod(mode)
        with pytest.raises(ValueError, match=f"{key}: the signing key is open to group or others .*chmod 600"):
            load_signing_key(key)
    key.chmod(0o600)
    assert load_signing_key(key) == KEY
    key.write_text("zz" * 32)
    with pytest.raises(ValueError, match="64 hex digits"):
        load_signing_key(key)
    with pytest.raises(ValueError, match="cannot read the signing key"):
        load_signing_key(tmp_path / "missing")
    # and the daemon says so at start, without a traceback
    key.write_text(KEY.hex())
    key.chmod(0o644)
    r = subprocess.run([sys.executable, "-m", "autopilot", "--signing-key-file", str(key), "--no-state",
                        "--sim-url", "udpout:127.0.0.1:9", "--idle-timeout", "1"], capture_output=True, text=True,
                       timeout=60, check=False)
    assert r.returncode != 0 and "chmod 600" in r.stderr and "Traceback" not in r.stderr


def test_identity_time_standard_modes_and_the_chart_as_fence(tmp_path):
    """What a station asks a vehicle it has just met: AUTOPILOT_VERSION (version, uid), SYSTEM_TIME,
    COMPONENT_METADATA, TIMESYNC, the modes by the standard-modes protocol, a mode by its standard meaning, and
    the fence (the chart)."""
    from configs.param_metadata import mavlink_crc32
    from drivers.mavlink_dialect import load_dialect

    auv = load_dialect()  # AVAILABLE_MODES / CURRENT_MODE are in development.xml, which the project dialect has
    port = free_udp_port()
    p = start(tmp_path, port)
    try:
        c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190,
                                       dialect="auv")
        assert c.wait_heartbeat(timeout=20) is not None and auv is not None

        def ask(msg_id: int, param2: float = 0.0, kind: str = "", n: int = 1) -> list:
            c.mav.command_long_send(1, 1, 512, 0, msg_id, param2, 0, 0, 0, 0, 0)
            got, end = [], time.time() + 3
            while time.time() < end and len(got) < n:
                m = c.recv_match(type=kind, blocking=True, timeout=0.2)
                if m is not None:
                    got.append(m)
            return got

        (ver,) = ask(148, kind="AUTOPILOT_VERSION")
        assert ver.flight_sw_version >> 8 == 0x000100 and ver.flight_sw_version & 0xFF == 255  # 0.1.0 official
        assert ver.uid != 0 and any(ver.uid2) and ver.capabilities & 256 and ver.capabilities & 128
        (st,) = ask(2, kind="SYSTEM_TIME")
        assert abs(st.time_unix_usec / 1e6 - time.time()) < 5.0 and st.time_boot_ms > 0
        # the parameter metadata the standard way: COMPONENT_METADATA names the general file in the FTP folder
        # (the log folder, beside the parameter store), which names the parameters' file, each by MAVLink's CRC32
        (cm,) = ask(397, kind="COMPONENT_METADATA")
        logs = tmp_path / "logs"
        general = (logs / "component_general.json").read_bytes()
        assert cm.uri == "mftp://[;comp=1]/component_general.json" and cm.file_crc == mavlink_crc32(general)
        (entry,) = json.loads(general)["metadataTypes"]
        params_json = (logs / "param_metadata.json").read_bytes()
        assert entry == {"type": 1, "uri": "mftp://[;comp=1]/param_metadata.json",
                         "fileCrc": mavlink_crc32(params_json)}
        assert len(json.loads(params_json)["parameters"]) > 100
        c.mav.timesync_send(0, 123456789)
        ts = c.recv_match(type="TIMESYNC", blocking=True, timeout=3)
        assert ts is not None and ts.ts1 == 123456789 and ts.tc1 > 0
        modes = ask(435, 0, "AVAILABLE_MODES", n=7)
        names = {m.mode_name: (m.custom_mode, m.standard_mode) for m in modes}
        assert names == {"MANUAL": (19, 0), "HOLD": (2, 4), "AUTO": (3, 6), "GUIDED": (4, 0), "HOMING": (6, 5),
                         "DOCKING": (23, 0), "SURFACE": (9, 0)}
        assert {m.number_modes for m in modes} == {7} and sorted(m.mode_index for m in modes) == list(range(1, 8))
        c.mav.command_long_send(1, 1, 262, 0, 5, 0, 0, 0, 0, 0, 0)  # DO_SET_STANDARD_MODE SAFE_RECOVERY
        assert wait_ack(c, 262).result == 0
        end, cur = time.time() + 3, None
        while time.time() < end:
            m = c.recv_match(type="CURRENT_MODE", blocking=True, timeout=0.3)
            if m is not None and m.custom_mode == 6:
                cur = m
                break
        assert cur is not None and cur.standard_mode == 5 and cur.intended_custom_mode == 6  # HOMING, asked for
        c.mav.command_long_send(1, 1, 262, 0, 8, 0, 0, 0, 0, 0, 0)  # TAKEOFF: not a mode of this vehicle
        assert wait_ack(c, 262).result == 2
        c.mav.command_long_send(1, 1, 262, 0, 7, 0, 0, 0, 0, 0, 0)  # LAND: DOCKING is not one (QGroundControl)
        assert wait_ack(c, 262).result == 2
        # the fence before any upload: the chart's three circles and one four-vertex polygon
        c.mav.mission_request_list_send(1, 1, 1)
        count = c.recv_match(type="MISSION_COUNT", blocking=True, timeout=3)
        assert count is not None and count.count == 7 and count.mission_type == 1
        cmds = []
        for seq in range(count.count):
            c.mav.mission_request_int_send(1, 1, seq, 1)
            it = c.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=3)
            cmds.append((it.command, it.param1, it.frame))
        assert cmds == [(5004, 30.0, 5), (5004, 20.0, 5), (5004, 15.0, 5)] + [(5002, 4.0, 5)] * 4
        c.close()
    finally:
        stop(p)
    g = gcs_counters(p, tmp_path)
    assert g["handler_errors"] == 0 and g["command_refused"] == 2, g  # TAKEOFF and LAND


@pytest.mark.slow
def test_a_mission_with_speed_jump_and_loiter_is_flown_paused_and_resumed(tmp_path):
    """DO_CHANGE_SPEED, two waypoints repeated once by DO_JUMP, NAV_LOITER_TIME, flown in lockstep and reported
    item by item (the repeat too); a HOLD in the middle pauses the mission on its current item and AUTO resumes
    it there."""
    sim_port, can_port, gcs_port = free_udp_port(), free_can_port(), free_udp_port()
    ap = _lockstep_daemon(tmp_path, sim_port, can_port, gcs_port)
    c = client(gcs_port)
    sitl = None
    items = [(2, 178, 0, 0, 0.0, 0.0, 1.0, 0.0), (1, 16, 400_000, -100_000, 8.0, 0.0, 0.0, 0.0),
             (1, 16, 1_000_000, -100_000, 8.0, 0.0, 0.0, 0.0), (2, 177, 0, 0, 0.0, 1.0, 1.0, 0.0),
             (1, 19, 600_000, -600_000, 8.0, 240.0, 0.0, 40.0)]
    reached, current, texts, modes = [], [], [], []
    try:
        c.mav.mission_count_send(1, 1, len(items), 0)
        end, ack = time.time() + 10, None
        while time.time() < end and ack is None:
            m = c.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=0.5)
            if m is not None and m.get_type() == "MISSION_ACK":
                ack = m.type
            elif m is not None:
                frame, cmd, x, y, z, p1, p2, p3 = items[m.seq]
                c.mav.mission_item_int_send(1, 1, m.seq, frame, cmd, 0, 1, p1, p2, p3, 0, x, y, z, 0)
        assert ack == 0
        assert arm_accepted(c)
        c.mav.command_long_send(1, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0)  # AUTO
        assert wait_ack(c, 176).result == 0
        # the pause lasts 0.5-1.5 s of wall time (a heartbeat in HOLD, then AUTO): 40-120 s of lockstep time
        sitl = _sitl(tmp_path, sim_port, can_port, 1500.0)
        paused = resumed = None
        end = time.time() + 120
        while time.time() < end:
            if "mission complete" in texts and end > time.time() + 1.0:
                end = time.time() + 1.0  # the last MISSION_ITEM_REACHED follows the text
            m = c.recv_match(type=["MISSION_ITEM_REACHED", "MISSION_CURRENT", "STATUSTEXT", "HEARTBEAT"],
                             blocking=True, timeout=0.5)
            if m is None:
                continue
            kind = m.get_type()
            if kind == "MISSION_ITEM_REACHED":
                reached.append(m.seq)
            elif kind == "MISSION_CURRENT":
                current.append(m.seq)
                if paused is None and reached == [0, 1] and m.seq == 2:  # on the second leg: pause
                    c.mav.command_long_send(1, 1, 176, 0, 1, 2, 0, 0, 0, 0, 0)  # HOLD
                    paused = time.time()
            elif kind == "STATUSTEXT":
                texts.append(m.text)
            elif kind == "HEARTBEAT" and m.get_srcSystem() == 1:
                modes.append(m.custom_mode)
                if paused is not None and resumed is None and m.custom_mode == 2 and time.time() > paused + 0.5:
                    resumed = (list(reached), current[-1])
                    c.mav.command_long_send(1, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0)  # AUTO again
    finally:
        c.close()
        for p in [x for x in (sitl, ap) if x is not None]:
            stop(p)
    assert reached == [0, 1, 2, 1, 2, 4], (reached, texts[-5:])  # the jump's repeat, then the loiter
    assert resumed is not None and resumed == ([0, 1], 2)  # paused on item 2, nothing reached meanwhile
    assert 2 in modes and "mission complete" in texts
    # ended by the stop above, with its outputs written: the HOLD that follows the mission circles clear of the
    # chart (its old straight course met obstacle 0 some 50 s on, and the judge ended the run)
    assert json.loads((tmp_path / "sitl_result.json").read_text())["reason"] == "stopped by signal 15"
    z = np.load(tmp_path / "truth.npz")
    cols = list(z["truth_columns"])
    tr = z["truth"]
    rpm, n, e = tr[:, cols.index("x16")], tr[:, cols.index("x6")], tr[:, cols.index("x7")]
    t = tr[:, 0]
    d = np.hypot(n - 60.0, e + 60.0)
    # the loiter's 240 s end with the mission (the path there may pass the loiter point before: the pause's circle)
    t_end = next(te for te, ev in json.loads((tmp_path / "autopilot.json").read_text())["events"]
                 if ev == "mission complete")
    t_arrive = t_end - 240.0
    loitering = (t > t_arrive + 10.0) & (t < t_arrive + 230.0)  # AUTO for certain (the pause came before)
    assert np.median(rpm[loitering]) == pytest.approx(1.0 / (0.012 * 2 * np.pi / 60.0), abs=15.0)  # 1 m/s
    ring = d[(t > t_arrive + 150.0) & (t < t_arrive + 240.0)]  # settled on the circle, before the loiter ends
    assert len(ring) > 100 and 32.0 < ring.min() and ring.max() < 48.0, (ring.min(), ring.max())  # 40 m
