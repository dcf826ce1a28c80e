"""Line-of-Sight path following (paper section V.D, eq. 24) with integral LoS for current drift.

Path: waypoints p_0 ... p_m in the horizontal plane (x north, y east). On the active leg p_i -> p_i+1 with
path angle alpha_i, a vehicle at p has along-track distance s and cross-track error e (positive to starboard
of the leg):

    s = (p - p_i) . t_i,     e = -(x - x_i) sin(alpha_i) + (y - y_i) cos(alpha_i)

The LoS point lies a lookahead distance Delta ahead of the projection on the leg,
p_los = p_i + (s + Delta) t_i, and eq. (24) psi_LoS = atan2(y_los - y, x_los - x) is, in closed form,
psi_LoS = alpha_i - atan(e / Delta).

Integral LoS (Borhaug, Pavlov and Pettersen 2008) removes the steady cross-track error a current causes:

    psi_d = alpha_i - atan((e + kappa y_int) / Delta),   y_int_dot = Delta e / (Delta^2 + (e + kappa y_int)^2)

(kappa = 0 gives plain LoS). y_int is bounded (anti-windup). It is a cross-track quantity of the active leg, so
at a leg switch it is carried over projected onto the new leg's normal (times cos of the course change): the
current does not change when the leg does, but its cross-track share does. Waypoint switching: circle of
acceptance (|p - p_i+1| <= R) or along-track (s >= L_i - R, or from the wheel-over point of a turn at a given
radius where that lies farther out: wheel_over_m); in both modes a leg whose end has been passed
(s >= L_i) is left. The last waypoint is reached only when its perpendicular plane is crossed (s >= L): the end
of a docking path is the dock's entrance, to be met, not cut short. Pure: state in, state out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from geometry.angles import wrap_pi


@dataclass(frozen=True)
class LosParams:
    lookahead_m: float
    acceptance_radius_m: float
    switching: str = "along_track"  # "circle" or "along_track"
    integral_gain: float = 0.0  # kappa of integral LoS; 0 = plain LoS
    integral_limit_m: float = 20.0  # |kappa y_int| bound

    def __post_init__(self) -> None:
        if not self.lookahead_m > 0 or not self.acceptance_radius_m > 0:
            raise ValueError("lookahead and acceptance radius must be positive")
        if self.switching not in ("circle", "along_track"):
            raise ValueError(f"switching must be 'circle' or 'along_track', not {self.switching!r}")
        if self.integral_gain < 0 or self.integral_limit_m < 0:
            raise ValueError("integral gain and limit must be >= 0")


class LosState(NamedTuple):
    leg: int = 0  # active leg: from waypoint leg to leg + 1
    y_int: float = 0.0  # integral-LoS state (m)
    t_s: float | None = None
    done: bool = False  # the last waypoint has been reached


class LosOutput(NamedTuple):
    psi_d_rad: float  # desired heading
    xte_m: float  # cross-track error, positive to starboard of the leg
    along_track_m: float  # along the active leg from its start
    leg: int
    dist_to_wp_m: float  # to the end of the active leg
    done: bool
    path_angle_rad: float = math.nan  # alpha of the active leg


def leg_geometry(path: np.ndarray, leg: int, pos: np.ndarray) -> tuple[float, float, float, float]:
    """(alpha, s, e, leg_length) of pos relative to leg `leg` of the path."""
    (x0, y0), (x1, y1) = np.asarray(path, dtype=float)[leg:leg + 2].tolist()
    return _leg_geometry(x0, y0, x1, y1, float(pos[0]), float(pos[1]))


def _leg_geometry(x0: float, y0: float, x1: float, y1: float, x: float,
                  y: float) -> tuple[float, float, float, float]:
    dx, dy = x1 - x0, y1 - y0
    length = math.hypot(dx, dy)
    alpha = math.atan2(dy, dx)
    ca, sa = (dx / length, dy / length) if length > 0 else (1.0, 0.0)
    px, py = x - x0, y - y0
    return alpha, px * ca + py * sa, -px * sa + py * ca, length


def corner(path: np.ndarray, leg: int) -> tuple[float, float, float] | None:
    """The waypoint at the end of leg `leg`: (the turn onto the next leg, wrapped to (-pi, pi], this leg's length,
    the next leg's length), or None for the last leg."""
    if leg + 2 >= len(path):
        return None
    (x0, y0), (x1, y1), (x2, y2) = np.asarray(path, dtype=float)[leg:leg + 3].tolist()
    turn = wrap_pi(math.atan2(y2 - y1, x2 - x1) - math.atan2(y1 - y0, x1 - x0))
    return turn, math.hypot(x1 - x0, y1 - y0), math.hypot(x2 - x1, y2 - y1)


def wheel_over_m(path: np.ndarray, leg: int, turn_radius_m: float) -> float:
    """How far before the end of leg `leg` a turn onto the next one at turn_radius_m starts so as to fly the arc
    tangent to both legs (the wheel-over point of marine track keeping): R tan(|turn| / 2), at most half of
    either leg (0 for the last leg)."""
    c = corner(path, leg)
    if c is None:
        return 0.0
    turn, length, next_length = c
    return min(turn_radius_m * math.tan(0.5 * abs(turn)), 0.5 * length, 0.5 * next_length)


def los_step(params: LosParams, path: np.ndarray, state: LosState, t_s: float,
             pos_xy: np.ndarray, turn_radius_m: float | None = None) -> tuple[LosOutput, LosState]:
    """One guidance step: leg switching, cross-track error and the (integral) LoS heading of eq. (24).

    turn_radius_m (along-track switching only): the next leg is taken at the wheel-over point of a turn at
    that radius when it lies farther before the waypoint than the acceptance radius (wheel_over_m), so that a
    sharp corner is turned inside it rather than overshot: switched at the corner, a vehicle turning at 3.3
    deg/s at 1.5 m/s (26 m) ran 23 m on past a 63 deg corner and 11 m outside the next leg, into the obstacle
    it passed 10 m from (sweep seed 1061 plant #31, homing)."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) < 2:
        raise ValueError("a path needs at least two (x, y) waypoints")
    last = len(path) - 2
    leg, done = min(state.leg, last), state.done
    y_int = state.y_int
    alpha_prev = None  # the first leg's angle, for carrying the integral over a leg switch
    R = params.acceptance_radius_m
    x, y = float(pos_xy[0]), float(pos_xy[1])
    while True:
        (x0, y0), (x1, y1) = path[leg:leg + 2].tolist()
        alpha, s, e, length = _leg_geometry(x0, y0, x1, y1, x, y)
        if alpha_prev is None:
            alpha_prev = alpha
        dist = math.hypot(x1 - x, y1 - y)
        if leg == last:
            done = done or s >= length
            break
        if params.switching == "circle":
            reached = dist <= R
        else:
            ahead = R if turn_radius_m is None else max(R, wheel_over_m(path, leg, turn_radius_m))
            reached = s >= length - ahead
        if not (reached or s >= length):
            break
        leg += 1
    if leg != state.leg and y_int != 0.0:
        y_int *= math.cos(alpha - alpha_prev)
    dt = 0.0 if state.t_s is None else max(0.0, t_s - state.t_s)
    delta = params.lookahead_m
    k = params.integral_gain
    lateral = e + k * y_int
    if k > 0.0 and not done:
        y_int += dt * delta * e / (delta * delta + lateral * lateral)
        lim = params.integral_limit_m / k
        y_int = max(-lim, min(lim, y_int))
    psi_d = alpha - math.atan(lateral / delta)
    psi_d = wrap_pi(psi_d)
    return LosOutput(psi_d, e, s, leg, dist, done, alpha), LosState(leg, y_int, t_s, done)


def los_repeat(params: LosParams, out: LosOutput, state: LosState) -> tuple[LosOutput, LosState]:
    """What los_step returns when called again with the output and state it has just returned, at the same
    time and position, without recomputing the geometry: no leg switch, dt = 0 (the integral does not move),
    the heading from the updated integral state; the same operations as los_step, so the same bits."""
    e, y_int, done = out.xte_m, state.y_int, state.done
    delta = params.lookahead_m
    k = params.integral_gain
    lateral = e + k * y_int
    if k > 0.0 and not done:
        y_int += 0.0 * delta * e / (delta * delta + lateral * lateral)
        lim = params.integral_limit_m / k
        y_int = max(-lim, min(lim, y_int))
    psi_d = out.path_angle_rad - math.atan(lateral / delta)
    psi_d = wrap_pi(psi_d)
    return (LosOutput(psi_d, e, out.along_track_m, out.leg, out.dist_to_wp_m, done, out.path_angle_rad),
            LosState(out.leg, y_int, state.t_s, done))


def orbit_lookahead(lookahead_m: float, radius_m: float) -> float:
    """The lookahead that orbit_heading flies a circle with: the legs' lookahead, at most a quarter of the
    radius. The heading loop lags the circle's steadily turning reference, and LoS holds the radial error that
    makes up the lag at lookahead x tan(lag) (+9.5 m on a 40 m circle at 1 m/s with the legs' 20 m; +4 m with
    10 m)."""
    return min(lookahead_m, 0.25 * radius_m)


def orbit_heading(pos_ne: np.ndarray, center_ne: np.ndarray, radius_m: float, lookahead_m: float,
                  clockwise: bool = True) -> float:
    """Heading (rad) that circles `center_ne` at `radius_m`, clockwise seen from above (or anticlockwise):
    the circle's tangent (the bearing from the centre plus or minus 90 deg), turned in by the Line-of-Sight
    angle atan(e / lookahead) of the radial error e = d - radius (eq. 24's law on a circle instead of a line)."""
    d = np.asarray(pos_ne, dtype=float) - np.asarray(center_ne, dtype=float)
    dist = float(np.hypot(d[0], d[1]))
    radial = math.atan2(d[1], d[0]) if dist > 1e-9 else 0.0
    turn_in = math.atan2(dist - radius_m, lookahead_m)
    psi = radial + 0.5 * math.pi + turn_in if clockwise else radial - 0.5 * math.pi - turn_in
    return wrap_pi(psi)
