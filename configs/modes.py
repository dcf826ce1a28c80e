"""Flight-mode numbers on the MAVLink link (HEARTBEAT custom_mode, DO_SET_MODE): the one table, read by the
autopilot's ground-station server (autopilot.gcs.modes) and by the launcher's progress display. Where ArduSub
has a mode of the same meaning its number is reused, so ground stations that know ArduSub (MAVProxy's
`mode AUTO`) work: MANUAL 19, HOLD = ALT_HOLD 2 (heading and depth hold), AUTO 3, SURFACE 9. HOMING and DOCKING
have no ArduSub counterpart: 6 (ArduCopter's RTL number, unused by ArduSub) and 23 (unused)."""
from __future__ import annotations

__all__ = ["MODE_NAMES_BY_NUMBER", "MODE_NUMBERS_BY_NAME"]

MODE_NUMBERS_BY_NAME: dict[str, int] = {"MANUAL": 19, "HOLD": 2, "AUTO": 3, "HOMING": 6, "DOCKING": 23, "SURFACE": 9}
MODE_NAMES_BY_NUMBER: dict[int, str] = {v: k for k, v in MODE_NUMBERS_BY_NAME.items()}
