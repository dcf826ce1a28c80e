"""The geofence as MAVLink carries it (mission_type FENCE), and the chart it is: exclusion circles and polygons are
the obstacles the homing planner plans around, an inclusion polygon or circle is the operating area. Pure: no
I/O (the mission protocol and its store are autopilot.gcs.mission_protocol).

Items (https://mavlink.io/en/services/geofence.html), in a global frame (GLOBAL 0, GLOBAL_INT 5, and the
relative-altitude 3, 6: the altitude is not used) with x, y in degE7, or LOCAL_NED (1) with x north, y east in
m * 1e4 about the navigation origin:

| command | params |
|---|---|
| NAV_FENCE_POLYGON_VERTEX_INCLUSION 5001 | param1 the polygon's vertex count (>= 3), the same on each of its items |
| NAV_FENCE_POLYGON_VERTEX_EXCLUSION 5002 | as above |
| NAV_FENCE_CIRCLE_INCLUSION 5003 | param1 the radius (m) |
| NAV_FENCE_CIRCLE_EXCLUSION 5004 | param1 the radius (m) |
| NAV_FENCE_RETURN_POINT 5000 | stored and returned, not used (the vehicle's return point is the dock) |

The fence has no depth item in MAVLink (ArduPilot uses FENCE_ALT_MAX): its maximum depth is FS_MAX_DEPTH, the
depth-limit failsafe. With no fence uploaded the vehicle's fence is the chart file (configs/autopilot.toml
`chart`), downloaded as GLOBAL_INT items."""
from __future__ import annotations

import math
from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.mission_items import (
    ACCEPTED,
    FRAME_GLOBAL_INT,
    FRAME_LOCAL_NED,
    GLOBAL_FRAMES,
    MissionItem,
    MissionLimits,
    item_position,
    ned_to_geodetic,
)
from configs.geofence import chart_rows, local_xy
from geometry.planar import Circle, Obstacle, Polygon
from guidance.fence import Fence

RETURN_POINT = mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT  # 5000
POLY_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION  # 5001
POLY_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION  # 5002
CIRCLE_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION  # 5003
CIRCLE_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION  # 5004
FENCE_COMMANDS = frozenset({RETURN_POINT, POLY_INCLUSION, POLY_EXCLUSION, CIRCLE_INCLUSION, CIRCLE_EXCLUSION})
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
MAX_VERTICES = 100


def _ne(item: MissionItem, limits: MissionLimits) -> tuple[float, float]:
    """(north, east) of a fence item, read as a mission item's position is."""
    n, e, _depth = item_position(item, limits)
    return n, e


def validate_fence_item(item: MissionItem, limits: MissionLimits) -> tuple[int, str]:
    """(MAV_MISSION_RESULT, reason) of one fence item on its own (polygon structure: `validate_fence`)."""
    if item.mission_type != FENCE:
        return mavlink.MAV_MISSION_UNSUPPORTED, f"mission_type {item.mission_type} in a fence"
    if item.command not in FENCE_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED, f"command {item.command} in a fence"
    if item.frame not in GLOBAL_FRAMES | {FRAME_LOCAL_NED}:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {item.frame} for a fence item"
    if not math.isfinite(item.param1):
        return mavlink.MAV_MISSION_INVALID_PARAM1, "param1 is not a number"
    if item.frame != FRAME_LOCAL_NED:
        if not -900_000_000 <= item.x <= 900_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X, "latitude out of range"
        if not -1_800_000_000 <= item.y <= 1_800_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y, "longitude out of range"
    n, e = _ne(item, limits)
    if math.hypot(n, e) > limits.max_range_m:
        return mavlink.MAV_MISSION_INVALID_PARAM5_X, f"{math.hypot(n, e):.0f} m from the origin"
    if item.command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION) and not 0.0 < item.param1 <= limits.max_range_m:
        return mavlink.MAV_MISSION_INVALID_PARAM1, f"circle radius {item.param1:g} m"
    if item.command in (POLY_INCLUSION, POLY_EXCLUSION) and not (
            item.param1 == int(item.param1) and 3 <= item.param1 <= MAX_VERTICES):
        return mavlink.MAV_MISSION_INVALID_PARAM1, f"polygon vertex count {item.param1:g}"
    return ACCEPTED, ""


def fence_from_items(items: Sequence[MissionItem], limits: MissionLimits) -> Fence:
    """The zones of a complete fence; ValueError naming the first item that does not fit (a polygon whose items
    disagree on its vertex count, one cut short, or not a simple polygon)."""
    exc: list[Obstacle] = []
    inc: list[Obstacle] = []
    i = 0
    while i < len(items):
        it = items[i]
        if it.command == RETURN_POINT:
            i += 1
            continue
        if it.command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION):
            zone: Obstacle = Circle(_ne(it, limits), float(it.param1))
            (inc if it.command == CIRCLE_INCLUSION else exc).append(zone)
            i += 1
            continue
        n = int(it.param1)
        run = list(items[i:i + n])
        if len(run) < n or any(r.command != it.command or int(r.param1) != n for r in run):
            raise ValueError(f"item {it.seq}: polygon of {n} vertices is not {n} consecutive items of command "
                             f"{it.command}")
        try:
            zone = Polygon(tuple(_ne(r, limits) for r in run))
        except ValueError as err:
            raise ValueError(f"item {it.seq}: {err}") from None
        (inc if it.command == POLY_INCLUSION else exc).append(zone)
        i += n
    return Fence(tuple(exc), tuple(inc))


def validate_fence(items: Sequence[MissionItem], limits: MissionLimits) -> tuple[int, str]:
    """The whole fence's check, run before it replaces the stored one."""
    try:
        fence_from_items(items, limits)
    except ValueError as err:
        return mavlink.MAV_MISSION_INVALID_PARAM1, str(err)
    return ACCEPTED, ""


def items_from_chart(obstacles: Sequence[Obstacle], limits: MissionLimits, *, local: bool = False) -> list[MissionItem]:
    """A chart's obstacles as fence items (configs.geofence): GLOBAL_INT degE7 for a station's map, or LOCAL_NED
    (m * 1e4, exact for charts given to 0.1 mm) for an upload that must give back the very same obstacles."""
    def global_xy(n: float, e: float) -> tuple[int, int, int]:
        lat, lon = ned_to_geodetic(n, e, limits.origin_lat_deg, limits.origin_lon_deg)
        return FRAME_GLOBAL_INT, round(lat * 1e7), round(lon * 1e7)

    rows = chart_rows(obstacles, local_xy if local else global_xy)
    return [MissionItem(seq=k, frame=frame, command=command, current=0, autocontinue=0, param1=p1, param2=0.0,
                        param3=0.0, param4=0.0, x=x, y=y, z=0.0, mission_type=FENCE)
            for k, (command, frame, p1, x, y) in enumerate(rows)]
