"""End to end: auv-sitl and auv-autopilot as separate processes in lockstep over real loopback sockets (MAVLink
UDP and the loopback CAN bus), the default scenario. Processes are ended by pid."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from benchmarks.common import run_pair

pytestmark = [pytest.mark.slow, pytest.mark.e2e]  # the two processes fly whole missions


def mission(out: Path, *, seed: int | None = None, time_limit: float | None = None,
            sitl_extra: list[str] | None = None, ap_extra: list[str] | None = None) -> tuple[dict, dict]:
    sitl_args = ["--connect-timeout", "30"] + (sitl_extra or [])
    if seed is not None:
        sitl_args += ["--seed", str(seed)]
    if time_limit is not None:
        sitl_args += ["--time-limit", str(time_limit)]
    run = run_pair(out, sitl_args=sitl_args, ap_args=ap_extra or [], timeout_s=600)
    assert run.sitl_rc == 0, run.sitl_err
    assert run.ap_rc == 0, run.ap_err
    return (json.loads((out / "sitl_result.json").read_text()), json.loads((out / "autopilot.json").read_text()))


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    return mission(tmp_path_factory.mktemp("e2e"))


def test_default_scenario_homes_then_docks(default_run):
    res, ap = default_run
    modes = [m for _, m in ap["modes"]]
    assert modes[:3] == ["AUTO", "HOMING", "DOCKING"], modes
    assert res["docked"], res
    e = res["entrance"]
    assert abs(e["lateral_err_m"]) <= 0.5 and abs(e["vertical_err_m"]) <= 0.5 and abs(e["heading_err_deg"]) <= 10
    assert 0.3 <= e["speed_m_s"] <= 2.0
    assert res["late_commands"] == 0 and ap["failsafes"] == {}


def test_same_seed_same_result_and_truth(default_run, tmp_path):
    res, _ = default_run
    again, _ = mission(tmp_path)
    assert again["truth_sha256"] == res["truth_sha256"] and again["time_s"] == res["time_s"]


def _truth(out: Path):
    import numpy as np

    with np.load(out / "truth.npz") as z:
        cols = list(z["truth_columns"])
        return z["truth"], cols


def _failsafe_time(ap: dict, name: str) -> float:
    return next(t for t, e in ap["events"] if e.startswith(f"FAILSAFE {name}"))


def test_lbl_silence_trips_the_navigation_failsafe_and_surfaces(tmp_path):
    res, ap = mission(tmp_path, time_limit=160.0, sitl_extra=["--lbl-off-after", "60"])
    assert "nav" in ap["failsafes"] and ap["final_mode"] == "SURFACE"
    t_fs = _failsafe_time(ap, "nav")
    # nav_silence_s = 30 after the last accepted range, which came in the last 2 s ping cycle before 60 s
    assert 60.0 - 2.0 + 30.0 <= t_fs <= 60.0 + 30.0 + 0.1
    truth, cols = _truth(tmp_path)
    t, depth = truth[:, cols.index("t_s")], truth[:, cols.index("x8")]
    assert depth[t < t_fs].min() > 5.0  # it was cruising at depth ...
    assert depth[-1] < depth[t >= t_fs][0] - 3.0  # ... and rises once the failsafe is active


def test_fin_node_silence_trips_the_fin_failsafe(tmp_path):
    res, ap = mission(tmp_path, time_limit=60.0, sitl_extra=["--fin-silent-after", "30"])
    assert "fin" in ap["failsafes"] and ap["final_mode"] == "SURFACE"
    t_fs = _failsafe_time(ap, "fin")
    assert 30.0 < t_fs <= 30.0 + 0.5 + 0.1  # fin_status_timeout_s = 0.5


def test_surfacing_from_rest_does_not_stop_the_autopilot(tmp_path):
    """SURFACE from rest: at a few tenths of a metre per second the depth model's CARE can have no certified
    solution (it crashed the daemon at ~78 s); the law holds the last one and the vehicle keeps rising."""
    text = (Path(__file__).resolve().parents[1] / "configs" / "scenarios" / "dock.toml").read_text()
    rest = re.sub(r"(?m)^heading_deg = 30\.0 .*$", "heading_deg = 210.0", text, count=1)
    rest = re.sub(r"(?m)^speed_m_s = 1\.5 .*$", "speed_m_s = 0.0", rest, count=1)
    assert "speed_m_s = 0.0" in rest
    (tmp_path / "rest.toml").write_text(rest)
    res, ap = mission(tmp_path, time_limit=150.0, sitl_extra=["--scenario", str(tmp_path / "rest.toml")],
                      ap_extra=["--mode", "SURFACE"])
    assert res["reason"] == "time_limit" and res["late_commands"] == 0 and ap["final_mode"] == "SURFACE"
    assert ap["control"]["law"] == "sdre_hosmc" and ap["control"]["depth_held_solves"] >= 0
    truth, cols = _truth(tmp_path)
    depth = truth[:, cols.index("x8")]
    assert depth[0] == 8.0 and depth[-1] < 7.0  # rising


@pytest.mark.parametrize("plant, depth_range", [("", (0.3, 0.5)), ("[plant]\nnet_buoyancy_n = -267.0\n", None)],
                         ids=["neutral", "reserve_0.5pct"])
def test_surface_ends_at_the_surface_with_the_propeller_stopped(tmp_path, plant, depth_range):
    """SURFACE from a cruise at 8 m: rise, and at FS_SURF_DEPTH (0.5 m) stop the propeller and neutralise the fins.
    With a reserve of 0.5 % of the weight the hull floats at its draught (origin depth h W/B - h/2 = 0.262 m for
    h = 0.53 m) and stays; the neutral NPS AUV stops just below the waterline and stays there. The origin
    never leaves the water and no "rising again" follows."""
    text = (Path(__file__).resolve().parents[1] / "configs" / "scenarios" / "dock.toml").read_text()
    away = re.sub(r"(?m)^heading_deg = 30\.0 .*$", "heading_deg = 210.0", text, count=1)  # open water
    (tmp_path / "s.toml").write_text(away + "\n" + plant)
    res, ap = mission(tmp_path, time_limit=120.0, sitl_extra=["--scenario", str(tmp_path / "s.toml")],
                      ap_extra=["--mode", "SURFACE"])
    assert res["reason"] == "time_limit" and ap["final_mode"] == "SURFACE"
    surfaced = [(t, e) for t, e in ap["events"] if e.startswith("surfaced at")]
    assert len(surfaced) == 1 and 15.0 < surfaced[0][0] < 60.0, ap["events"]
    assert not any("rising again" in e for _, e in ap["events"])
    truth, cols = _truth(tmp_path)
    t, depth, rpm = truth[:, 0], truth[:, cols.index("x8")], truth[:, cols.index("cmd_prop_rpm")]
    assert depth.min() > 0.0
    after = t >= surfaced[0][0] + 0.2
    assert np.all(rpm[after] == 0.0)
    last = t >= t[-1] - 30.0
    if depth_range is None:
        assert np.all(np.abs(depth[last] - (0.53 / 1.005 - 0.265)) < 0.01)
    else:
        assert np.all((depth[last] > depth_range[0]) & (depth[last] < depth_range[1]))
    assert np.ptp(depth[last]) < 0.01


def test_a_tick_that_raises_gets_a_safe_command_and_the_loop_goes_on(tmp_path, monkeypatch):
    """A defect that makes the tick raise (injected here for five ticks at t = 20 s) must not end the daemon:
    those ticks command fins neutral and the propeller stopped, the first trips the "tick" failsafe (SURFACE)
    with the error's text, and the loop keeps answering the simulator. The daemon runs in this process against
    the real auv-sitl process over the loopback sockets."""
    import subprocess
    import sys

    import numpy as np

    from autopilot.daemon import run as run_daemon
    from benchmarks.common import ROOT, stop
    from benchmarks.inproc import build_autopilot
    from configs.can import load_can_profile
    from drivers.can_bus import open_bus
    from drivers.can_loopback import free_port as free_can_port
    from drivers.mavlink_link import free_udp_port

    sim_port, can_port = free_udp_port(), free_can_port()
    sitl = subprocess.Popen([sys.executable, "-m", "sitl", "--sim-url", f"udpin:127.0.0.1:{sim_port}", "--can-port",
                             str(can_port), "--out", str(tmp_path), "--quiet", "--time-limit", "40"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ap = build_autopilot()
    step = ap.steering.step

    def faulty(t_s, *args, **kw):
        if 20.0 - 1e-9 <= t_s < 20.1 - 1e-9:
            raise ZeroDivisionError("injected")
        return step(t_s, *args, **kw)

    monkeypatch.setattr(ap.steering, "step", faulty)
    bus = open_bus(load_can_profile("default", port=can_port))
    lines: list[str] = []
    try:
        stats = run_daemon(ap, sim_url=f"udpout:127.0.0.1:{sim_port}", can_bus=bus, lockstep=True, rate_hz=50.0,
                           idle_timeout_s=2.0, log=lines.append)
        _, err = sitl.communicate(timeout=60)
    finally:
        bus.shutdown()
        stop(sitl)
    assert sitl.returncode == 0, err
    res = json.loads((tmp_path / "sitl_result.json").read_text())
    assert res["reason"] == "time_limit" and res["late_commands"] == 0  # the loop kept answering
    assert stats.tick_errors == 5 and ap.mode.value == "SURFACE" and "tick" in ap.failsafes.active
    fs = [(t, e) for t, e in stats.events if e.startswith("FAILSAFE tick")]
    assert len(fs) == 1 and abs(fs[0][0] - 20.0) < 1e-6 and "ZeroDivisionError: injected" in fs[0][1]
    assert sum("tick error" in ln and "Traceback" in ln for ln in lines) == 1  # the traceback, once
    truth, cols = _truth(tmp_path)
    t, rpm = truth[:, cols.index("t_s")], truth[:, cols.index("cmd_prop_rpm")]
    rudder = truth[:, cols.index("cmd_rudder_rad")]
    bad = (t > 20.0 - 1e-6) & (t < 20.1 - 1e-6)
    assert bad.sum() == 5 and np.all(rpm[bad] == 0.0) and np.all(rudder[bad] == 0.0)
    assert np.all(rpm[(t > 10.0) & (t < 19.9)] > 0.0) and np.all(rpm[t > 20.2] > 0.0)  # cruising, then surfacing
