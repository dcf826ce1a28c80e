"""Where HOLD circles: a circle through the vehicle's position and along its heading, on the side whose disc
keeps the chart farthest off, or none while neither side is clear (the vehicle then turns away on its course,
autopilot.homing_docking.Mission.clear_course, and asks again). Pure: positions in m (north, east), angles in rad.

A hull steered by its fins cannot stop and keep its depth, so it holds by circling, as PX4's fixed-wing Hold
does; the circle's tangent start asks for no turn beyond the circle's own, and taking it to the clearer side
keeps a vehicle that enters HOLD heading for an obstacle from turning into it.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from geometry.planar import Obstacle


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
