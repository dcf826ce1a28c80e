"""The MAVLink standard-modes protocol (development.xml, in the project dialect): AVAILABLE_MODES enumerates every
mode with its number, standard mode and name, so a station that has no table for this vehicle (QGroundControl's
generic firmware, MAVProxy with harness.mavproxy_auv) lists and sets every mode by name; CURRENT_MODE reports
the mode and the one the operator last asked for; AVAILABLE_MODES_MONITOR's sequence number would change if the
set of modes did (it never does here: the modes are the table in configs/modes.py). MAV_CMD_DO_SET_STANDARD_MODE
selects a mode by its standard meaning. Pure: argument tuples of the pymavlink encoders."""
from __future__ import annotations

from configs.modes import MODES, ModeInfo

PROPERTY_NOT_USER_SELECTABLE = 2  # MAV_MODE_PROPERTY
MODES_SEQ = 0  # AVAILABLE_MODES_MONITOR.seq: the set of modes is fixed


def available_modes(index: int) -> list[tuple]:
    """AVAILABLE_MODES argument tuples: every mode for index 0, else the one at `index` (1-based; [] if out of
    range), as MAV_CMD_REQUEST_MESSAGE's param2 asks."""
    n = len(MODES)
    chosen = range(1, n + 1) if index == 0 else ([index] if 1 <= index <= n else [])
    return [_available(MODES[i - 1], i, n) for i in chosen]


def _available(m: ModeInfo, index: int, n: int) -> tuple:
    props = 0 if m.user_selectable else PROPERTY_NOT_USER_SELECTABLE
    # mode_name: the name of a custom mode; a standard mode's name is the station's (the spec says omit it),
    # but a station that knows no standard names would then show nothing, so every mode carries its own
    return (n, index, m.standard, m.number, props, m.name.encode())


def current_mode(number: int, intended_number: int) -> tuple:
    """CURRENT_MODE arguments for the mode flown and the one last commanded."""
    standard = next((m.standard for m in MODES if m.number == number), 0)
    return (standard, number, intended_number)


def mode_for_standard(standard: int) -> ModeInfo | None:
    """The mode DO_SET_STANDARD_MODE selects for a MAV_STANDARD_MODE (None: not offered; 0 is no mode)."""
    if standard == 0:
        return None
    return next((m for m in MODES if m.standard == standard and m.user_selectable), None)
