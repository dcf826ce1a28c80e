"""A chart's obstacles as geofence items (MAVLink mission_type FENCE): one exclusion circle per circle, one
exclusion vertex per polygon vertex, in the rows both sides of the protocol build their messages from: the
vehicle's default fence (autopilot.gcs.fence) and the launcher's upload (harness.fence_upload). Pure."""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

CIRCLE_EXCLUSION = 5004  # MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
POLY_EXCLUSION = 5002  # MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
FRAME_LOCAL_NED = 1


def local_xy(north_m: float, east_m: float) -> tuple[int, int, int]:
    """(frame, x, y) in LOCAL_NED: m * 1e4, exact for charts given to 0.1 mm."""
    return FRAME_LOCAL_NED, round(north_m * 1e4), round(east_m * 1e4)


def chart_rows(obstacles: Sequence[Any],
               xy: Callable[[float, float], tuple[int, int, int]] = local_xy) -> list[tuple[int, int, float, int, int]]:
    """(command, frame, param1, x, y) of each fence item for obstacles with `.center` and `.radius_m` (circles)
    or `.vertices` (polygons); `xy` places a point (frame, x, y)."""
    rows = []
    for ob in obstacles:
        if hasattr(ob, "radius_m"):
            frame, x, y = xy(*ob.center)
            rows.append((CIRCLE_EXCLUSION, frame, float(ob.radius_m), x, y))
        else:
            verts = list(ob.vertices)
            for v in verts:
                frame, x, y = xy(*v)
                rows.append((POLY_EXCLUSION, frame, float(len(verts)), x, y))
    return rows
