"""Pilot and companion control end to end: the simulator and the daemon as processes, a raw pymavlink ground
station on a real UDP link. GUIDED: a DO_REPOSITION (as MAVProxy's `guided LAT LON ALT` sends it) takes the
vehicle to the point at the depth and it holds there. MANUAL: a rudder step on MANUAL_CONTROL turns the vehicle
the way the stick points, and the fins and propeller go neutral when the sticks stop coming. Processes are
ended by pid."""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil

from autopilot.gcs.mission_items import ned_to_geodetic
from benchmarks.common import stop
from configs.schema import CONFIG_DIR
from drivers.can_loopback import free_port as free_can_port
from drivers.mavlink_link import free_udp_port
from harness.pair import ROOT, autopilot_command, sitl_command

pytestmark = pytest.mark.slow


def _still_water(tmp: Path) -> Path:
    """The default scenario without its current (the hold is then a drift: see guidance/goto.py)."""
    text = (CONFIG_DIR / "scenarios" / "dock.toml").read_text()
    text = re.sub(r"(?m)^speed_m_s = 0\.2$", "speed_m_s = 0.0", text)
    text = re.sub(r"(?m)^gm_sigma_m_s = 0\.03", "gm_sigma_m_s = 0.0", text)
    assert "speed_m_s = 0.0" in text and "gm_sigma_m_s = 0.0" in text
    path = tmp / "still.toml"
    path.write_text(text)
    return path


def _pair(out: Path, sitl_args: list[str], ap_args: list[str]):
    sim_port, can_port, gport = free_udp_port(), free_can_port(), free_udp_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gport}", source_system=255, source_component=190)
    sitl = subprocess.Popen(sitl_command(sim_port, can_port, out, "--quiet", *sitl_args), cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ap = subprocess.Popen(autopilot_command(sim_port, can_port, out, "--quiet", "--idle-timeout", "2", "--no-state",
                                            *ap_args, gcs=[f"udpout:127.0.0.1:{gport}"],
                                            prefix=(sys.executable, "-m")),
                          cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return gcs, sitl, ap


def _truth(out: Path):
    z = np.load(out / "truth.npz")
    cols = list(z["truth_columns"])
    tr = z["truth"]
    return {name: tr[:, cols.index(col)] for name, col in
            (("t", "t_s"), ("n", "x6"), ("e", "x7"), ("depth", "x8"), ("psi", "x11"), ("rudder", "x12"),
             ("rpm", "x16"))}


def test_guided_reposition_goes_to_the_point_at_the_depth_and_holds(tmp_path):
    target_n, target_e, target_depth = -50.0, 30.0, 5.0  # behind the start: the vehicle must turn round
    out = tmp_path / "guided"
    out.mkdir()
    gcs, sitl, ap = _pair(out, ["--scenario", str(_still_water(tmp_path)), "--time-limit", "400"],
                          ["--arm", "--mode", "GUIDED"])
    acks, modes = [], set()
    try:
        hb = gcs.wait_heartbeat(timeout=60)
        assert hb is not None
        modes.add(hb.custom_mode)
        lat, lon = ned_to_geodetic(target_n, target_e, 36.8, -121.9)
        gcs.mav.command_int_send(1, 1, mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                 mavutil.mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1,
                                 mavutil.mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, 0,
                                 round(lat * 1e7), round(lon * 1e7), -target_depth)
        # a point 80 km away, and one inside charted obstacle 0 (22 m from its centre), are refused and change
        # nothing
        gcs.mav.command_int_send(1, 1, 6, 192, 0, 0, -1, 1, 0, 0, int(37.5e7), int(-121.9e7), -5.0)
        lat_in, lon_in = ned_to_geodetic(40.0, 40.0, 36.8, -121.9)
        gcs.mav.command_int_send(1, 1, 6, 192, 0, 0, -1, 1, 0, 0, round(lat_in * 1e7), round(lon_in * 1e7), -5.0)
        end = time.time() + 20
        while time.time() < end and len(acks) < 3:
            m = gcs.recv_match(type=["COMMAND_ACK", "HEARTBEAT"], blocking=True, timeout=0.5)
            if m is not None and m.get_type() == "COMMAND_ACK" and m.command == 192:
                acks.append(m.result)
            elif m is not None and m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1:
                modes.add(m.custom_mode)
        sitl.communicate(timeout=900)
    finally:
        stop(sitl)
        stop(ap)
        gcs.close()
    assert acks == [0, 2, 2]  # ACCEPTED, then DENIED twice
    assert 4 in modes  # GUIDED's number in the heartbeat
    events = [e for _t, e in json.loads((out / "autopilot.json").read_text())["events"]]
    assert "guided: to N -50.0 E 30.0 at 5.0 m" in events
    assert any(e.startswith("guided: arrived") for e in events)
    tr = _truth(out)
    dist = np.hypot(tr["n"] - target_n, tr["e"] - target_e)
    inside = np.nonzero(dist <= 5.0)[0]
    assert len(inside), f"never within 5 m (closest {dist.min():.1f} m)"
    k0 = inside[0]
    held_s = tr["t"][-1] - tr["t"][k0]
    assert held_s > 200.0  # arrived in time to show a hold of several minutes
    assert dist[k0:].max() <= 5.0, f"left the 5 m circle: {dist[k0:].max():.1f} m"
    assert np.abs(tr["depth"][k0:] - target_depth).max() < 1.0


def test_guided_reposition_in_a_current_holds_the_point_heading_into_it(tmp_path):
    """The default scenario's 0.2 m/s current: the hold is the weathervane (guidance.goto.station_keep) on the
    DVL's own current (bottom less water track), taken once the vehicle runs up-current onto the point."""
    target_n, target_e, target_depth = -50.0, 30.0, 5.0
    out = tmp_path / "guided_current"
    out.mkdir()
    gcs, sitl, ap = _pair(out, ["--time-limit", "900"], ["--arm", "--mode", "GUIDED"])
    try:
        assert gcs.wait_heartbeat(timeout=60) is not None
        lat, lon = ned_to_geodetic(target_n, target_e, 36.8, -121.9)
        gcs.mav.command_int_send(1, 1, mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                 mavutil.mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1,
                                 mavutil.mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, 0,
                                 round(lat * 1e7), round(lon * 1e7), -target_depth)
        sitl.communicate(timeout=900)
    finally:
        stop(sitl)
        stop(ap)
        gcs.close()
    events = json.loads((out / "autopilot.json").read_text())["events"]
    # (GUIDED entered at the start holds where it is until the reposition comes)
    sent = next(t for t, e in events if e == "guided: to N -50.0 E 30.0 at 5.0 m")
    held = [t for t, e in events if t > sent and e.startswith("guided: arrived") and e.endswith("into the current")]
    assert held, [e for _t, e in events if e.startswith("guided")]
    assert not any("FAILSAFE" in e or "going back" in e for _t, e in events if _t >= held[0])
    tr = _truth(out)
    z = np.load(out / "truth.npz")
    cols = list(z["truth_columns"])
    cn, ce = z["truth"][:, cols.index("current_n")], z["truth"][:, cols.index("current_e")]
    k0 = int(np.searchsorted(tr["t"], held[0]))
    assert tr["t"][-1] - tr["t"][k0] > 400.0  # a hold of several minutes
    dist = np.hypot(tr["n"] - target_n, tr["e"] - target_e)
    assert dist[k0:].max() <= 5.0, f"left the 5 m circle: {dist[k0:].max():.1f} m"
    assert np.abs(tr["depth"][k0:] - target_depth).max() < 1.0
    # nose into the true current (the direction it comes from) within the hold's 30 deg and the approach's slack
    into = np.arctan2(-ce[k0:], -cn[k0:])
    off = np.degrees(np.abs((tr["psi"][k0:] - into + np.pi) % (2 * np.pi) - np.pi))
    assert np.percentile(off, 90) < 45.0

def test_manual_control_rudder_step_turns_the_vehicle_and_the_timeout_neutralises(tmp_path):
    out = tmp_path / "manual"
    out.mkdir()
    gcs, sitl, ap = _pair(out, ["--realtime", "--time-limit", "60"], ["--realtime", "--arm", "--mode", "MANUAL"])
    texts, servo = [], []
    try:
        assert gcs.wait_heartbeat(timeout=60) is not None
        t0 = time.time()
        while time.time() - t0 < 12.0:  # yaw right at 80 %, ahead at 80 %, 20 Hz
            gcs.mav.manual_control_send(1, 800, 0, 500, 800, 0)
            m = gcs.recv_match(blocking=True, timeout=0.05)
            if m is not None and m.get_type() == "SERVO_OUTPUT_RAW":
                servo.append((time.time() - t0, m.servo1_raw, m.servo5_raw))
        t_stop = time.time() - t0
        while time.time() - t0 < t_stop + 4.0:  # the sticks stop
            m = gcs.recv_match(blocking=True, timeout=0.1)
            if m is None:
                continue
            if m.get_type() == "SERVO_OUTPUT_RAW":
                servo.append((time.time() - t0, m.servo1_raw, m.servo5_raw))
            elif m.get_type() == "STATUSTEXT":
                texts.append((time.time() - t0, m.text))
    finally:
        stop(ap)
        stop(sitl)
        gcs.close()
    tr = _truth(out)
    # the rudder went to 80 % of its travel the way that yaws the vehicle to starboard, the heading rose
    steering = [(t, r, p) for t, r, p in servo if 2.0 < t < t_stop]
    assert steering and all(r == 1500 - 400 for _t, r, _p in steering)  # Ndr < 0: -0.8 of the travel
    assert all(p == 1500 + 400 for _t, _r, p in steering)  # 80 % ahead
    active = tr["rudder"] < -0.5 * math.radians(20.0)
    psi = np.unwrap(tr["psi"][active])
    assert len(psi) > 100 and psi[-1] - psi[0] > math.radians(10.0)  # heading increasing: a starboard turn
    lost = [t for t, text in texts if text.startswith("pilot input lost")]
    assert lost and t_stop < lost[0] < t_stop + 2.0  # FS_PILOT_TIMEOUT 1 s (and the 1 Hz streams' phase)
    after = [(r, p) for t, r, p in servo if t > lost[0] + 0.6]
    assert after and all(r == 1500 and p == 1500 for r, p in after)  # fins neutral, propeller stopped
