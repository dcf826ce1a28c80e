"""The flight modes on the MAVLink link: the one table, read by the autopilot's ground-station server
(autopilot.gcs.modes, autopilot.gcs.standard_modes), by the MAVProxy module (harness.mavproxy_auv) and by the
launcher's progress display.

`number` is HEARTBEAT custom_mode and DO_SET_MODE's param2. Where ArduSub has a mode of the same meaning its
number is reused, so a station that knows ArduSub's table (pymavlink's, for any MAV_TYPE_SUBMARINE) names it
without help: MANUAL 19, HOLD = ALT_HOLD 2 (heading and depth hold), AUTO 3, GUIDED 4, SURFACE 9. HOMING and
DOCKING have no ArduSub counterpart: 6 (ArduCopter's RTL number, unused by ArduSub) and 23 (unused); stations
learn their names from AVAILABLE_MODES.

`standard` is the MAV_STANDARD_MODE of the standard-modes protocol (0: none), chosen by the enum's own
definitions: ALTITUDE_HOLD 4 ("depth hold for submarines": HOLD keeps depth and heading), SAFE_RECOVERY 5 (a
return to a safe place that may end in a landing: HOMING), MISSION 6 (AUTO). MANUAL, GUIDED and SURFACE have no
standard meaning that fits (POSITION_HOLD is a pilot mode that holds position when the sticks are centred; this
vehicle cannot hover). DOCKING, the landing of an AUV, would be LAND 7, but QGroundControl takes a LAND mode
off its mode list (it offers a Land button instead: src/Vehicle/StandardModes.cc), so that DOCKING could not be
chosen there by name; it is left non-standard (docs/ground_station.md)."""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["MODES", "MODE_NAMES_BY_NUMBER", "MODE_NUMBERS_BY_NAME", "STANDARD_MODE_NAMES", "ModeInfo"]


@dataclass(frozen=True)
class ModeInfo:
    name: str
    number: int
    standard: int
    description: str
    user_selectable: bool = True


MODES: tuple[ModeInfo, ...] = (
    ModeInfo("MANUAL", 19, 0, "pilot control by MANUAL_CONTROL (propeller, rudder, planes); neutral without it"),
    ModeInfo("HOLD", 2, 4, "hold heading and depth"),
    ModeInfo("AUTO", 3, 6, "fly the uploaded mission; with none: homing then docking"),
    ModeInfo("GUIDED", 4, 0, "go to a point at a depth and hold there (DO_REPOSITION, SET_POSITION_TARGET_*)"),
    ModeInfo("HOMING", 6, 5, "potential-field homing around the chart to the dock's approach point"),
    ModeInfo("DOCKING", 23, 0, "vector-field docking and terminal homing onto the platform"),
    ModeInfo("SURFACE", 9, 0, "rise to the surface and stop the propeller (the failsafe action)"),
)
MODE_NUMBERS_BY_NAME: dict[str, int] = {m.name: m.number for m in MODES}
MODE_NAMES_BY_NUMBER: dict[int, str] = {m.number: m.name for m in MODES}
# MAV_STANDARD_MODE names (common.xml), for messages and documentation
STANDARD_MODE_NAMES: dict[int, str] = {0: "NON_STANDARD", 1: "POSITION_HOLD", 2: "ORBIT", 3: "CRUISE",
                                       4: "ALTITUDE_HOLD", 5: "SAFE_RECOVERY", 6: "MISSION", 7: "LAND",
                                       8: "TAKEOFF"}
