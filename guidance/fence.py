"""The geofence in the local north-east frame: exclusion zones (the chart's obstacles, which the homing planner
plans around) and inclusion zones (the operating area), and the breach test the autopilot's fence failsafe
runs on its position estimate. Pure; the MAVLink side is autopilot.gcs.fence."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from geometry.planar import Obstacle, distance_to_obstacle


@dataclass(frozen=True)
class Fence:
    exclusions: tuple[Obstacle, ...] = ()
    inclusions: tuple[Obstacle, ...] = ()  # none: no operating area (everywhere outside the exclusions)


def breach(pos_ne: Sequence[float] | np.ndarray, fence: Fence) -> str | None:
    """Why the point is outside the fence (inside an exclusion zone, or outside every inclusion zone), or None."""
    p = np.asarray(pos_ne, dtype=float)[None, :]
    for k, z in enumerate(fence.exclusions):
        if float(distance_to_obstacle(p, z)[0]) <= 0.0:
            return f"inside exclusion zone {k}"
    if fence.inclusions and all(float(distance_to_obstacle(p, z)[0]) > 0.0 for z in fence.inclusions):
        return "outside the operating area"
    return None
