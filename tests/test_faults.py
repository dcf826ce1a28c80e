"""The fault matrix in flight (docs/faults.md): each scheduled fault (`auv-sitl --fault`, the scenario's
[[faults]]) in a lockstep flight of the two processes on the default scenario, with the response the matrix
promises: which failsafe trips and when (detection time), the action taken, or a mission that still docks."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from configs.schema import CONFIG_DIR, read_toml
from tests.test_e2e import _truth, mission

pytestmark = [pytest.mark.slow, pytest.mark.e2e]  # missions flown end to end with each fault


def fly(tmp_path: Path, fault: str | None, time_limit: float | None = None, ap_extra: list[str] | None = None):
    sitl = ["--fault", fault] if fault else []
    res, ap = mission(tmp_path, time_limit=time_limit, sitl_extra=sitl, ap_extra=ap_extra)
    return res, ap


def first(ap: dict, prefix: str) -> float | None:
    return next((t for t, e in ap["events"] if e.startswith(prefix)), None)


def test_fault_specs_are_checked_at_the_command_line(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "sitl", "--fault", "fin_jam@30:fin=7,angle_deg=5", "--out",
                        str(tmp_path)], capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 2 and "fault.fin: 7.0 is out of range" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("fault, t0, lo, hi", [
    ("fin_jam@30:fin=1,angle_deg=-10", 30.0, 2.0, 2.4),  # FS_FIN_MISM_S = 2 s, plus the servo's travel
    ("actuator_fault@30", 30.0, 0.0, 0.1),  # the node's own report: at its next status
    # turning it towards obstacle 0, 14.8 m off: at 1200 rpm astern it touched at 59.9 s; full astern stops clear
    ("fin_jam@30:fin=0,angle_deg=15", 30.0, 2.0, 2.4),
], ids=["stern_jammed", "actuator_fault", "rudder_jammed_towards_an_obstacle"])
def test_a_fin_fault_stops_the_vehicle(tmp_path, fault, t0, lo, hi):
    res, ap = fly(tmp_path, fault, time_limit=120.0)
    t_fs = first(ap, "FAILSAFE fin")
    assert t_fs is not None and lo <= t_fs - t0 <= hi, ap["events"]
    assert ap["final_mode"] == "SURFACE" and res["reason"] == "time_limit"  # no contact
    t_stop = first(ap, "stopped without steering")
    assert t_stop is not None and t_stop > t_fs
    truth, cols = _truth(tmp_path)
    t, u, rpm = truth[:, 0], truth[:, cols.index("x0")], truth[:, cols.index("cmd_prop_rpm")]
    assert rpm[(t > t_fs + 0.1) & (t < t_stop)].max() < 0.0  # full astern while moving ...
    assert np.all(rpm[t > t_stop + 0.1] == 0.0) and abs(u[-1]) < 0.25  # ... then stopped


def test_a_lost_rudder_is_found_from_the_heading_and_the_vehicle_stops(tmp_path):
    """The rudder lost at 60 s (free, no force): the servo still reports the commanded angle, so only its effect
    is missing. At the next turn the rudder saturates and the heading does not follow: after FS_STEER_S (10 s) of
    full rudder the fin failsafe stops the vehicle (full astern, then the propeller stopped), clear of everything
    (before: undetected, it circled on to the time limit)."""
    res, ap = fly(tmp_path, "fin_loss@60:fin=0", time_limit=160.0)
    t_fs = first(ap, "FAILSAFE fin")
    assert t_fs is not None and 60.0 + 10.0 <= t_fs <= 60.0 + 30.0, ap["events"]
    assert "rudder without effect" in next(e for _, e in ap["events"] if e.startswith("FAILSAFE fin"))
    t_stop = first(ap, "stopped without steering")
    assert t_stop is not None and t_stop > t_fs and ap["final_mode"] == "SURFACE"
    assert res["reason"] == "time_limit"  # no contact


def test_all_acoustics_lost_trips_navigation_and_surfaces(tmp_path):
    res, ap = fly(tmp_path, "acoustics_lost@30", time_limit=130.0)
    t_fs = first(ap, "FAILSAFE nav")
    assert t_fs is not None and 30.0 + 25.0 <= t_fs <= 30.0 + 30.5, ap["events"]  # FS_NAV_SILENCE after the last
    assert first(ap, "surfaced at") is not None and res["reason"] == "time_limit"


def test_a_stuck_depth_sensor_is_found_and_the_vehicle_surfaces_on_dead_reckoned_depth(tmp_path):
    """Before: the frozen reading held the vehicle 'at depth' while it dove into the sea floor (293 s)."""
    res, ap = fly(tmp_path, "depth_stuck@60", time_limit=160.0)
    t_fs = first(ap, "FAILSAFE depth_sensor")
    assert t_fs is not None and 1.8 <= t_fs - 60.0 <= 2.2, ap["events"]  # 20 samples at 10 Hz
    t_up = first(ap, "surfaced at")
    assert t_up is not None and res["reason"] == "time_limit"
    truth, cols = _truth(tmp_path)
    t, depth = truth[:, 0], truth[:, cols.index("x8")]
    assert depth.max() < 9.0 and 0.2 < depth[t >= t_up].mean() < 1.5  # the true depth: it did surface


def test_a_lost_propeller_is_found_from_the_speed(tmp_path):
    """Through the water (the DVL's water track): the coasting hull falls below 0.4 of the model's speed ~100 s
    after the loss, then 20 s more (over ground, the head current made it 78 s)."""
    _res, ap = fly(tmp_path, "prop_lost@30", time_limit=200.0)
    t_fs = first(ap, "FAILSAFE propulsion")
    assert t_fs is not None and 30.0 + 20.0 <= t_fs <= 30.0 + 140.0, ap["events"]


def test_without_the_usbl_no_approach_is_flown_blind_and_the_docking_is_given_up(tmp_path):
    """USBL off for good: each approach is aborted at the commit point (30 m out) for want of a terminal-homing
    fix, the last one too, and after its back-off the docking ends in SURFACE; the entrance is never crossed
    (before: flown on the LBL and the dock's reports, it missed by 0.64 m)."""
    res, ap = fly(tmp_path, "usbl_off@0", time_limit=1150.0)
    aborts = [(t, e) for t, e in ap["events"] if e.startswith("docking abort")]
    assert len(aborts) == 3 and all("no terminal-homing fix in this approach" in e for _, e in aborts), aborts
    assert 240.0 < aborts[0][0] < 270.0 and aborts[-1][1].endswith("then give up")  # the first commit point
    t_end = first(ap, "docking given up after 3 approaches")
    t_up = first(ap, "surfaced at")
    assert t_end is not None and t_up is not None and t_end < t_up, ap["events"]
    assert res["reason"] == "time_limit" and ap["final_mode"] == "SURFACE"  # no contact, no crossing


def test_a_usbl_outage_costs_one_approach_and_the_next_docks(tmp_path):
    """USBL off for the first 300 s: the first approach is aborted at its commit point, and the second, with
    the USBL back, docks."""
    res, ap = fly(tmp_path, "usbl_off@0+300", time_limit=900.0)
    aborts = [e for _, e in ap["events"] if e.startswith("docking abort")]
    assert aborts == ["docking abort (approach 1 of 3): no terminal-homing fix in this approach -> back off"]
    assert res["docked"], (res["reason"], res["detail"])


@pytest.mark.parametrize("fault, kind, t0, err, bound", [
    ("heading_step@60:step_deg=10", "AHRS heading stepped", 60.0, "lateral_err_m", 0.5),  # before: -1.67 m
    ("depth_bias@60:bias_m=0.3", "depth reading stepped", 60.0, "vertical_err_m", 0.1),  # before: -0.31 m
], ids=["heading", "depth"])
def test_a_sensor_step_is_re_referenced_and_the_vehicle_docks(tmp_path, fault, kind, t0, err, bound):
    """The AHRS heading steps 10 deg, or the pressure sensor 0.3 m, at 60 s: the step checks (FS_HDG_STEP_DEG,
    FS_DEPTH_STEP, FS_STEP_CONFIRM 5 samples) find it against the gyro / the DVL's heave and re-reference the
    reading, and the vehicle docks on the true heading and depth (before: it missed with heading +11.4 deg and
    lateral -1.67 m; with the depth bias it entered 0.31 m shallow)."""
    res, ap = fly(tmp_path, fault)
    found = [(t, e) for t, e in ap["events"] if e.startswith(kind)]
    assert len(found) == 1 and 0.0 < found[0][0] - t0 <= 0.6, ap["events"]  # 5 samples at 50 Hz / 10 Hz
    assert res["docked"], (res["reason"], res["detail"])
    assert ap["failsafes"] == {}, ap["failsafes"]
    assert abs(res["entrance"][err]) < bound  # as without the fault (lateral -0.12 m, vertical -0.01 m)


@pytest.mark.parametrize("fault", ["prop_degraded@30:thrust_factor=0.5", "beacon_dead@0:beacon=1", "dvl_lost@60+60",
                                   "fin_offset@0:fin=0,offset_deg=1.5", "fin_loss@60:fin=1",
                                   "depth_bias@0:bias_m=0.3"])
def test_degraded_but_docks(tmp_path, fault):
    res, ap = fly(tmp_path, fault)
    assert res["docked"], (res["reason"], res["detail"])
    assert ap["failsafes"] == {}, ap["failsafes"]
    if fault.startswith("prop_degraded"):
        assert res["time_s"] > 285.2 + 60.0  # slower: half the thrust
    if fault.startswith("depth_bias"):  # biased from the first sample: no step to find, no second depth sensor
        assert -0.4 < res["entrance"]["vertical_err_m"] < -0.2  # it flies 0.3 m shallower than it believes
        assert not any(e.startswith("depth reading stepped") for _, e in ap["events"])


def test_the_depth_limit_trips_and_surfaces(tmp_path):
    doc = read_toml(CONFIG_DIR / "autopilot.toml")
    doc["failsafe"]["max_depth_m"] = 6.0  # the vehicle starts at 8 m
    cfg = tmp_path / "autopilot.toml"
    cfg.write_text(tomli_w.dumps(doc))
    _res, ap = fly(tmp_path, None, time_limit=120.0, ap_extra=["--config", str(cfg)])
    t_fs = first(ap, "FAILSAFE depth")
    assert t_fs is not None and t_fs <= 0.1, ap["events"]
    assert first(ap, "surfaced at") is not None and ap["final_mode"] == "SURFACE"
    assert json.loads((tmp_path / "sitl_result.json").read_text())["reason"] == "time_limit"


def test_a_daemon_killed_mid_mission_comes_back_armed_in_surface_with_its_parameters(tmp_path):
    """SIGKILL of auv-autopilot while it homes, and a restart as a service manager would do it (no --arm, no
    --mode): from its session record it knows it died armed, so it arms and surfaces, with the parameters of its
    store; the fin node takes its commands at once (the counter resumes from the node's echo)."""
    import os
    import signal
    import subprocess
    import time

    from benchmarks.common import ROOT, stop
    from drivers.can_loopback import free_port as free_can_port
    from drivers.mavlink_link import free_udp_port
    from harness.pair import autopilot_command, sitl_command

    params, session = tmp_path / "params.json", tmp_path / "session.json"
    params.write_text(json.dumps({"format": "auv-autopilot parameters", "version": 1,
                                  "parameters": {"LOS_LOOKAHEAD": 25.0}}))
    stores = ["--params", str(params), "--mission-store", str(tmp_path / "mission.json"), "--session-store",
              str(session), "--quiet", "--idle-timeout", "3"]
    sim_port, can_port = free_udp_port(), free_can_port()
    out1, out2 = tmp_path / "first", tmp_path / "second"
    sitl = subprocess.Popen(sitl_command(sim_port, can_port, tmp_path, "--quiet", "--time-limit", "150"), cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ap1 = subprocess.Popen(autopilot_command(sim_port, can_port, out1, "--arm", "--mode", "AUTO", *stores),
                           cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ap2 = None
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # homing, as the session record says
            rec = json.loads(session.read_text()) if session.exists() else {}
            if rec.get("mode") == "HOMING":
                break
            time.sleep(0.05)
        assert rec.get("mode") == "HOMING" and rec["armed"] and not rec["clean_stop"], rec
        time.sleep(0.5)
        os.kill(ap1.pid, signal.SIGKILL)
        ap1.wait()
        ap2 = subprocess.Popen(autopilot_command(sim_port, can_port, out2, *stores), cwd=ROOT,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        _, err = sitl.communicate(timeout=300)
        assert sitl.returncode == 0, err
        ap2.wait(timeout=60)
    finally:
        for p in (sitl, ap1, ap2):
            if p is not None:
                stop(p)
    res = json.loads((tmp_path / "sitl_result.json").read_text())
    summary = json.loads((out2 / "autopilot.json").read_text())
    assert res["reason"] == "time_limit", res  # no contact
    assert summary["events"][0][1].startswith("restarted after an unclean stop while armed in HOMING")
    assert summary["armed"] and summary["final_mode"] == "SURFACE" and summary["parameters"] == {"LOS_LOOKAHEAD": 25.0}
    assert summary["bad_fin_frames"] == 0 and res["fin_node"]["rejected"]["stale"] == 0
    assert json.loads(session.read_text())["clean_stop"] is True
    truth, cols = _truth(tmp_path)
    depth = truth[:, cols.index("x8")]
    assert depth[-1] < 1.0 < depth.max()  # it surfaced


def test_a_simulator_stall_in_real_time_is_reported_and_the_loop_goes_on(tmp_path):
    """The simulator stops for 2 s of wall time at 10 s (real time, --speedup 2): the daemon says so once, holds
    its last command (its ticks are stamped on the sensors' clock, which stands still), says when the data
    comes back, and the flight goes on."""
    from benchmarks.common import run_pair

    run = run_pair(tmp_path, sitl_args=["--realtime", "--speedup", "2", "--time-limit", "30", "--connect-timeout",
                                        "30", "--fault", "sim_stall@10:stall_s=2"],
                   ap_args=["--realtime"], timeout_s=300, stop_autopilot=True)
    run.check()
    res = json.loads((tmp_path / "sitl_result.json").read_text())
    ap = json.loads((tmp_path / "autopilot.json").read_text())
    silent = [(t, e) for t, e in ap["events"] if e.startswith("no sensor data")]
    back = [(t, e) for t, e in ap["events"] if e == "sensor data again"]
    assert len(silent) == 1 and len(back) == 1 and 9.5 <= silent[0][0] <= 10.5, ap["events"]
    assert res["reason"] == "time_limit" and ap["tick_errors"] == 0 and ap["failsafes"] == {}
    assert res["fin_node"]["timeouts"] == 0  # the node stood still with the simulator: no timeout-neutral
