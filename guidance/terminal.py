"""Terminal homing onto a yawing dock's axis: the line-of-sight law.

`terminal_course` is the law that autopilot.homing_docking.Mission.terminal_heading flies (its docstring has
the reasoning): the nose steered onto the axis as predicted for its arrival, chi = axis - atan(e / Delta), and
the heading chi - asin(w_perp / U) that crabs against the flow relative to the dock frame.

Pure: state in, numbers out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from geometry.angles import wrap_pi

__all__ = ["TerminalLaw", "terminal_course"]


@dataclass(frozen=True)
class TerminalLaw:
    """configs/autopilot.toml [mission] terminal_* (MissionConfig's)."""

    lookahead_min_m: float
    lookahead_max_m: float
    lookahead_gain: float
    pursuit_margin_m: float
    max_intercept_rad: float
    predict_max_s: float
    max_crab_rad: float


def terminal_course(law: TerminalLaw, nx: float, ny: float, rx: float, ry: float, heading_rad: float,
                    rate_rad_s: float, flow_ne: tuple[float, float] | None,
                    water_speed_m_s: float | None) -> tuple[float, float] | None:
    """(heading set-point, cross-track error of the nose) for the nose at (nx, ny) and the navigation origin at
    (rx, ry), NE relative to the dock's origin, on an axis at heading_rad turning at rate_rad_s; flow_ne the
    water relative to the dock's origin (None: no crab). None once the nose is past the entrance plane."""
    ax, ay = math.cos(heading_rad), math.sin(heading_rad)
    along = nx * ax + ny * ay
    if along >= 0.0:
        return None
    # the axis where it will be when the nose arrives (the dock yaws at up to a degree per second): its heading
    # predicted tau = H (1 - exp(-t_go / H)) ahead, H = predict_max_s. Near the entrance tau ~ t_go, the line the
    # nose arrives on, which stands still; far out tau ~ H, a line H ahead of the axis that turns with the dock
    # (at omega (1 - exp(-t_go / H)), the rate fed forward below). tau = min(t_go, H) before: the line stopped
    # turning at t_go = H, and the vehicle, crabbing at omega r to keep up with it, had to stop moving sideways
    # at once; it overshot the line by 0.1-0.2 m U H metres out (sweep seed 2 #10; 1 #10)
    u = water_speed_m_s if water_speed_m_s is not None and water_speed_m_s > 0.1 else 1.0
    t_go = -along / u
    om = rate_rad_s
    h_s = law.predict_max_s
    if h_s > 0.0:
        e = math.exp(-t_go / h_s)
        heading = heading_rad + om * h_s * (1.0 - e)
        om_line = om * (1.0 - e)
    else:
        heading, om_line = heading_rad, om
    ax, ay = math.cos(heading), math.sin(heading)
    along, xte = nx * ax + ny * ay, -nx * ay + ny * ax
    delta = max(law.lookahead_min_m, min(law.lookahead_max_m, -law.lookahead_gain * along))
    # at the end, aim at a point at most pursuit_margin_m beyond the entrance (pure pursuit of it): a lookahead
    # point short of the entrance lies off the true axis by (distance to go - lookahead) times the axis
    # heading's error (~1 deg rms from the dock's reports), which the entrance window cannot take
    delta = min(delta, -along + law.pursuit_margin_m)
    lim = law.max_intercept_rad
    chi = heading - max(-lim, min(lim, math.atan(xte / delta)))
    psi_d = chi
    if flow_ne is not None and water_speed_m_s is not None and water_speed_m_s > 0.1:
        wn, we = flow_ne
        wn, we = wn + om_line * ry, we - om_line * rx
        w_perp = -wn * math.sin(chi) + we * math.cos(chi)
        lim_crab = math.sin(law.max_crab_rad)  # the dock takes the vehicle within a heading tolerance
        psi_d = chi - math.asin(max(-lim_crab, min(lim_crab, w_perp / water_speed_m_s)))
    return wrap_pi(psi_d), xte
