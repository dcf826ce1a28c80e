"""Flight-mode numbers on the MAVLink link (HEARTBEAT custom_mode, DO_SET_MODE), from the one table in
configs/modes.py (ArduSub's numbers where it has the mode), keyed by the autopilot's Mode."""
from __future__ import annotations

from autopilot.core import Mode
from configs.modes import MODE_NUMBERS_BY_NAME

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128

MODE_NUMBERS: dict[Mode, int] = {Mode(name): number for name, number in MODE_NUMBERS_BY_NAME.items()}
MODES_BY_NUMBER: dict[int, Mode] = {v: k for k, v in MODE_NUMBERS.items()}


def custom_mode(mode: Mode) -> int:
    return MODE_NUMBERS[Mode(mode)]


def base_mode(armed: bool) -> int:
    return MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
