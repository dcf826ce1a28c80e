"""Terminal homing's law onto a yawing dock's axis (guidance.terminal.terminal_course)."""
from __future__ import annotations

import math

from guidance.terminal import TerminalLaw, terminal_course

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
