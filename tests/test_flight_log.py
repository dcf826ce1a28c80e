"""autopilot.flight_log: decimation, the not-decimated records (LBL outcomes, plans), bad input, the file."""
from __future__ import annotations

import math
from collections import deque
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from autopilot.core import Mode, TickOutput
from autopilot.flight_log import SAMPLE_COLUMNS, FlightLog
from autopilot.nav.ekf import RangeResult
from autopilot.steering import SteeringOutput
from harness.report import read_flight_log


class FakeEkf:
    def __init__(self) -> None:
        self.initialised = True
        self.x = np.array([10.0, 20.0, 0.1, -0.2])
        self.range_seq = 0
        self.recent_ranges: deque = deque(maxlen=4)
        self.ranges_accepted = self.ranges_rejected = self.dvl_accepted = self.dvl_rejected = 0
        self.fixes_accepted = self.fixes_rejected = self.reinits = self.current_resets = self.input_faults = 0
        self.rejected_by_reason: dict[str, int] = {}

    def position_sigma(self) -> float:
        return 0.4

    def add_range(self, t: float, beacon: int, res: RangeResult) -> None:
        self.range_seq += 1
        self.recent_ranges.append((self.range_seq, t, beacon, res))


def fake_ap():
    steering = SimpleNamespace(last=None, t_prev=None, last_psi=math.nan, last_depth=math.nan, law_name="hosmc")
    return SimpleNamespace(ekf=FakeEkf(), mission=SimpleNamespace(path=None, plans=0), steering=steering,
                           failsafes=SimpleNamespace(active={}))


def tick(ap, t: float, psi: float = 0.5) -> TickOutput:
    ap.steering.t_prev = t
    ap.steering.last = SteeringOutput(0.01, -0.02, 0.1 * t, -0.01 * t)
    ap.steering.last_psi, ap.steering.last_depth = psi, 8.0 + t
    out = TickOutput((0.01, -0.02, 0.0, 0.0, 1194.0), Mode.HOMING)
    out.psi_d_rad, out.depth_d_m = psi + 0.1, 8.0
    return out


def test_decimated_to_the_rate_with_every_column(tmp_path):
    log, ap = FlightLog(rate_hz=10.0), fake_ap()
    for k in range(101):  # 2 s at 50 Hz
        t = k * 0.02
        log.record(t, ap, tick(ap, t))
    log.save(tmp_path / "f.npz")
    f = read_flight_log(tmp_path / "f.npz")
    s = f["s"]
    assert list(s) == list(SAMPLE_COLUMNS)
    assert len(s["t_s"]) == 21  # 0.0, 0.1, ..., 2.0
    assert np.allclose(np.diff(s["t_s"]), 0.1, atol=1e-9)
    i = 7
    t = s["t_s"][i]
    assert s["sigma_heading"][i] == pytest.approx(0.1 * t) and s["sigma_depth"][i] == pytest.approx(-0.01 * t)
    assert s["depth_m"][i] == pytest.approx(8.0 + t) and s["psi_d_rad"][i] == pytest.approx(0.6)
    assert (s["nav_n"][i], s["nav_e"][i], s["current_e"][i], s["pos_sigma_m"][i]) == (10.0, 20.0, -0.2, 0.4)
    assert s["cmd_rpm"][i] == 1194.0 and f["mode"][i] == "HOMING"
    assert f["meta"]["law"] == "hosmc" and f["meta"]["record_errors"] == 0
    assert not list(tmp_path.glob("*.tmp"))


def test_a_stale_steering_output_is_not_logged_as_this_ticks():
    log, ap = FlightLog(), fake_ap()
    out = tick(ap, 0.0)
    ap.steering.t_prev = -1.0  # the laws did not run in this tick (e.g. MANUAL)
    log.record(0.0, ap, out)
    s = np.array(log.samples[0])
    assert math.isnan(s[SAMPLE_COLUMNS.index("sigma_heading")]) and math.isnan(s[SAMPLE_COLUMNS.index("psi_rad")])


def test_every_range_outcome_and_every_new_plan_is_kept(tmp_path):
    log, ap = FlightLog(rate_hz=1.0), fake_ap()
    ap.ekf.add_range(0.3, 1, RangeResult(True, "ok", 0.4, 0.3))
    ap.ekf.add_range(0.31, 2, RangeResult(False, "gate", 55.0, 400.0))
    path_a = np.array([[0.0, 0.0], [100.0, 50.0]])
    ap.mission.path = path_a
    log.record(0.32, ap, tick(ap, 0.32))
    log.record(0.34, ap, tick(ap, 0.34))  # nothing new: no range, same plan object
    for k in range(6):  # more than the filter's record of 4 between two ticks: 2 are lost and counted
        ap.ekf.add_range(0.5 + k, 3, RangeResult(True, "ok", 0.1 * k, 0.01))
    ap.mission.path = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    log.record(6.0, ap, tick(ap, 6.0))
    log.save(tmp_path / "f.npz")
    f = read_flight_log(tmp_path / "f.npz")
    lbl = f["lbl"]
    assert lbl["beacon_id"].tolist() == [1, 2, 3, 3, 3, 3]
    assert f["lbl_reason"] == ["ok", "gate", "ok", "ok", "ok", "ok"]
    assert lbl["accepted"].tolist() == [1, 0, 1, 1, 1, 1]
    assert lbl["innovation_m"][1] == 55.0 and lbl["d2"][1] == 400.0
    assert lbl["innovation_m"][2:] == pytest.approx([0.2, 0.3, 0.4, 0.5])  # the newest four
    assert f["meta"]["dropped"] == 2
    assert [t for t, _ in f["paths"]] == [0.32, 6.0]
    assert np.array_equal(f["paths"][0][1], path_a) and f["paths"][1][1].shape == (3, 2)


def test_bad_input_is_counted_not_raised():
    log, ap = FlightLog(), fake_ap()
    log.record(math.nan, ap, tick(ap, 0.0))
    log.record(1.0, SimpleNamespace(), tick(ap, 1.0))  # not an autopilot at all
    assert log.record_errors == 2 and log.samples == [] and log.first_error.startswith("ValueError")
    with pytest.raises(ValueError):
        FlightLog(rate_hz=0.0)
@pytest.mark.slow
def test_in_a_closed_loop_run_against_the_simulator(tmp_path):
    """30 s of the default scenario in process (benchmarks.inproc, the two processes' step order): the log's
    LBL records are every range the filter saw, the gate decisions agree with d^2, the samples come at 10 Hz."""
    from benchmarks.inproc import run_scenario
    from configs.scenario import load_scenario

    sc = load_scenario()
    sc = replace(sc, run=replace(sc.run, time_limit_s=30.0), judge=replace(sc.judge, time_limit_s=30.0))
    log = FlightLog()
    seen = {}

    def probe(world, ap, out):
        log.record(ap.t_prev if ap.t_prev is not None else world.t_s, ap, out)  # the tick's own time
        seen["ap"] = ap

    run_scenario(sc, probe=probe, truth=False)
    ap = seen["ap"]
    log.save(tmp_path / "flight.npz")
    f = read_flight_log(tmp_path / "flight.npz")
    t = f["s"]["t_s"]
    assert len(t) == pytest.approx(300, abs=2) and np.allclose(np.diff(t), 0.1, atol=0.021)
    lbl = f["lbl"]
    assert len(lbl["rx_time_s"]) == ap.ekf.range_seq > 20
    gate = ap.ekf.params.range_gate
    ok = np.array([r == "ok" for r in f["lbl_reason"]])
    gated = np.array([r == "gate" for r in f["lbl_reason"]])
    assert np.all(lbl["d2"][ok] <= gate) and np.all(lbl["d2"][gated] > gate)
    assert np.sqrt(np.mean(lbl["innovation_m"][ok] ** 2)) < 2.0  # 0.5 m range noise
    assert len(f["paths"]) >= 1 and f["paths"][0][1].shape[1] == 2
    steer = np.isfinite(f["s"]["sigma_heading"])
    assert steer.mean() > 0.9 and np.all(np.isfinite(f["s"]["nav_n"][t > 5.0]))
    assert f["meta"]["record_errors"] == 0
