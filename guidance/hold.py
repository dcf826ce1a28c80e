"""Where HOLD circles: a circle through the vehicle's position and along its heading, on the side whose disc
keeps the chart farthest off, or none while neither side is clear (the vehicle then takes the least turn whose
sweep and course keep clear, keep_clear_heading, and asks again); a circle about a point (loiter_circle, GUIDED's
when the hull cannot hold its depth there); and the course SURFACE holds while it rises (keep_course). Pure:
positions in m (north, east), angles in rad.

A hull steered by its fins cannot stop and keep its depth, so it holds by circling, as PX4's fixed-wing Hold
does; the circle's tangent start asks for no turn beyond the circle's own, and taking it to the clearer side
keeps a vehicle that enters HOLD heading for an obstacle from turning into it.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from geometry.angles import wrap_pi
from geometry.planar import Obstacle, points_clearance, segment_clearance
from guidance.homing import turn_arc


class HoldCircle(NamedTuple):
    center_ne: np.ndarray
    radius_m: float
    clockwise: bool  # seen from above: the centre to starboard


def disc_clearance(center_ne: np.ndarray, radius_m: float, obstacles: Sequence[Obstacle]) -> float:
    """How far the nearest obstacle is outside the disc of radius_m about center_ne (m; negative when it
    reaches into the disc; +inf with no obstacles)."""
    return min((ob.distance(center_ne) - radius_m for ob in obstacles), default=math.inf)


def hold_circle(pos_ne: np.ndarray, psi_rad: float, radius_m: float, obstacles: Sequence[Obstacle],
                clearance_m: float) -> HoldCircle | None:
    """The circle of radius_m through pos_ne tangent to the heading psi_rad, to starboard (flown clockwise) or
    to port (anticlockwise), whichever disc is the clearer; None when neither keeps clearance_m from every
    obstacle (the whole disc, not only the ring: the vehicle cuts inside while it settles onto it)."""
    best: HoldCircle | None = None
    best_clear = -math.inf
    for side, clockwise in ((0.5 * math.pi, True), (-0.5 * math.pi, False)):
        c = np.array([pos_ne[0] + radius_m * math.cos(psi_rad + side), pos_ne[1] + radius_m * math.sin(psi_rad + side)])
        clear = disc_clearance(c, radius_m, obstacles)
        if clear > best_clear:
            best, best_clear = HoldCircle(c, radius_m, clockwise), clear
    return best if best_clear >= clearance_m else None


def loiter_circle(center_ne: np.ndarray, pos_ne: np.ndarray, psi_rad: float, radius_m: float,
                  obstacles: Sequence[Obstacle], clearance_m: float) -> HoldCircle | None:
    """The circle of radius_m about center_ne, flown the way the vehicle at pos_ne heading psi_rad already goes
    round it (clockwise when the heading is within 90 deg of the clockwise tangent there); None when its disc
    does not keep clearance_m from every obstacle. PX4's fixed-wing reposition loiters about the point so."""
    c = np.asarray(center_ne, dtype=float)
    if disc_clearance(c, radius_m, obstacles) < clearance_m:
        return None
    d = np.asarray(pos_ne, dtype=float) - c
    tangent_cw = math.atan2(d[1], d[0]) + 0.5 * math.pi  # seen from above, north then east: the bearing grows
    return HoldCircle(c, radius_m, math.cos(psi_rad - tangent_cw) >= 0.0)


def clearance_needed(pos_ne: np.ndarray, obstacles: Sequence[Obstacle], clearance_m: float) -> float:
    """The clearance a way from the vehicle must keep: `clearance_m`, or what the vehicle already has less 0.5 m
    when that is less (leaving an obstacle it passed, a way from there is no worse than where it is)."""
    return min(clearance_m, min(ob.distance(pos_ne) for ob in obstacles) - 0.5)


def keep_clear_heading(pos_ne: np.ndarray, psi_rad: float, obstacles: Sequence[Obstacle], radius_m: float,
                       lookahead_m: float, clearance_m: float, step_rad: float = math.radians(15.0)) -> float:
    """A heading that keeps clear of the chart for a hull that turns on a circle of radius_m: of the turns from
    psi_rad (0, +-step, ... +-180 deg) flown on that circle (guidance.homing.turn_arc) and then straight on for
    lookahead_m, the least one that keeps `clearance_m` (or what the vehicle already has, less 0.5 m) from
    every obstacle; when none does, the one that keeps farthest. (Mission.clear_course's quarter turn to the
    side of the clearer course ahead, which ignores the turn's own sweep, turned a vehicle 9 m from obstacle 0
    towards it: GUIDED, sweep 1361#0, point (90, 100); and asked of the course HOLD began on, it turned a
    quarter from it once and held that, into obstacle 0: GUIDED's circle, sweep 3#1, point (105, 30).)"""
    if not obstacles:
        return psi_rad
    need = clearance_needed(pos_ne, obstacles, clearance_m)
    n = int(math.floor(math.pi / step_rad + 1e-9))
    best, best_clear = psi_rad, -math.inf
    for th in [0.0] + [sd * k * step_rad for k in range(1, n + 1) for sd in (1.0, -1.0)]:
        h = wrap_pi(psi_rad + th)
        clear = _turn_clearance(pos_ne, psi_rad, th, obstacles, radius_m, lookahead_m)
        if clear >= need:
            return h
        if clear > best_clear:
            best, best_clear = h, clear
    return best


def _turn_clearance(pos_ne: np.ndarray, psi_rad: float, turn_rad: float, obstacles: Sequence[Obstacle],
                    radius_m: float, lookahead_m: float) -> float:
    """How far the chart keeps from a turn by turn_rad from the pose (pos_ne, psi_rad) on a circle of radius_m
    (guidance.homing.turn_arc) and the course after it, lookahead_m long (m)."""
    arc, h = turn_arc(tuple(pos_ne.tolist()), psi_rad, turn_rad, radius_m, 0.25 * radius_m)
    end = arc[-1] + lookahead_m * np.array([math.cos(h), math.sin(h)])
    return min(points_clearance(arc, obstacles),
               segment_clearance(tuple(arc[-1].tolist()), tuple(end.tolist()), obstacles))


def keep_course(pos_ne: np.ndarray, psi_rad: float, course_rad: float, obstacles: Sequence[Obstacle],
                radius_m: float, lookahead_m: float, clearance_m: float) -> float:
    """The course to hold for a vehicle with a course of its own and nowhere to be (SURFACE): course_rad while
    the turn onto it from psi_rad (the short way, on a circle of radius_m) and the course after it, lookahead_m
    long, keep `clearance_m` (or what the vehicle already has, less 0.5 m) from every obstacle; else
    keep_clear_heading's least turn from psi_rad that does, which the caller then holds as its course. (SURFACE
    held Mission.clear_course's quarter turn off the course it began on while that course stayed blocked:
    entered 34 m short of obstacle 0, heading for it, the rising vehicle passed it at 7.1 m.)"""
    if not obstacles:
        return course_rad
    need = clearance_needed(pos_ne, obstacles, clearance_m)
    if _turn_clearance(pos_ne, psi_rad, wrap_pi(course_rad - psi_rad), obstacles, radius_m, lookahead_m) >= need:
        return course_rad
    return keep_clear_heading(pos_ne, psi_rad, obstacles, radius_m, lookahead_m, clearance_m)
