"""End to end: auv-sitl and auv-autopilot as separate processes in lockstep over real loopback sockets (MAVLink
UDP and the loopback CAN bus), the default scenario. Processes are ended by pid."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from benchmarks.common import run_pair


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
