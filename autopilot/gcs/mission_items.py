"""Mission items as MAVLink carries them, their validation, and the plan the autopilot flies (pure: no I/O).

Accepted items (mission_type MAV_MISSION_TYPE_MISSION only):

| command | frames (MAV_FRAME) | becomes |
|---|---|---|
| NAV_WAYPOINT 16 | GLOBAL 0, GLOBAL_RELATIVE_ALT 3, GLOBAL_INT 5, GLOBAL_RELATIVE_ALT_INT 6, LOCAL_NED 1 | `Waypoint` |
| NAV_RETURN_TO_LAUNCH 20 | MISSION 2, 0, 3, 5, 6 (position ignored) | `Homing` |
| NAV_LAND 21 | MISSION 2, 0, 3, 5, 6 (position ignored: the dock is where its estimate says) | `Docking` |
| NAV_LOITER_TIME 19 | as NAV_WAYPOINT | `Loiter`: to the point, then circle it param1 s at radius param3 (0: default) |
| DO_CHANGE_SPEED 178 | MISSION 2, 0, 3, 5, 6 | `ChangeSpeed`: param2 the water speed of later legs (-1: cruise) |
| DO_JUMP 177 | MISSION 2 | no step of its own: the items from param1 up to it repeat param2 more times (unrolled) |

Encoding (MISSION_ITEM_INT, as on the wire): global frames carry x = latitude, y = longitude in degE7 (also the
non-INT global frames 0 and 3: MAVProxy and QGC send them so); the altitude z is negative below the surface and
depth = -z (ArduSub's convention). LOCAL_NED carries x north, y east as int32 metres * 1e4 and z = depth in m.
The legacy MISSION_ITEM (float x, y) is scaled to the same integers on arrival.

Waypoint param2 is the acceptance radius in m (0 = the autopilot's own default); params 1, 3, 4 are not used
(NaN allowed: QGC sends NaN for "default yaw").

Home rule (ArduPilot convention): item 0 is the home position, not a waypoint, when it is a NAV_WAYPOINT in an
absolute-altitude global frame (GLOBAL 0 or GLOBAL_INT 5). That is what MAVProxy's `wp load` sends (line 0 of a
QGC WPL 110 file: `0 1 0 16 ...`), what QGC sends to an ArduPilot vehicle and what MAVSDK inserts for
ArduPilot; QGC (generic/PX4 vehicles) and MAVSDK send their first waypoint in GLOBAL_RELATIVE_ALT(_INT) (3/6)
or LOCAL_NED, which is flown. A home item is kept as item 0 (downloaded back unchanged), checked only for a
valid latitude and longitude (its altitude is above mean sea level, its place may be anywhere), never flown.

Geodesy: flat earth around the caller's origin (lat0, lon0) with the WGS-84 meridian and prime-vertical radii
at lat0 on the ellipsoid surface; `geodetic_to_ned` and `ned_to_geodetic` are exact inverses (the degE7 wire
encoding itself quantises to 1.1 cm in latitude).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from geometry.angles import wrap_180

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)

FRAME_GLOBAL = mavlink.MAV_FRAME_GLOBAL  # 0
FRAME_LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED  # 1
FRAME_MISSION = mavlink.MAV_FRAME_MISSION  # 2
FRAME_GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3
FRAME_GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT  # 5
FRAME_GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # 6

CMD_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT  # 16
CMD_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH  # 20
CMD_LAND = mavlink.MAV_CMD_NAV_LAND  # 21
CMD_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME  # 19
CMD_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED  # 178
CMD_JUMP = mavlink.MAV_CMD_DO_JUMP  # 177
MAX_JUMP_REPEAT = 100
MAX_PLAN_STEPS = 10_000  # an unrolled plan longer than this is refused
MAX_SPEED_M_S = 3.0  # DO_CHANGE_SPEED: the fastest speed asked for (the NPS AUV's propeller gives ~1.9 m/s)
MAX_LOITER_S = 86400.0

GLOBAL_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT})
HOME_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_INT})
# frames whose x, y are degE7 / metres * 1e4 in MISSION_ITEM_INT (for scaling the legacy float MISSION_ITEM)
_DEG_E7_FRAMES = GLOBAL_FRAMES | {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
_LOCAL_FRAMES = frozenset({FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_ENU, mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
                           mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED})

ALLOWED_FRAMES: dict[int, frozenset[int]] = {
    CMD_WAYPOINT: GLOBAL_FRAMES | {FRAME_LOCAL_NED},
    CMD_RETURN_TO_LAUNCH: GLOBAL_FRAMES | {FRAME_MISSION},
    CMD_LAND: GLOBAL_FRAMES | {FRAME_MISSION},
    CMD_LOITER_TIME: GLOBAL_FRAMES | {FRAME_LOCAL_NED},
    CMD_CHANGE_SPEED: GLOBAL_FRAMES | {FRAME_MISSION},
    CMD_JUMP: frozenset({FRAME_MISSION}),
}

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
_INT32 = (-(2 ** 31), 2 ** 31 - 1)


def result_name(result: int) -> str:
    """The MAV_MISSION_RESULT name of a result code ("MAV_MISSION_INVALID_PARAM7")."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_MISSION_RESULT_{result}"


@dataclass(frozen=True)
class MissionItem:
    """One item as MISSION_ITEM_INT carries it (x, y integers: degE7 in global frames, m * 1e4 in local)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MissionItem:
        """Strict inverse of to_dict (raises ValueError on a missing, extra or mistyped field)."""
        if not isinstance(d, dict) or set(d) != {f.name for f in fields(cls)}:
            raise ValueError("item fields do not match")
        kw: dict[str, Any] = {}
        for f in fields(cls):
            v = d[f.name]
            if f.type == "float":
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ValueError(f"{f.name} is not a number")
                kw[f.name] = float(v)
            else:
                if isinstance(v, bool) or not isinstance(v, int):
                    raise ValueError(f"{f.name} is not an integer")
                kw[f.name] = v
        return cls(**kw)


@dataclass(frozen=True)
class MissionLimits:
    """What a mission may ask for: the geodetic origin of the local frame and the reachable volume."""

    origin_lat_deg: float
    origin_lon_deg: float
    max_depth_m: float
    max_range_m: float

    def __post_init__(self) -> None:
        for name in ("origin_lat_deg", "origin_lon_deg", "max_depth_m", "max_range_m"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"mission limits: {name} must be finite")
        if not -89.0 <= self.origin_lat_deg <= 89.0:
            raise ValueError("mission limits: origin_lat_deg must be within [-89, 89] (flat-earth projection)")
        if not -180.0 <= self.origin_lon_deg <= 180.0:
            raise ValueError("mission limits: origin_lon_deg must be within [-180, 180]")
        if self.max_depth_m <= 0.0 or self.max_range_m <= 0.0:
            raise ValueError("mission limits: max_depth_m and max_range_m must be > 0")


@dataclass(frozen=True)
class Waypoint:
    """Go to (north, east) at depth; accept_radius_m 0 means the autopilot's default."""

    north_m: float
    east_m: float
    depth_m: float
    accept_radius_m: float


@dataclass(frozen=True)
class Loiter:
    """Go to (north, east) at depth, then circle it for time_s at radius_m (0: the autopilot's default)."""

    north_m: float
    east_m: float
    depth_m: float
    time_s: float
    radius_m: float


@dataclass(frozen=True)
class ChangeSpeed:
    """The speed through the water for the legs that follow (None: the cruise speed)."""

    speed_m_s: float | None


@dataclass(frozen=True)
class Homing:
    """Home via the potential-field planner to the dock's approach point."""


@dataclass(frozen=True)
class Docking:
    """Dock on the platform (vector-field docking, terminal homing)."""


Action = Waypoint | Loiter | ChangeSpeed | Homing | Docking


class PlanStep(NamedTuple):
    seq: int
    action: Action


# ---------------------------------------------------------------- geodesy

def earth_radii(lat_deg: float) -> tuple[float, float]:
    """WGS-84 meridian radius R_N and prime-vertical radius R_E (m) at a latitude."""
    s = math.sin(math.radians(lat_deg))
    d = 1.0 - WGS84_E2 * s * s
    return WGS84_A_M * (1.0 - WGS84_E2) / d ** 1.5, WGS84_A_M / math.sqrt(d)




def geodetic_to_ned(lat_deg: float, lon_deg: float, lat0_deg: float, lon0_deg: float) -> tuple[float, float]:
    """(north, east) in m of a point from the origin, flat earth on the WGS-84 radii at the origin."""
    r_n, r_e = earth_radii(lat0_deg)
    north = math.radians(lat_deg - lat0_deg) * r_n
    east = math.radians(wrap_180(lon_deg - lon0_deg)) * r_e * math.cos(math.radians(lat0_deg))
    return north, east


def ned_to_geodetic(north_m: float, east_m: float, lat0_deg: float, lon0_deg: float) -> tuple[float, float]:
    """Inverse of geodetic_to_ned: (lat, lon) in degrees."""
    r_n, r_e = earth_radii(lat0_deg)
    lat = lat0_deg + math.degrees(north_m / r_n)
    lon = lon0_deg + math.degrees(east_m / (r_e * math.cos(math.radians(lat0_deg))))
    if not -180.0 <= lon <= 180.0:
        lon = wrap_180(lon)
    return lat, lon


# ---------------------------------------------------------------- messages -> items

class ItemError(Exception):
    """An item that cannot be accepted; result is its MAV_MISSION_RESULT."""

    def __init__(self, result: int, reason: str) -> None:
        super().__init__(reason)
        self.result = result
        self.reason = reason


def _int_field(v: Any, name: str, result: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ItemError(mavlink.MAV_MISSION_INVALID, f"{name} is not a number")
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ItemError(mavlink.MAV_MISSION_INVALID, f"{name} is not finite")
        if v != int(v):
            raise ItemError(result, f"{name} is not an integer")
        v = int(v)
    if not _INT32[0] <= v <= _INT32[1]:
        raise ItemError(result, f"{name} out of int32 range")
    return v


def _uint_field(v: Any, name: str, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= hi:
        raise ItemError(mavlink.MAV_MISSION_INVALID, f"{name} is not an integer in [0, {hi}]")
    return v


def _float_field(v: Any, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ItemError(mavlink.MAV_MISSION_INVALID, f"{name} is not a number")
    return float(v)


def item_from_message(msg: Any) -> MissionItem:
    """A MissionItem from a MISSION_ITEM_INT or a legacy MISSION_ITEM message (x, y floats scaled to the INT
    encoding of the frame). Raises ItemError for a field that is not a number of the right kind."""
    legacy = msg.get_type() == "MISSION_ITEM"
    frame = _uint_field(msg.frame, "frame", 255)
    command = _uint_field(msg.command, "command", 65535)
    xy = []
    for name, res in (("x", mavlink.MAV_MISSION_INVALID_PARAM5_X), ("y", mavlink.MAV_MISSION_INVALID_PARAM6_Y)):
        v = getattr(msg, name)
        if legacy:
            v = _float_field(v, name)
            if not math.isfinite(v):
                if command in (CMD_RETURN_TO_LAUNCH, CMD_LAND):
                    v = 0.0  # position not used by these commands
                else:
                    raise ItemError(mavlink.MAV_MISSION_INVALID, f"{name} is not finite")
            scale = 1e7 if frame in _DEG_E7_FRAMES else 1e4 if frame in _LOCAL_FRAMES else 1.0
            v = round(v * scale)
        xy.append(_int_field(v, name, res))
    return MissionItem(
        seq=_uint_field(msg.seq, "seq", 65535), frame=frame, command=command,
        current=_uint_field(msg.current, "current", 255),
        autocontinue=_uint_field(msg.autocontinue, "autocontinue", 255),
        param1=_float_field(msg.param1, "param1"), param2=_float_field(msg.param2, "param2"),
        param3=_float_field(msg.param3, "param3"), param4=_float_field(msg.param4, "param4"),
        x=xy[0], y=xy[1], z=_float_field(msg.z, "z"),
        mission_type=_uint_field(getattr(msg, "mission_type", 0), "mission_type", 255))


# ---------------------------------------------------------------- validation and the plan

def is_home_item(item: MissionItem) -> bool:
    """Item 0 as ArduPilot's home position (see the module docstring)."""
    return item.seq == 0 and item.command == CMD_WAYPOINT and item.frame in HOME_FRAMES


def item_position(item: MissionItem, limits: MissionLimits) -> tuple[float, float, float]:
    """(north, east, depth) in m of a positional item."""
    if item.frame == FRAME_LOCAL_NED:
        return item.x * 1e-4, item.y * 1e-4, item.z
    n, e = geodetic_to_ned(item.x * 1e-7, item.y * 1e-7, limits.origin_lat_deg, limits.origin_lon_deg)
    return n, e, -item.z


def validate_item(item: MissionItem, limits: MissionLimits) -> tuple[int, str]:
    """(MAV_MISSION_RESULT, reason): (MAV_MISSION_ACCEPTED, "") for an item the autopilot can fly."""
    if item.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
        return mavlink.MAV_MISSION_UNSUPPORTED, f"mission_type {item.mission_type}"
    allowed = ALLOWED_FRAMES.get(item.command)
    if allowed is None:
        return mavlink.MAV_MISSION_UNSUPPORTED, f"command {item.command}"
    if item.frame not in allowed:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {item.frame} for command {item.command}"
    if item.command == CMD_JUMP:
        if not (math.isfinite(item.param1) and item.param1 == int(item.param1) and 0 <= item.param1 < item.seq):
            return mavlink.MAV_MISSION_INVALID_PARAM1, f"jump target {item.param1:g} (an earlier item's seq)"
        rep = item.param2
        if not (math.isfinite(rep) and rep == int(rep) and 0 <= rep <= MAX_JUMP_REPEAT):
            return mavlink.MAV_MISSION_INVALID_PARAM2, (f"jump repeat {rep:g} (0-{MAX_JUMP_REPEAT}; -1, for ever, is "
                                                        f"not flown: a mission that never ends never docks)")
        return ACCEPTED, ""
    if item.command == CMD_CHANGE_SPEED:
        sp = item.param2
        if not math.isfinite(sp) or not (sp == -1.0 or 0.1 <= sp <= MAX_SPEED_M_S):
            return mavlink.MAV_MISSION_INVALID_PARAM2, f"speed {sp:g} m/s (0.1-{MAX_SPEED_M_S:g}, or -1)"
        return ACCEPTED, ""
    if item.command == CMD_LOITER_TIME:
        if not (math.isfinite(item.param1) and 0.0 <= item.param1 <= MAX_LOITER_S):
            return mavlink.MAV_MISSION_INVALID_PARAM1, f"loiter time {item.param1:g} s"
        if not (math.isfinite(item.param3) and 0.0 <= abs(item.param3) <= limits.max_range_m):
            return mavlink.MAV_MISSION_INVALID_PARAM3, f"loiter radius {item.param3:g} m"
    elif item.command != CMD_WAYPOINT:
        return ACCEPTED, ""  # Homing / Docking: no parameters used
    if not (math.isfinite(item.z) and (item.command != CMD_WAYPOINT or math.isfinite(item.param2))):
        return mavlink.MAV_MISSION_INVALID, "NaN or infinite z or param2"
    if item.frame in GLOBAL_FRAMES:
        if not -900_000_000 <= item.x <= 900_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X, "latitude out of range"
        if not -1_800_000_000 <= item.y <= 1_800_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y, "longitude out of range"
    if is_home_item(item):
        return ACCEPTED, ""
    if item.command == CMD_WAYPOINT and item.param2 < 0.0:
        return mavlink.MAV_MISSION_INVALID_PARAM2, "negative acceptance radius"
    north, east, depth = item_position(item, limits)
    if not 0.0 <= depth <= limits.max_depth_m:
        return mavlink.MAV_MISSION_INVALID_PARAM7, f"depth {depth:.1f} m outside [0, {limits.max_depth_m:g}]"
    if math.hypot(north, east) > limits.max_range_m:
        return mavlink.MAV_MISSION_INVALID_PARAM5_X, f"{math.hypot(north, east):.0f} m from the origin"
    return ACCEPTED, ""


def item_action(item: MissionItem, limits: MissionLimits) -> Action | None:
    """The action of a validated item (None for the home item)."""
    if item.command == CMD_RETURN_TO_LAUNCH:
        return Homing()
    if item.command == CMD_LAND:
        return Docking()
    if item.command == CMD_CHANGE_SPEED:
        return ChangeSpeed(None if item.param2 == -1.0 else float(item.param2))
    if item.command == CMD_LOITER_TIME:
        north, east, depth = item_position(item, limits)
        return Loiter(north, east, depth, float(item.param1), abs(float(item.param3)))
    if item.command == CMD_WAYPOINT and not is_home_item(item):
        north, east, depth = item_position(item, limits)
        return Waypoint(north, east, depth, item.param2)
    return None


def to_plan(items: tuple[MissionItem, ...] | list[MissionItem], limits: MissionLimits) -> list[PlanStep]:
    """The flyable steps of a validated mission in the order they are flown, with their seqs (the home item left
    out). DO_JUMP is unrolled as ArduPilot runs it: reaching a jump with repeats left goes back to its target
    and counts one down, so a section repeated n times appears n + 1 times, its steps with their own seqs.
    ValueError past MAX_PLAN_STEPS (`validate_mission` refuses such a mission)."""
    plan: list[PlanStep] = []
    left = {it.seq: int(it.param2) for it in items if it.command == CMD_JUMP}
    i = 0
    while i < len(items):
        item = items[i]
        if item.command == CMD_JUMP:
            if left[item.seq] > 0:
                left[item.seq] -= 1
                i = int(item.param1)
                continue
            i += 1
            continue
        action = item_action(item, limits)
        if action is not None:
            plan.append(PlanStep(item.seq, action))
            if len(plan) > MAX_PLAN_STEPS:
                raise ValueError(f"the mission unrolls to more than {MAX_PLAN_STEPS} steps")
        i += 1
    return plan


def validate_mission(items: list[MissionItem], limits: MissionLimits) -> tuple[int, str]:
    """The whole mission's check, before it replaces the stored one: it must unroll to a plan of bounded
    length (nested jumps multiply)."""
    try:
        to_plan(items, limits)
    except ValueError as err:
        return mavlink.MAV_MISSION_INVALID_PARAM2, str(err)
    return ACCEPTED, ""
