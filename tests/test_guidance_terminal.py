"""Terminal homing's law onto a yawing dock's axis (guidance.terminal.terminal_course)."""
from __future__ import annotations

import math

import pytest

from geometry.angles import wrap_pi
from guidance.terminal import SetpointShaper, TerminalLaw, shape_setpoint, terminal_course

LAW = TerminalLaw(lookahead_min_m=9.5, lookahead_max_m=20.0, lookahead_gain=0.5, pursuit_margin_m=2.5,
                  max_intercept_rad=math.radians(45.0), predict_max_s=5.0, max_crab_rad=math.radians(5.0))
U = 1.25  # m/s through the water
OMEGA = math.radians(0.8)  # the dock turning to starboard


def _course(along_m: float, across_m: float = 0.0, omega: float = OMEGA) -> float:
    """The heading set-point for the nose (and, for the law's omega x r, the origin) at along_m, across_m of an
    axis heading north (the entrance at the origin), still water."""
    out = terminal_course(LAW, along_m, across_m, along_m, across_m, 0.0, omega, (0.0, 0.0), U)
    assert out is not None
    return out[0]


def test_the_set_point_has_no_step_where_the_prediction_horizon_is_reached():
    """The axis is predicted tau = H (1 - exp(-t_go / H)) ahead, its rotation at omega (1 - exp(-t_go / H))
    fed forward: continuous in the distance to go. With tau = min(t_go, H) the feed-forward stopped at
    t_go = H, a step of atan(omega U H / U) (4 deg here) in the set-point U H = 6.25 m out."""
    r = U * LAW.predict_max_s
    before, after = _course(-(r + 1e-3)), _course(-(r - 1e-3))
    assert abs(math.degrees(before - after)) < 0.01
    # nowhere along the last 40 m does the set-point move by more than 0.1 deg per 5 cm
    steps = [abs(_course(-0.1 * (k + 1)) - _course(-0.1 * k - 0.05)) for k in range(1, 400)]
    assert math.degrees(max(steps)) < 0.1


def _on_line(dist_m: float, heading_rad: float, omega: float = OMEGA) -> float:
    """The set-point for the nose dist_m out on the line through the entrance at heading_rad."""
    x, y = -dist_m * math.cos(heading_rad), -dist_m * math.sin(heading_rad)
    out = terminal_course(LAW, x, y, x, y, 0.0, omega, (0.0, 0.0), U)
    assert out is not None
    return out[0]


def test_near_the_entrance_the_nose_flies_the_axis_it_arrives_on_and_far_out_keeps_up_with_the_turning_one():
    h_s = LAW.predict_max_s
    # 1 m out (t_go 0.8 s): the line is the axis predicted over the time to go (tau within 10 % of it); a nose
    # on it is held on it, the feed-forward of the line's rotation (15 % of omega r) a tenth of a degree
    t_go = 1.0 / U
    tau = h_s * (1.0 - math.exp(-t_go / h_s))
    assert abs(tau - t_go) < 0.1 * t_go
    assert abs(math.degrees(_on_line(1.0, OMEGA * tau) - OMEGA * tau)) < 0.1
    # 60 m out: the axis H ahead, turning with the dock; a nose on it crabs to keep up with it: a line turning
    # to starboard about the entrance sweeps to port in front of it, at omega r = 0.84 m/s here (the largest
    # crab)
    lead = OMEGA * h_s * (1.0 - math.exp(-60.0 / U / h_s))
    assert math.isclose(lead, OMEGA * h_s, rel_tol=1e-4)
    assert math.isclose(_on_line(60.0, lead), lead - LAW.max_crab_rad, rel_tol=1e-3)
    # a dock that does not turn: straight along the axis whatever the distance
    assert _on_line(60.0, 0.0, omega=0.0) == 0.0 and _on_line(1.0, 0.0, omega=0.0) == 0.0


def _shaped(samples: list[float], dt: float = 0.02, tau: float = 0.7, rate_tau: float = 2.0) -> list[float]:
    st, out = None, []
    for k, psi in enumerate(samples):
        y, st = shape_setpoint(st, k * dt, psi, tau, rate_tau)
        out.append(y)
    return out


def test_shaping_turns_a_once_a_second_step_into_a_smooth_transition():
    """A 2 deg step of the set-point (the dock's compass and the USBL fix update once a second): the shaped
    set-point moves by at most 0.08 deg per 20 ms tick (the step itself is 25 times that), overshoots by at
    most 25 % and has settled within 0.02 deg 12 s later."""
    step = math.radians(2.0)
    out = _shaped([0.0] * 50 + [step] * 1000)
    moves = [abs(b - a) for a, b in zip(out, out[1:])]
    assert math.degrees(max(moves)) < 0.08
    assert max(out) < 1.25 * step
    assert abs(out[-1] - step) < math.radians(0.02)
    assert out[49] == 0.0


def test_shaping_follows_a_steady_turn_without_lag():
    """A set-point turning at 1 deg/s (a pure pursuit's rising intercept): after 15 s the shaped one is on it
    within 0.01 deg (a first-order low-pass alone lags it by rate * tau = 0.7 deg), across +-pi too."""
    rate = math.radians(1.0)
    for start in (0.0, math.pi - math.radians(10.0)):
        raw = [wrap_pi(start + rate * 0.02 * k) for k in range(1000)]
        out = _shaped(raw)
        assert abs(wrap_pi(out[-1] - raw[-1])) < math.radians(0.01)
        lp = _shaped(raw, rate_tau=1e9)  # the rate never builds: the low-pass's lag stays
        assert math.degrees(abs(wrap_pi(raw[-1] - lp[-1]))) == pytest.approx(0.7, rel=0.05)


def test_shaping_off_and_at_the_first_sample():
    """tau 0: the set-point unchanged; the first sample (terminal homing taking over) passes as it is."""
    raw = [math.radians(x) for x in (3.0, -1.0, 7.0, 2.0)]
    assert _shaped(raw, tau=0.0) == raw
    y, st = shape_setpoint(None, 5.0, 1.0, 0.7, 2.0)
    assert y == 1.0 and st == SetpointShaper(1.0, 0.0, 5.0)
    assert shape_setpoint(st, 5.0, 2.0, 0.7, 2.0) == (1.0, st)  # no time elapsed: held
