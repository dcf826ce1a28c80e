"""Terminal homing onto a yawing dock's axis: the line-of-sight law.

`terminal_course` is the law that autopilot.homing_docking.Mission.terminal_heading flies (its docstring has
the reasoning): the nose steered onto the axis as predicted for its arrival, chi = axis - atan(e / Delta), and
the heading chi - asin(w_perp / U) that crabs against the flow relative to the dock frame.

`shape_setpoint` smooths the set-point's steps at the rate its inputs are updated (the dock's compass and the
USBL fix, 1 Hz) without a lag on its steady turning.

Pure: state in, numbers out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from geometry.angles import wrap_pi

__all__ = ["SetpointShaper", "TerminalLaw", "shape_setpoint", "terminal_course"]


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


@dataclass(frozen=True)
class SetpointShaper:
    """State of shape_setpoint: the low-passed heading set-point, its slow rate, and the time of the sample."""

    psi_lp_rad: float
    rate_rad_s: float
    t_s: float


def shape_setpoint(state: SetpointShaper | None, t_s: float, psi_rad: float, tau_s: float,
                   rate_tau_s: float) -> tuple[float, SetpointShaper]:
    """(shaped heading set-point, next state) for terminal_course's set-point psi_rad at t_s.

    psi_lp = psi low-passed with tau_s (first order, the shortest way round), its rate low-passed again with
    rate_tau_s, and the output psi_lp + tau_s * rate: H(s) = (1 + (tau + tau_r) s) / ((1 + tau s)(1 + tau_r s)),
    unity at rest and on a steady turn (no lag on a ramp: the compensation takes back the low-pass's rate * tau),
    rolling off as (tau + tau_r) / (tau tau_r s) above ~(tau + tau_r) / (tau tau_r) rad/s (1.9 rad/s with 0.7 and
    2 s). The set-point steps by 0.3-3.5 deg once a second (the dock's compass heading and its yaw rate, which
    the axis is predicted on, and the USBL fix's correction of the relative position, all at 1 Hz), and
    terminal homing's heading reference (omega 0.6 rad/s, four times the cruise one: its jerk answers a step
    with 32 omega^3, 64 times as much) turned each step into a yaw acceleration that the feed-forward of the
    SDRE-HOSMC law (u_ff = B^+ (x_d_dot - A x_d), eq. 19) asked of the rudder: full rudder one way and back
    within a second, 12-18 deg/s of the rudder's total variation in terminal homing against 2 elsewhere.
    tau_s 0: the set-point unchanged. None state (the first terminal sample): starts at psi_rad, at rest."""
    if state is None or tau_s <= 0.0:
        return psi_rad, SetpointShaper(psi_rad, 0.0, t_s)
    dt = t_s - state.t_s
    if dt <= 0.0:
        return wrap_pi(state.psi_lp_rad + tau_s * state.rate_rad_s), state
    step = (1.0 - math.exp(-dt / tau_s)) * wrap_pi(psi_rad - state.psi_lp_rad)
    rate = state.rate_rad_s
    if rate_tau_s > 0.0:
        rate += (1.0 - math.exp(-dt / rate_tau_s)) * (step / dt - rate)
    else:
        rate = step / dt
    lp = wrap_pi(state.psi_lp_rad + step)
    return wrap_pi(lp + tau_s * rate), SetpointShaper(lp, rate, t_s)
