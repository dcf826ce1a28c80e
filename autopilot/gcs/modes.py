"""Flight-mode numbers on the MAVLink link (HEARTBEAT custom_mode, DO_SET_MODE). Where ArduSub has a mode of
the same meaning its number is reused, so ground stations that know ArduSub (MAVProxy's `mode AUTO`) work:
MANUAL 19, HOLD = ALT_HOLD 2 (heading and depth hold), AUTO 3, SURFACE 9. HOMING and DOCKING have no ArduSub
counterpart: 6 (ArduCopter's RTL number, unused by ArduSub) and 23 (unused)."""
from __future__ import annotations

from autopilot.core import Mode

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128

MODE_NUMBERS: dict[Mode, int] = {Mode.MANUAL: 19, Mode.HOLD: 2, Mode.AUTO: 3, Mode.HOMING: 6, Mode.DOCKING: 23,
                                 Mode.SURFACE: 9}
MODES_BY_NUMBER: dict[int, Mode] = {v: k for k, v in MODE_NUMBERS.items()}


def custom_mode(mode: Mode) -> int:
    return MODE_NUMBERS[Mode(mode)]


def base_mode(armed: bool) -> int:
    return MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
