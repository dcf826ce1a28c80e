"""Terminal homing pieces: the relative-fix filter (autopilot.nav.dock_estimator.RelativeFixFilter) and the
mission's terminal heading law (autopilot.mission.Mission.terminal_heading)."""
from __future__ import annotations

import math

import numpy as np

from autopilot.nav.dock_estimator import RelativeFixFilter, RelativeFixParams


def _run_filter(seed: int, sigma: float, bias: np.ndarray, n: int = 40):
    rng = np.random.default_rng(seed)
    f = RelativeFixFilter(RelativeFixParams())
    v = np.array([1.0, 0.2])  # relative velocity given to the filter; the truth moves at v + bias
    truth = np.array([-40.0, 3.0])
    raw_err, filt_err = [], []
    for k in range(n * 50):  # 50 Hz ticks, a fix every second
        t = k * 0.02
        truth = truth + (v + bias) * 0.02
        if k % 50 == 0:
            z = truth + rng.normal(0.0, sigma, 2)
            f.predict(t, v)
            f.update(t, z, sigma ** 2 * np.eye(2))
            if k >= 20 * 50:
                raw_err.append(np.hypot(*(z - truth)))
                filt_err.append(np.hypot(*(f.position(t) - truth)))
        else:
            f.predict(t, v)
    return f, np.sqrt(np.mean(np.square(raw_err))), np.sqrt(np.mean(np.square(filt_err)))


def test_filter_averages_the_fix_noise_and_learns_the_velocity_bias():
    f, raw, filt = _run_filter(1, 0.35, np.array([0.03, -0.04]))
    assert filt < 0.6 * raw  # 0.35 m per axis fixes (1 deg of bearing at 20 m)
    assert np.allclose(f.x[2:], [0.03, -0.04], atol=0.02)
    assert f.accepted == 40 and f.rejected == 0


def test_filter_gates_a_gross_fix_and_goes_stale():
    f = RelativeFixFilter(RelativeFixParams(max_age_s=5.0))
    for k in range(10):
        f.predict(float(k), [1.0, 0.0])
        assert f.update(float(k), [-30.0 + k, 0.0], 0.01 * np.eye(2))
    assert not f.update(10.0, [-10.0, 25.0], 0.01 * np.eye(2))  # 25 m off: rejected and counted
    assert f.rejected == 1
    p = f.position(10.0)
    assert p is not None and abs(p[0] + 20.0) < 0.1 and abs(p[1]) < 0.1
    assert f.position(9.0 + 5.1) is None  # no accepted fix for longer than max_age_s
    assert f.update(20.0, [-5.0, 1.0], 0.01 * np.eye(2))  # a stale filter restarts from the next fix
    assert np.allclose(f.position(20.0), [-5.0, 1.0])
    assert not f.update(21.0, [math.nan, 0.0], np.eye(2)) and f.rejected == 2


def _mission():
    from autopilot.__main__ import mission_settings
    from autopilot.mission import Mission
    from configs.autopilot import load_autopilot
    from configs.docking import load_docking
    from configs.homing import load_homing
    from configs.los import load_los

    objs = {"autopilot": load_autopilot(), "homing": load_homing(), "docking": load_docking(), "los": load_los()}
    return Mission(mission_settings(objs), ())


def test_terminal_heading_steers_the_nose_onto_the_axis_and_crabs_against_the_flow():
    from autopilot.mission import DockEstimate

    m = _mission()
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, np.zeros((3, 2)), 2, 0.0)
    # on the axis, still water: straight in
    psi_d, xte = m.terminal_heading(np.array([-20.0, 0.0]), 0.0, dock, None, np.zeros(2), 1.0, 2.65)
    assert abs(psi_d) < 1e-12 and abs(xte) < 1e-12
    # 1 m to starboard, 20 m out: turn to port, by atan(1 / lookahead), lookahead = 0.5 * 17.35 m held within
    # [min, max] of the configuration
    mc = m.s.mission
    delta = max(mc.terminal_lookahead_min_m, min(mc.terminal_lookahead_max_m, mc.terminal_lookahead_gain * 17.35))
    psi_d, xte = m.terminal_heading(np.array([-20.0, 1.0]), 0.0, dock, None, np.zeros(2), 1.0, 2.65)
    assert math.isclose(xte, 1.0) and math.isclose(psi_d, -math.atan(1.0 / delta))
    # the nose counts: the origin on the axis but heading 10 deg to starboard puts the nose 0.46 m off
    _, xte = m.terminal_heading(np.array([-20.0, 0.0]), math.radians(10.0), dock, None, np.zeros(2), 1.0, 2.65)
    assert math.isclose(xte, 2.65 * math.sin(math.radians(10.0)))
    # a 0.1 m/s current to starboard: head into it by asin(0.1 / 1.0); 0.3 m/s: by the crab limit
    cfg = m.s.mission
    psi_d, _ = m.terminal_heading(np.array([-20.0, 0.0]), 0.0, dock, None, np.array([0.0, 0.1]), 1.0, 0.0)
    assert math.isclose(psi_d, -min(math.asin(0.1), cfg.terminal_max_crab_rad))
    psi_d, _ = m.terminal_heading(np.array([-20.0, 0.0]), 0.0, dock, None, np.array([0.0, 0.3]), 1.0, 0.0)
    assert math.isclose(psi_d, -min(math.asin(0.3), cfg.terminal_max_crab_rad))
    # the nose past the entrance plane: no terminal steering
    assert m.terminal_heading(np.array([-1.0, 0.0]), 0.0, dock, None, np.zeros(2), 1.0, 2.65) is None


def test_terminal_heading_crabs_against_the_relative_fix_velocity_bias_within_the_crab_limit():
    from dataclasses import replace

    from autopilot.mission import DockEstimate

    m = _mission()
    m.s = replace(m.s, mission=replace(m.s.mission, terminal_bias_gain=1.0))
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, np.zeros((3, 2)), 2, 0.0)
    # the fixes say the vehicle drifts 0.05 m/s to starboard relative to the dock (a drift the model misses)
    f = m.rel_fix
    for k in range(10):
        f.predict(float(k), [1.0, 0.0])
        f.update(float(k), [-30.0 + k, 0.05 * k], 1e-4 * np.eye(2))
    bias = m._relative_velocity_bias()
    assert bias is not None and abs(bias[1] - 0.05) < 0.01
    psi_d, _ = m.terminal_heading(np.array([-20.0, 0.0]), 0.0, dock, None, np.zeros(2), 1.0, 0.0)
    assert math.isclose(psi_d, -math.asin(bias[1]), rel_tol=1e-9)  # into the unmodelled drift
    # the crab limit holds whatever the bias says
    f.x[2:] = [0.0, 0.5]
    psi_d, _ = m.terminal_heading(np.array([-20.0, 0.0]), 0.0, dock, None, np.zeros(2), 1.0, 0.0)
    assert math.isclose(psi_d, -m.s.mission.terminal_max_crab_rad)
