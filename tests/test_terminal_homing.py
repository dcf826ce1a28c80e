"""Terminal homing pieces: the relative-fix filter (autopilot.nav.dock_estimator.RelativeFixFilter) and the
mission's terminal heading law (autopilot.homing_docking.Mission.terminal_heading)."""
from __future__ import annotations

import math

import numpy as np
import pytest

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
    assert f.accepted == 39 and f.held == 1 and f.rejected == 0  # the first fix waits for one that agrees


def test_filter_gates_a_gross_fix_and_goes_stale():
    f = RelativeFixFilter(RelativeFixParams(max_age_s=5.0, coast_sigma_m=0.0))  # stale: no coasting
    for k in range(10):
        f.predict(float(k), [1.0, 0.0])
        assert f.update(float(k), [-30.0 + k, 0.0], 0.01 * np.eye(2)) == (k > 0)  # started by the second
    assert not f.update(10.0, [-10.0, 25.0], 0.01 * np.eye(2))  # 25 m off: rejected and counted
    assert f.rejected == 1
    p = f.position(10.0)
    assert p is not None and abs(p[0] + 20.0) < 0.1 and abs(p[1]) < 0.1
    assert f.position(9.0 + 5.1) is None  # no accepted fix for longer than max_age_s
    # a stale filter restarts from two fixes that agree (1 m/s north between them), not from an outlier
    assert not f.update(20.0, [-5.0, 1.0], 0.01 * np.eye(2))
    assert f.position(20.0) is None and f.held == 2
    assert f.update(21.0, [-4.0, 1.0], 0.01 * np.eye(2))
    assert np.allclose(f.position(21.0), [-4.0, 1.0])
    assert not f.update(21.5, [math.nan, 0.0], np.eye(2)) and f.rejected == 2
    f2 = RelativeFixFilter(RelativeFixParams(max_age_s=5.0))
    f2.predict(0.0, [1.0, 0.0])
    for k, (fix, started) in enumerate((([-26.0, 4.0], False), ([-29.0, 0.0], False), ([-28.0, 0.0], True))):
        assert f2.update(float(k), fix, 0.01 * np.eye(2)) == started  # an outlier 4 m off first: not taken
    assert np.allclose(f2.position(2.0), [-28.0, 0.0]) and f2.accepted == 1 and f2.held == 2


def test_a_stale_filter_coasts_on_its_dead_reckoning_and_never_hands_on_an_outlier():
    """Sweep seed 1259 acoustics #6: 5 s without a fix, then an outlier 6 m off. The stale filter keeps giving
    its dead-reckoned position (0.35 m fixes at 1 Hz, then 1 m/s north for the gap) while its sigma is within
    coast_sigma_m; the outlier changes nothing; once the sigma passes the bound, None; and two fixes that agree
    restart it."""
    p = RelativeFixParams(max_age_s=5.0, coast_sigma_m=0.5)
    f = RelativeFixFilter(p)
    cov = 0.35 ** 2 * np.eye(2)
    for k in range(20):
        f.predict(float(k), [1.0, 0.0], 0.015)
        f.update(float(k), [-40.0 + k, 0.0], cov)
    assert f.accepted == 19
    t, coasted = 19.0, []
    while True:
        t = round(t + 0.1, 1)
        f.predict(t, [1.0, 0.0], 0.015)
        if t == 25.0:
            assert not f.update(t, [-40.0 + t, -6.0], cov)  # stale: held as a restart candidate, not used
        pos = f.position(t)
        if pos is None:
            break
        coasted.append(t)
        assert abs(pos[0] - (-40.0 + t)) < 0.3 and abs(pos[1]) < 0.3  # on the dead-reckoned track, not 6 m off
    sig = math.sqrt(max(np.linalg.eigvalsh(f.P[:2, :2])))
    assert coasted[-1] > 19.0 + p.max_age_s + 2.0 and 0.5 < sig < 0.52  # coasted past max_age until the bound
    assert f.update(t + 1.0, [-40.0 + t + 1.0, 0.0], cov) is False  # the candidate at 25 s is too old to agree
    assert f.update(t + 2.0, [-40.0 + t + 2.0, 0.0], cov) and f.position(t + 2.0) is not None
    f0 = RelativeFixFilter(RelativeFixParams(max_age_s=5.0, coast_sigma_m=0.0))
    for k in range(20):
        f0.predict(float(k), [1.0, 0.0], 0.015)
        f0.update(float(k), [-40.0 + k, 0.0], cov)
    f0.predict(24.1, [1.0, 0.0], 0.015)
    assert f0.position(24.1) is None  # without coasting: stale at max_age_s


@pytest.mark.parametrize("latency_s", [0.25, 0.5])
def test_a_late_fix_is_compared_at_its_own_time(latency_s: float):
    """A fix delivered latency_s after it was measured (the USBL's modem), stamped with its measurement time:
    the filter carries its position back to that time, so at 1 m/s it does not lag the truth by the
    latency's 0.25-0.5 m, as it did when such a fix was taken as current."""
    rng = np.random.default_rng(4)
    f = RelativeFixFilter(RelativeFixParams())
    v = np.array([1.0, 0.1])
    errs = []
    for k in range(60 * 50):  # 50 Hz, a fix every second, delivered latency_s late
        t = k * 0.02
        truth = np.array([-60.0, 2.0]) + v * t
        f.predict(t, v)
        if k % 50 == round(latency_s / 0.02):
            t_meas = t - latency_s
            z = np.array([-60.0, 2.0]) + v * t_meas + rng.normal(0.0, 0.1, 2)
            f.predict(t_meas, v)  # a time going back: ignored
            assert f.update(t_meas, z, 0.01 * np.eye(2)) == (k > 50)  # the first waits for the second
            if t > 20.0:
                p = f.position(t)
                assert p is not None
                errs.append(p - truth)
    mean_err = np.mean(errs, axis=0)
    assert abs(mean_err[0]) < 0.05 and abs(mean_err[1]) < 0.05  # was -latency_s * 1.0 m/s along
    assert np.allclose(f.x[2:], 0.0, atol=0.02)  # and no velocity bias made out of the lag
    assert f.t_fix == pytest.approx(t_meas)


def test_dead_reckoned_on_a_measured_velocity_the_filter_takes_the_docks_drift_as_its_bias():
    """Fed the vehicle's own ground velocity (the DVL's bottom track, 0.01 m/s of noise), not the velocity
    relative to the dock: the bias converges on minus the dock's drift, and with the measured velocity's
    smaller noise the filter averages more fixes than with the modelled one's on the same fixes."""
    drift = np.array([0.03, -0.02])  # the dock's, which the filter is not told
    errs = {}
    for noise in (0.015, 0.05):
        rng = np.random.default_rng(7)
        f = RelativeFixFilter(RelativeFixParams())
        truth = np.array([-50.0, 4.0])
        err = []
        for k in range(50 * 50):  # 50 Hz, a fix every second with 0.2 m of noise per axis
            t = k * 0.02
            v = np.array([1.0, -0.08])
            truth = truth + (v - drift) * 0.02
            f.predict(t, v + rng.normal(0.0, 0.01, 2), noise)
            if k % 50 == 0:
                f.update(t, truth + rng.normal(0.0, 0.2, 2), 0.04 * np.eye(2))
                if t >= 20.0:
                    err.append(float(np.hypot(*(f.position(t) - truth))))
        errs[noise] = float(np.sqrt(np.mean(np.square(err))))
        assert np.allclose(f.x[2:], -drift, atol=0.015)
    assert errs[0.015] < 0.9 * errs[0.05]  # 0.082 m against 0.095


def _mission(obstacles=()):
    from autopilot.__main__ import mission_settings
    from autopilot.homing_docking import Mission
    from configs.autopilot import load_autopilot
    from configs.docking import load_docking
    from configs.homing import load_homing
    from configs.los import load_los

    objs = {"autopilot": load_autopilot(), "homing": load_homing(), "docking": load_docking(), "los": load_los()}
    return Mission(mission_settings(objs), tuple(obstacles))


def test_terminal_heading_steers_the_nose_onto_the_axis_and_crabs_against_the_flow():
    from autopilot.homing_docking import DockEstimate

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


def test_terminal_heading_ends_in_pure_pursuit_so_the_axis_heading_error_drops_out():
    """Within terminal_pursuit_margin_m + lookahead of the entrance the nose aims at the point that margin beyond
    the entrance: an error of the estimated axis heading then moves the aim point by margin x error, not by the
    distance to go x error, and the lateral miss no longer depends on it."""
    from autopilot.homing_docking import DockEstimate

    m = _mission()
    c = m.s.mission.terminal_pursuit_margin_m
    assert 0.0 < c < m.s.mission.terminal_lookahead_min_m  # the shipped setting: pursuit in the last few metres
    nose = np.array([-4.0, 0.3])  # the nose 4 m out, 0.3 m to starboard of the true axis (heading north)
    misses = []
    for err_deg in (-3.0, 0.0, 3.0):  # the dock's heading estimate off by this much
        dock = DockEstimate((0.0, 0.0, 10.0), math.radians(err_deg), np.zeros((3, 2)), 2, 0.0)
        psi_d, _ = m.terminal_heading(nose, 0.0, dock, None, np.zeros(2), 1.0, 0.0)
        # where that course crosses the true entrance plane (north = 0), sideways
        misses.append(float(nose[1] + 4.0 * math.tan(psi_d)))
        aim = c * np.array([math.cos(dock.heading_rad), math.sin(dock.heading_rad)])
        assert math.isclose(psi_d, math.atan2(aim[1] - nose[1], aim[0] - nose[0]), abs_tol=1e-12)
    # a straight run on the commanded course crosses the plane where it would with no error, give or take
    # 4 c tan(3 deg) / (4 + c) (0.08 m): aiming along the estimated axis it would be 4 m tan(3 deg) = 0.21 m
    shift = max(abs(x - misses[1]) for x in misses)
    assert shift <= 4.0 * c * math.tan(math.radians(3.0)) / (4.0 + c) + 1e-3
    assert shift < 0.5 * 4.0 * math.tan(math.radians(3.0))


def test_terminal_heading_crabs_against_the_relative_fix_velocity_bias_within_the_crab_limit():
    from dataclasses import replace

    from autopilot.homing_docking import DockEstimate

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
    # a dock's drift in its reports (their rate steps at each 10 s report) gives way to the fixes' (-bias)
    drifting = dock._replace(velocity_ne=(0.0, 0.05))
    psi_r, _ = m.terminal_heading(np.array([-20.0, 0.0]), 0.0, drifting, None, np.zeros(2), 1.0, 0.0)
    assert math.isclose(psi_r, psi_d, rel_tol=1e-12)
    m.s = replace(m.s, mission=replace(m.s.mission, terminal_bias_gain=0.0))  # the reports' alone
    psi_0, _ = m.terminal_heading(np.array([-20.0, 0.0]), 0.0, drifting, None, np.zeros(2), 1.0, 0.0)
    assert math.isclose(psi_0, math.asin(0.05), rel_tol=1e-9)  # the water runs 0.05 m/s to port of the dock
    m.s = replace(m.s, mission=replace(m.s.mission, terminal_bias_gain=1.0))
    # the crab limit holds whatever the bias says
    f.x[2:] = [0.0, 0.5]
    psi_d, _ = m.terminal_heading(np.array([-20.0, 0.0]), 0.0, dock, None, np.zeros(2), 1.0, 0.0)
    assert math.isclose(psi_d, -m.s.mission.terminal_max_crab_rad)


def test_terminal_homing_speeds_up_where_the_cross_flow_needs_more_than_the_largest_crab():
    """The propeller speed of terminal homing: terminal_rpm (above the docking speed) while the largest crab
    holds the flow across the axis at that speed, |w| / (sin(max crab) k) above it, terminal_max_rpm at most; a
    flow along the axis needs no crab and changes nothing; without the vehicle's propeller map terminal_rpm."""
    from autopilot.homing_docking import DockEstimate, Mission, Phase

    base = _mission()
    mc = base.s.mission
    k = 0.012 * 2.0 * math.pi / 60.0  # nps_auv.toml: u = 0.012 n[rad/s], m/s per rpm
    m = Mission(base.s, (), speed_per_rpm_m_s=k)
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, np.zeros((3, 2)), 2, 0.0)  # axis north
    sin_c = math.sin(mc.terminal_max_crab_rad)
    held = 0.9 * sin_c * k * mc.terminal_rpm  # across, m/s: what the largest crab holds at terminal_rpm
    assert m.terminal_rpm(dock, np.array([0.0, held])) == mc.terminal_rpm
    assert m.terminal_rpm(dock, np.array([-0.3, 0.0])) == mc.terminal_rpm  # along the axis
    assert m.terminal_rpm(dock, np.array([0.0, -0.13])) == pytest.approx(0.13 / (sin_c * k))
    assert 0.13 / (sin_c * k) > 1.15 * mc.terminal_rpm  # 1.49 m/s: well above terminal homing's 1.26 m/s
    assert m.terminal_rpm(dock, np.array([0.0, 0.3])) == mc.terminal_max_rpm
    assert mc.docking_rpm < mc.terminal_rpm < mc.terminal_max_rpm <= mc.cruise_rpm
    assert m.terminal_rpm(dock, None) == mc.terminal_rpm
    assert base.terminal_rpm(dock, np.array([0.0, 0.3])) == mc.terminal_rpm  # no propeller map
    # the mission's output in the terminal phase carries it
    m.phase, m.path = Phase.ARRIVED, np.array([[-100.0, 0.0], [0.0, 0.0]])
    out = m.step(0.0, np.array([-20.0, 0.0]), 0.0, 1.0, dock, current_ne=np.array([0.0, 0.12]),
                 water_speed_m_s=1.0)
    assert out.terminal and out.rpm == pytest.approx(0.12 / (sin_c * k))


def test_an_approach_outside_the_funnel_is_aborted_backed_off_and_homed_again():
    """Mission.step in the arrived phase (terminal homing): the nose far off the axis between the check and the
    commit distance aborts; the back-off turns square to the axis on the vehicle's side at docking speed until
    backoff_lateral_m off it, then homes again; the last approach is flown whatever it predicts."""
    from dataclasses import replace

    from autopilot.homing_docking import DockEstimate, Phase

    m = _mission()
    assert m.s.mission.max_approaches == 3 and m.s.mission.abort_commit_distance_m >= 24.0  # a 90 deg turn: 23.7 m
    # a funnel (the configuration's is open): 2 m and 20 deg
    mc = replace(m.s.mission, abort_lateral_m=2.0, abort_heading_rad=math.radians(20.0))
    m.s = replace(m.s, mission=mc)
    nodes = np.array([[-150.0, -259.8], [-150.0, 259.8], [0.0, 0.0]])
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, nodes, 2, 0.0)
    d = 0.5 * (mc.abort_check_distance_m + mc.abort_commit_distance_m)
    m.phase, m.path = Phase.ARRIVED, np.array([[-100.0, 0.0], [0.0, 0.0]])
    inside = m.step(0.0, np.array([-d - 2.65, mc.abort_lateral_m - 1.0]), 0.0, 1.0, dock, nose_offset_m=2.65)
    assert inside.phase is Phase.ARRIVED and not any("abort" in e for e in inside.events)
    out = m.step(0.1, np.array([-d - 2.65, -(mc.abort_lateral_m + 1.0)]), 0.0, 1.0, dock, nose_offset_m=2.65)
    assert out.phase is Phase.BACKOFF and any(e.startswith("docking abort (approach 1 of 3)") for e in out.events)
    assert math.isclose(out.psi_d_rad, -0.5 * math.pi) and out.rpm == mc.docking_rpm  # away, to port
    assert m.approach == 2
    # heading -90 deg, the nose 2.65 m further to port than the origin
    still = m.step(0.2, np.array([-d, -mc.backoff_lateral_m + 3.65]), -0.5 * math.pi, 1.0, dock, nose_offset_m=2.65)
    assert still.phase is Phase.BACKOFF
    home = m.step(0.3, np.array([-d, -mc.backoff_lateral_m + 1.65]), -0.5 * math.pi, 1.0, dock, nose_offset_m=2.65)
    assert home.phase is Phase.HOMING and m.path is not None and any("homing again" in e for e in home.events)
    # a heading far off the axis aborts too; on the last approach nothing does
    m.phase = Phase.ARRIVED
    out = m.step(0.4, np.array([-d - 2.0, 0.0]), mc.abort_heading_rad + 0.1, 1.0, dock, nose_offset_m=2.65)
    assert out.phase is Phase.BACKOFF and m.approach == 3
    m.phase = Phase.ARRIVED
    last = m.step(0.5, np.array([-d - 2.65, 30.0]), 0.0, 1.0, dock, nose_offset_m=2.65)
    assert last.phase is Phase.ARRIVED and m.approach == 3
    # committed: closer than the commit distance nothing aborts
    m2 = _mission()
    m2.s = m.s
    m2.phase, m2.path = Phase.ARRIVED, m.path
    late = m2.step(0.0, np.array([-mc.abort_commit_distance_m + 5.0, 20.0]), 0.0, 1.0, dock, nose_offset_m=2.65)
    assert late.phase is Phase.ARRIVED


def test_terminal_homing_takes_over_only_while_the_line_to_the_dock_clears_the_chart():
    """DOCKING within terminal_distance_m: the live-axis law (it knows nothing of the chart) steers only while
    the line from the vehicle to the dock keeps the homing safety radius from every charted obstacle; else the
    docking path (checked clear of the chart when planned) is flown on."""
    from autopilot.homing_docking import DockEstimate, Phase
    from geometry.planar import Circle

    nodes = np.array([[-150.0, -259.8], [-150.0, 259.8], [0.0, 0.0]])
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, nodes, 2, 0.0)
    # the docking path bends round to starboard of an obstacle that sits on the straight line to the dock
    path = np.array([[-50.0, 20.0], [-30.0, 25.0], [-10.0, 5.0], [0.0, 0.0]])
    pos = np.array([-50.0, 20.0])
    outs = {}
    for name, obstacles in (("clear", ()), ("blocked", (Circle((-25.0, 10.0), 4.0),))):
        m = _mission(obstacles)
        assert m.s.mission.terminal_distance_m > math.hypot(*pos)
        m.phase, m.path, m._docking_path = Phase.DOCKING, path, True
        m.last_plan_t, m.plan_dock_time = 0.0, dock.time_s  # no replan at this step
        outs[name] = m.step(0.0, pos, 0.0, 1.0, dock)
    assert outs["clear"].terminal and not outs["blocked"].terminal
    # the blocked one follows the path (its first leg heads north-east of the line to the dock) ...
    path_course = math.atan2(5.0, 20.0)
    assert abs(math.remainder(outs["blocked"].psi_d_rad - path_course, 2 * math.pi)) < math.radians(15.0)
    # ... while the clear one steers for the axis, south-east
    assert outs["clear"].psi_d_rad < -math.radians(10.0)


def test_terminal_homing_takes_over_only_where_its_largest_intercept_makes_the_axis_and_then_keeps_it():
    """Sweep seed 57 #10: 59 m from the dock the nose was 49 m off the axis 27 m out, on a docking path that loops
    round onto the axis; terminal homing took it straight for the axis and it entered at -27 deg. It now takes
    over only where terminal_max_intercept_deg brings the nose onto the axis abort_align_m before the entrance,
    and once it has, it keeps the approach to the entrance (where that cone has closed)."""
    from autopilot.homing_docking import DockEstimate, Phase

    nodes = np.array([[-150.0, -259.8], [-150.0, 259.8], [0.0, 0.0]])
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, nodes, 2, 0.0)  # the axis points north: along = north
    loop = np.array([[-27.4, 48.8], [-60.0, 60.0], [-90.0, 20.0], [-60.0, 0.0], [0.0, 0.0]])
    m = _mission()
    mc = m.s.mission
    m.phase, m.path, m._docking_path = Phase.DOCKING, loop, True
    m.last_plan_t, m.plan_dock_time = 0.0, dock.time_s  # no replan in these steps
    wide = np.array([-27.4, 48.8])
    assert math.hypot(*wide) < mc.terminal_distance_m
    assert abs(wide[1]) > (-wide[0] - mc.abort_align_m) * math.tan(mc.terminal_max_intercept_rad)
    out = m.step(0.0, wide, math.radians(-61.0), 0.8, dock)
    assert not out.terminal  # the loop is flown: its first leg heads north-west, away from the dock
    loop_course = math.atan2(60.0 - 48.8, -60.0 + 27.4)
    assert abs(math.remainder(out.psi_d_rad - loop_course, 2 * math.pi)) < math.radians(20.0)
    # round the loop, 20.6 m off the axis 29.2 m out: a 45 deg intercept makes it, terminal homing takes over
    inside = np.array([-29.2, 20.6])
    assert m.step(1.0, inside, math.radians(-90.0), 0.8, dock).terminal
    # ... and keeps it 3 m out and 2.5 m off the axis, where no intercept would have let it take over
    near = np.array([-3.0, 2.5])
    assert m.step(2.0, near, math.radians(-30.0), 0.8, dock).terminal
    fresh = _mission()
    fresh.phase, fresh.path, fresh._docking_path = Phase.DOCKING, loop, True
    fresh.last_plan_t, fresh.plan_dock_time = 0.0, dock.time_s
    assert not fresh.step(2.0, near, math.radians(-30.0), 0.8, dock).terminal


def test_an_approach_the_largest_intercept_cannot_bring_onto_the_axis_is_aborted():
    """With the configuration's open funnel, the nose between the check and the commit distance farther off the
    axis than terminal_max_intercept_deg brings onto it abort_align_m before the entrance aborts; an offset
    that intercept can take does not."""
    from autopilot.homing_docking import DockEstimate, Phase

    m = _mission()
    mc = m.s.mission
    assert math.isfinite(mc.abort_align_m) and mc.abort_lateral_m >= 100.0  # the funnel itself is open
    nodes = np.array([[-150.0, -259.8], [-150.0, 259.8], [0.0, 0.0]])
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, nodes, 2, 0.0)
    d = 0.5 * (mc.abort_check_distance_m + mc.abort_commit_distance_m)
    reach = (d - mc.abort_align_m) * math.tan(mc.terminal_max_intercept_rad)
    m.phase, m.path = Phase.ARRIVED, np.array([[-100.0, 0.0], [0.0, 0.0]])
    fine = m.step(0.0, np.array([-d - 2.65, reach - 1.0]), 0.0, 1.0, dock, nose_offset_m=2.65)
    assert fine.phase is Phase.ARRIVED and not any("abort" in e for e in fine.events)
    out = m.step(0.1, np.array([-d - 2.65, reach + 1.0]), 0.0, 1.0, dock, nose_offset_m=2.65)
    assert any(e.startswith("docking abort (approach 1 of 3)") and "deg intercept can take" in e for e in out.events)
    # already farther off the axis than the back-off goes: it homes again at once
    assert reach + 1.0 > mc.backoff_lateral_m and out.phase is Phase.HOMING and m.approach == 2


def test_an_approach_is_judged_with_the_turn_onto_the_intercept_from_the_heading_it_has():
    """Unseen sweep seeds 1259 plant #1 (23.5 m off the axis 40 m out, heading 22 deg away from it) and 1047
    plant #37 (22.2 m off 39.8 m out, 9 deg away): the reach test alone (the 45 deg intercept taken at once:
    34.5 m of reach) flew both on, and they entered at -27.6 deg, 1.45 m off and -18 deg, 1.05 m off. Turning
    onto the intercept at the terminal reference's rate limit (R = U / r_max, 28.6 m at 1.25 m/s and 2.5 deg/s)
    first, they need 48 m and 39 m of the 34.5 m left: aborted. The same offset heading towards the axis needs
    26.7 m, and a vehicle near the axis reaches it on the turn (1.9 m off, 8 deg away: 14.9 m): not aborted."""
    from autopilot.homing_docking import DockEstimate, Phase

    nodes = np.array([[-150.0, -259.8], [-150.0, 259.8], [0.0, 0.0]])
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, nodes, 2, 0.0)

    def aborted(across_m: float, heading_deg: float) -> bool:
        m = _mission()
        m.phase, m.path = Phase.ARRIVED, np.array([[-100.0, 0.0], [0.0, 0.0]])
        psi = math.radians(heading_deg)
        nose = np.array([-39.5, across_m])
        out = m.step(0.0, nose - 2.65 * np.array([math.cos(psi), math.sin(psi)]), psi, 1.25, dock,
                     nose_offset_m=2.65, water_speed_m_s=1.25)
        return any("docking abort" in e for e in out.events)

    m = _mission()
    mc = m.s.mission
    assert mc.terminal_heading_ref_rate_max_rad_s == pytest.approx(math.radians(2.5))
    assert (39.5 - mc.abort_align_m) * math.tan(mc.terminal_max_intercept_rad) == pytest.approx(34.5)

    def room(across_m: float, heading_deg: float) -> float:
        return m._intercept_room_m(across_m, math.radians(heading_deg), dock, 1.25)

    assert room(23.5, 22.0) == pytest.approx(48.1, abs=0.1) and room(22.2, 9.0) == pytest.approx(38.9, abs=0.1)
    assert room(23.5, -22.0) == pytest.approx(26.7, abs=0.1) and room(-1.9, -8.0) == pytest.approx(14.9, abs=0.1)
    assert room(23.5, -60.0) == pytest.approx(23.5)  # steeper than the intercept: the line alone
    assert aborted(23.5, 22.0) and aborted(-23.5, -22.0) and aborted(22.2, 9.0)  # away, either side
    assert not aborted(23.5, -22.0) and not aborted(-23.5, 22.0)  # towards the axis
    assert not aborted(15.0, 0.0) and not aborted(-1.9, -8.0)  # along it, nearer; near the axis, slightly away


def test_a_docking_path_through_a_charted_obstacle_is_not_flown():
    """The vector field knows the nodes, not the chart: a field path passing a charted obstacle closer than the
    homing safety radius is refused like one that does not reach the dock (sweep seed 13 variation 37 looped
    into obstacle 3 to turn round)."""
    from autopilot.__main__ import mission_settings
    from autopilot.homing_docking import DockEstimate, Mission
    from configs.autopilot import load_autopilot
    from configs.docking import load_docking
    from configs.homing import load_homing
    from configs.los import load_los
    from geometry.planar import Circle as CircleObstacle

    objs = {"autopilot": load_autopilot(), "homing": load_homing(), "docking": load_docking(), "los": load_los()}
    nodes = np.array([[-150.0, -259.8], [-150.0, 259.8], [0.0, 0.0]])
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, nodes, 2, 0.0)
    start = np.array([-120.0, 0.0])
    free = Mission(mission_settings(objs), ())
    ev: list[str] = []
    assert free._plan_docking(0.0, start, 0.0, 1.0, dock, ev) and free.path is not None
    path = free.path
    mid = path[len(path) // 2]
    blocked = Mission(mission_settings(objs), (CircleObstacle((float(mid[0]), float(mid[1]) + 12.0), 5.0),))
    ev = []
    assert not blocked._plan_docking(0.0, start, 0.0, 1.0, dock, ev) and blocked.path is None
    assert any("from a charted obstacle" in e for e in ev)
    clear = Mission(mission_settings(objs), (CircleObstacle((float(mid[0]), float(mid[1]) + 40.0), 5.0),))
    assert clear._plan_docking(0.0, start, 0.0, 1.0, dock, [])  # 35 m off: flown


def _919_0_at_194_s():
    """Sweep seed 919 nominal #0 at 194.5 s, where homing ended: the dock estimate (the docking node at the
    origin, its axis at 76.9 deg) and the vehicle 72.8 m out, 73.7 m off the axis, heading 13.7 deg off it."""
    from autopilot.homing_docking import DockEstimate

    h = math.radians(76.9)
    nodes = np.array([[130.5, -270.1], [-299.2, 22.1], [0.0, 0.0]])
    ax, cr = np.array([math.cos(h), math.sin(h)]), np.array([-math.sin(h), math.cos(h)])
    return DockEstimate((0.0, 0.0, 10.0), h, nodes, 2, 0.0), -72.8 * ax + 73.7 * cr, h + math.radians(13.7), ax, cr


def test_where_the_field_path_does_not_reach_the_dock_an_aligning_path_brings_the_vehicle_onto_the_axis():
    """Sweep seed 919 nominal #0: the field's path from where homing ended circles the dock (never nearer than
    15 m in path_max_time_s), and so did the re-homes' (three approaches, a time limit). The docking path is
    then the shortest Dubins path at turn_radius_m onto the axis align_distance_m out, heading along it, and
    the axis on to the docking node, clear of the platform; a later plan the field reaches is the field's."""
    from guidance.vector_field import generate_docking_path

    m = _mission()
    s = m.s
    dock, start, psi, ax, cr = _919_0_at_194_s()
    field = generate_docking_path(tuple(start), psi, dock.nodes_ne, s.schedule, 2, dock.heading_rad, 1.24,
                                  s.path_step_s, s.turn_radius_m, s.path_max_time_s, s.arrive_radius_m,
                                  capture_radius_m=s.capture_radius_m)
    assert not field.reached and float(np.hypot(*field.points.T).min()) > 15.0
    ev: list[str] = []
    assert m._plan_docking(0.0, start, psi, 1.24, dock, ev) and m._aligning and m._docking_path
    assert any("the field path does not reach" in e for e in ev) and any("aligning path" in e for e in ev)
    p = m.path
    assert np.allclose(p[0], start) and np.allclose(p[-1], (0.0, 0.0))
    along, across = p @ ax, p @ cr
    on = np.zeros(len(p), dtype=bool)  # the waypoints on the axis at the path's end
    for k in range(len(p) - 1, -1, -1):
        if abs(across[k]) > 1e-6:
            break
        on[k] = True
    first = int(np.argmax(on))
    assert -s.align_distance_m - 1e-6 <= along[first] <= -s.align_distance_m + s.waypoint_spacing_m
    assert np.all(np.diff(along[on]) > 0.0)  # along the axis, towards the dock
    # no sharper turn than turn_radius_m: two chords l1, l2 of it turn by at most asin(l1 / 2R) + asin(l2 / 2R)
    legs = np.diff(p, axis=0)
    length = np.hypot(*legs.T)
    turn = np.abs(np.angle(np.exp(1j * np.diff(np.arctan2(legs[:, 1], legs[:, 0])))))
    half = np.arcsin(length / (2.0 * s.turn_radius_m))
    assert np.all(turn <= half[:-1] + half[1:] + 1e-6) and turn.max() > 0.25  # turning, at the radius
    assert float(np.hypot(*p[~on].T).min()) >= s.safety_radius_m  # clear of the platform until on the axis
    # the vehicle on the axis 100 m out heading in: the field reaches the dock, and its path is flown again
    ev = []
    assert m._plan_docking(10.0, -100.0 * ax, dock.heading_rad, 1.0, dock, ev) and not m._aligning
    assert ev == ["docking: the field path reaches the dock from here"]


def test_an_aligning_path_through_a_charted_obstacle_is_not_flown_either():
    """The aligning path keeps the safety radius from the chart like the field's: with an obstacle on the axis
    40 m out neither is flown, and the plan in progress (none here) is kept."""
    from geometry.planar import Circle as CircleObstacle

    dock, start, psi, ax, _ = _919_0_at_194_s()
    ob = -40.0 * ax
    m = _mission([CircleObstacle((float(ob[0]), float(ob[1])), 3.0)])
    ev: list[str] = []
    assert not m._plan_docking(0.0, start, psi, 1.24, dock, ev) and m.path is None and not m._aligning
    assert any("no aligning path clear of the chart" in e for e in ev)
    assert _mission()._plan_docking(0.0, start, psi, 1.24, dock, [])  # without the obstacle: an aligning path


def test_where_homing_ends_with_neither_path_clear_the_vehicle_homes_again():
    """Homing's path ends away from the approach point (it moved with the dock) where neither the field's path
    nor an aligning path is clear of the chart: the approach is given up and the vehicle homes again to where
    the approach point is now (an approach counted), rather than entering along the axis from far off it."""
    from autopilot.homing_docking import Phase
    from geometry.planar import Circle as CircleObstacle

    dock, start, psi, ax, _ = _919_0_at_194_s()
    ob = -40.0 * ax
    m = _mission([CircleObstacle((float(ob[0]), float(ob[1])), 3.0)])
    heading = np.array([math.cos(psi), math.sin(psi)])
    m.phase, m.path = Phase.HOMING, np.array([start - 30.0 * heading, start])
    m.homing_goal = m.approach_point(dock)
    assert float(np.hypot(*(start - m.homing_goal))) > m.s.mission.approach_radius_m  # not at the approach point
    out = m.step(0.0, start, psi, 1.24, dock)
    assert any("no aligning path clear of the chart" in e for e in out.events)
    assert any("no docking path from here -> homing again" in e for e in out.events)
    assert out.phase is Phase.HOMING and m.approach == 2 and not m._docking_path and m.path is not None


def test_waiting_for_the_dock_slows_down_and_turns_away_from_a_charted_obstacle():
    """No dock report yet (the first ones lost): docking speed, the heading held while the course ahead keeps the
    safety radius from the chart, else a turn away to the clearer side, kept until the course is clear."""
    from autopilot.homing_docking import Phase
    from geometry.planar import Circle

    ob = Circle((30.0, 6.0), 5.0)  # 30 m ahead of a vehicle heading north, a little to starboard
    m = _mission([ob])
    mc = m.s.mission
    assert mc.wait_lookahead_m >= 30.0  # the shipped look-ahead sees it
    out = m.step(0.0, np.array([0.0, 0.0]), 0.0, 1.5, None)
    assert out.phase is Phase.WAIT_DOCK and out.rpm == mc.docking_rpm < mc.cruise_rpm
    assert math.isclose(out.psi_d_rad, -0.5 * math.pi)  # turns to port, away from the obstacle
    # half-way round the same side is kept (the course 30 deg to port still grazes the safety radius) ...
    out = m.step(1.0, np.array([1.0, 0.0]), math.radians(-10.0), 1.5, None)
    assert math.isclose(out.psi_d_rad, math.radians(-100.0))
    # ... and once the course ahead is clear, it is held
    out = m.step(2.0, np.array([2.0, -1.0]), math.radians(-60.0), 1.5, None)
    assert math.isclose(out.psi_d_rad, math.radians(-60.0))
    # nothing near: the heading is held
    m2 = _mission([Circle((0.0, 80.0), 5.0)])
    assert m2.step(0.0, np.array([0.0, 0.0]), 0.0, 1.5, None).psi_d_rad == 0.0


def test_the_last_approach_without_a_clear_docking_path_holds_instead_of_arriving():
    """On the last approach with the docking path refused (it passes a charted obstacle), the path in hand is
    homing's: its end is not the dock. The mission holds clear of the chart at docking speed (never ARRIVED),
    plans again every replan period, and flies the docking path once one is clear."""
    from autopilot.homing_docking import DockEstimate, Phase
    from geometry.planar import Circle as CircleObstacle

    nodes = np.array([[-150.0, -259.8], [-150.0, 259.8], [0.0, 0.0]])
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, nodes, 2, 0.0)
    free = _mission()
    start = np.array([-100.0, 0.0])
    assert free._plan_docking(0.0, start, 0.0, 1.0, dock, [])
    mid = free.path[len(free.path) // 2]
    m = _mission([CircleObstacle((float(mid[0]), float(mid[1]) + 12.0), 5.0)])
    mc = m.s.mission
    m.approach = mc.max_approaches
    m.phase, m.path = Phase.HOMING, np.array([[-150.0, 0.0], [-100.0, 0.0]])
    m.homing_goal = m.approach_point(dock)
    out = m.step(0.0, start, 0.0, 1.0, dock)
    assert out.phase is Phase.DOCKING and out.rpm == mc.docking_rpm
    assert any("no aligning path clear of the chart" in e for e in out.events)  # on the axis: blocked as well
    assert any("holding clear" in e for e in out.events) and not m._docking_path
    for k in range(1, 30):  # the homing path's end is long passed: no arrival
        out = m.step(0.5 * k, start + np.array([0.5 * k, 0.0]), 0.0, 1.0, dock)
        assert out.phase is Phase.DOCKING and not any("end of the path" in e for e in out.events)
    plans = m.plans
    m.obstacles = ()  # the obstacle is no longer in the way (say the dock has moved): the next plan is flown
    t = 15.0 + mc.replan_period_s
    out = m.step(t, start + np.array([15.0, 0.0]), 0.0, 1.0, dock)
    assert m.plans == plans + 1 and m._docking_path and out.phase is Phase.DOCKING and not m._holding


@pytest.mark.slow
@pytest.mark.e2e
@pytest.mark.parametrize("seed, index", [(2, 18), (23, 9), (29, 10)])
def test_where_homing_ends_without_a_field_path_the_aligning_path_docks_on_the_first_approach(seed, index):
    """Sweep runs (tuning seeds) where homing ended where the vector field had no docking path: seed 2 #18 45 m
    off the axis (the approach point moved with the dock's yaw), seed 23 #9 at the approach point heading away
    from the dock (the field's turn-round loop came 3.3 m from obstacle 3), seed 29 #10 at the approach point
    square to the axis. Before the aligning path they homed again (2 #18: docked on a later approach), held
    clear of the chart (23 #9, 29 #10: the second; before the hold 23 #9 took homing's end for arrival and
    touched obstacle 3, 29 #10 spent its approaches in 40 ms and ran into the platform's side). Now each flies
    the aligning path onto the axis and docks on its first approach."""
    from benchmarks.docking import attempts
    from benchmarks.inproc import run_scenario, sweep_scenario

    res = run_scenario(sweep_scenario(seed, index), truth=False)
    assert res["docked"], res["detail"]
    assert attempts(res) == 1
    assert any("an aligning path onto the axis" in e for _, e in res["events"])
    assert not any("end of the path reached" in e and t < 250.0 for t, e in res["events"])


def test_terminal_homing_does_not_take_over_a_vehicle_too_steep_to_turn_onto_the_axis_in_the_room_left():
    """Sweep seed 419 nominal #26: 28 m out, 16.6 m off the axis, heading 94 deg off it towards the axis, within
    the 45 deg intercept's reach; taken over, it crossed the axis still turning (at 1 m/s and the terminal
    reference's 2.5 deg/s a turn onto the axis takes R (1 - cos 94 deg) = 24.5 m) and entered at -37 deg. It
    takes over there only heading within the largest intercept, or with the room for that turn."""
    from autopilot.homing_docking import DockEstimate, Phase

    nodes = np.array([[-150.0, -259.8], [-150.0, 259.8], [0.0, 0.0]])
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, nodes, 2, 0.0)  # the axis points north: along = north
    path = np.array([[-60.0, -60.0], [-30.0, -20.0], [-10.0, -2.0], [0.0, 0.0]])

    def terminal(pos, heading_deg: float) -> bool:
        m = _mission()
        m.phase, m.path, m._docking_path = Phase.DOCKING, path, True
        m.last_plan_t, m.plan_dock_time = 0.0, dock.time_s  # no replan at this step
        return m.step(0.0, np.array(pos), math.radians(heading_deg), 1.0, dock, water_speed_m_s=1.0).terminal

    mc = _mission().s.mission
    radius = 1.0 / mc.terminal_heading_ref_rate_max_rad_s
    assert radius * (1.0 - math.cos(math.radians(94.0))) == pytest.approx(24.5, abs=0.1)
    assert not terminal((-28.0, -16.6), 94.0)  # 16.6 m of room for 24.5 m of turn
    assert terminal((-28.0, -16.6), 40.0)  # within the largest intercept: as before
    assert terminal((-28.0, 16.6), -94.0) is False and terminal((-28.0, 16.6), -40.0)  # the mirror image
    assert terminal((-35.0, -26.0), 94.0)  # room for the turn (and within the intercept's reach)
    assert terminal((-45.0, -26.0), -60.0)  # heading away from the axis: the reach test alone, as before
    # inside the funnel's window the abort's room test (the turn back onto the intercept) gives that one up
    assert not terminal((-35.0, -26.0), -60.0)


def test_a_docking_path_s_curve_is_fed_forward_and_flown_at_homing_s_turn_rate_outside_the_slow_down_distance():
    """The vector field's loop (a polyline of 10.4 m legs on its 35 m turning radius): Mission.step in DOCKING gives
    the heading rate that following it takes at the speed over ground (U / R) for the heading reference's feed
    forward, and, at cruise speed outside slow_down_distance_m, homing's turn-rate limit (at control.toml's
    3 deg/s the loop's 2.9 deg/s over ground at 1.8 m/s left no margin: sweep seed 613 nominal #26 ran 8.7 m
    outside it into an obstacle). A straight leg gives no rate; inside the slow-down distance the limit is
    control.toml's (None)."""
    from autopilot.homing_docking import DockEstimate, Phase

    radius, leg = 35.0, 10.4
    step = 2.0 * math.asin(0.5 * leg / radius)
    angles = np.arange(12) * step
    loop = np.column_stack((-200.0 + radius * np.sin(angles), 100.0 - radius * np.cos(angles)))  # to starboard
    nodes = np.array([[-150.0, -259.8], [-150.0, 259.8], [0.0, 0.0]])
    dock = DockEstimate((0.0, 0.0, 10.0), 0.0, nodes, 2, 0.0)
    m = _mission()
    mc = m.s.mission
    m.phase, m.path, m._docking_path = Phase.DOCKING, loop, True
    m.last_plan_t, m.plan_dock_time = 0.0, dock.time_s  # no replan in these steps
    pos = 0.5 * (loop[2] + loop[3])
    assert math.hypot(*pos) > mc.slow_down_distance_m
    course = math.atan2(*(loop[3] - loop[2])[::-1])
    out = m.step(0.0, pos, course, 1.8, dock)
    assert not out.terminal and out.phase is Phase.DOCKING
    assert out.psi_d_rate_rad_s == pytest.approx(1.8 * step / leg, rel=1e-6)
    assert out.psi_d_rate_rad_s == pytest.approx(1.8 / radius, rel=0.01)  # 2.9 deg/s
    assert out.heading_rate_max_rad_s == pytest.approx(mc.homing_heading_ref_rate_max_rad_s)
    # a straight leg: no rate
    m.path, m.los_state = np.array([[-200.0, 100.0], [-150.0, 100.0], [-100.0, 100.0]]), type(m.los_state)()
    straight = m.step(1.0, np.array([-180.0, 100.0]), 0.0, 1.8, dock)
    assert straight.psi_d_rate_rad_s == 0.0
    # inside the slow-down distance (40 m off the axis 20 m out, beyond the intercept's reach: no terminal
    # homing): control.toml's limit, the curve's rate still fed forward at the docking speed
    near = loop - loop[2] + np.array([-20.0, 40.0])
    m.path, m.los_state = near, type(m.los_state)()
    out_near = m.step(2.0, near[2] + 0.5 * (near[3] - near[2]), course, 1.0, dock)
    assert math.hypot(-20.0, 40.0) < mc.slow_down_distance_m and not out_near.terminal
    assert out_near.heading_rate_max_rad_s is None
    assert out_near.psi_d_rate_rad_s == pytest.approx(1.0 / radius, rel=0.01)
