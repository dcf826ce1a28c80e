"""GUIDED targets as MAVLink carries them, turned into (north, east, depth) and checked like a mission waypoint
(the same frames, range and depth rules: autopilot.gcs.mission_items). Pure: no I/O.

- MAV_CMD_DO_REPOSITION (192), as MAVProxy's `guided LAT LON ALT` and QGroundControl's "Go to location" send
  it: COMMAND_INT with x, y in degE7 in the command's frame, or COMMAND_LONG with param5, param6 in degrees
  (frame GLOBAL); param7 the altitude, depth = -altitude (NaN: keep the depth being held).
- SET_POSITION_TARGET_GLOBAL_INT (86): lat_int, lon_int (degE7), alt (m, depth = -alt) in a global frame.
- SET_POSITION_TARGET_LOCAL_NED (84): x north, y east, z down (= depth) in LOCAL_NED about the navigation
  origin.
The vehicle cannot follow velocity, acceleration or yaw setpoints (a torpedo hull with no lateral thrust), so a
position target must carry the position (type_mask bits 0-2 clear); the other fields are ignored."""
from __future__ import annotations

import math
from typing import Any

from autopilot.gcs.mission_items import (
    ACCEPTED,
    CMD_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_LOCAL_NED,
    GLOBAL_FRAMES,
    MissionItem,
    MissionLimits,
    item_position,
    result_name,
    validate_item,
)

POSITION_IGNORED = 0b111  # POSITION_TARGET_TYPEMASK_X/Y/Z_IGNORE
REPOSITION_CHANGE_MODE = 1  # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE


class TargetError(ValueError):
    """A target the vehicle refuses; the message says why."""


def _deg_e7(v: float) -> int:
    if not math.isfinite(v):
        raise TargetError("latitude or longitude is not a number")
    return round(v * 1e7)


def _check(frame: int, x: int, y: int, z: float, limits: MissionLimits) -> tuple[float, float, float]:
    item = MissionItem(seq=1, frame=frame, command=CMD_WAYPOINT, current=0, autocontinue=1, param1=0.0, param2=0.0,
                       param3=0.0, param4=0.0, x=x, y=y, z=z)
    result, reason = validate_item(item, limits)
    if result != ACCEPTED:
        raise TargetError(f"{result_name(result)}: {reason}")
    return item_position(item, limits)


def reposition_target(msg: Any, limits: MissionLimits, depth_now_m: float) -> tuple[float, float, float]:
    """(north, east, depth) of a DO_REPOSITION (COMMAND_INT or COMMAND_LONG); TargetError if refused."""
    if msg.get_type() == "COMMAND_INT":
        frame, x, y, alt = int(msg.frame), int(msg.x), int(msg.y), float(msg.z)
    else:
        frame, x, y, alt = FRAME_GLOBAL, _deg_e7(msg.param5), _deg_e7(msg.param6), float(msg.param7)
    if frame not in GLOBAL_FRAMES:
        raise TargetError(f"frame {frame}: a reposition is given in a global frame")
    return _check(frame, x, y, -depth_now_m if math.isnan(alt) else alt, limits)


def position_target(msg: Any, limits: MissionLimits) -> tuple[float, float, float]:
    """(north, east, depth) of a SET_POSITION_TARGET_GLOBAL_INT or _LOCAL_NED; TargetError if refused."""
    if int(msg.type_mask) & POSITION_IGNORED:
        raise TargetError("only position targets are followed (type_mask ignores the position)")
    frame = int(msg.coordinate_frame)
    if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
        if frame != FRAME_LOCAL_NED:
            raise TargetError(f"frame {frame}: local targets are LOCAL_NED (1)")
        vals = (float(msg.x), float(msg.y), float(msg.z))
        if not all(math.isfinite(v) for v in vals):
            raise TargetError("position is not a number")
        return _check(frame, round(vals[0] * 1e4), round(vals[1] * 1e4), vals[2], limits)
    if frame not in GLOBAL_FRAMES:
        raise TargetError(f"frame {frame}: global targets are in a global frame")
    return _check(frame, int(msg.lat_int), int(msg.lon_int), float(msg.alt), limits)
