"""A MAVProxy module that teaches MAVProxy this vehicle's modes: `module load harness.mavproxy_auv` (or
`mavproxy.py --load-module harness.mavproxy_auv`; `auv-launch --mavproxy` loads it).

pymavlink names a vehicle's modes from tables keyed by MAV_TYPE alone (PX4 apart): any submarine gets
ArduSub's table, so MAVProxy shows HOLD, AUTO, GUIDED, MANUAL and SURFACE under their ArduSub names or numbers
and HOMING and DOCKING as Mode(6) and Mode(23), and cannot set them by name. This module asks the vehicle for
its modes with the standard-modes protocol (MAV_CMD_REQUEST_MESSAGE for AVAILABLE_MODES, all of them) when it
first hears it, and installs the answer as pymavlink's mode table for submarines in this MAVProxy process:
`mode HOMING`, the mode list of `mode`, tab completion and the console's mode display then use the vehicle's
own names. The station's default dialect (ardupilotmega) does not contain AVAILABLE_MODES, so the packets
arrive as UNKNOWN_435 and are decoded here with pymavlink's development dialect, which does.

Other pymavlink tools can get the same names from pymavlink's own extension file,
~/.pymavlink/custom_mode_map.json: `python -m harness.mavproxy_auv --write-mode-map` writes it from
configs/modes.py (it replaces the submarine table for every vehicle that pymavlink sees)."""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import development

MAV_TYPE_SUBMARINE = 12
AVAILABLE_MODES_ID = 435
RETRY_S = 3.0


def install(names_by_number: dict[int, str]) -> None:
    """Make `names_by_number` pymavlink's mode table for submarines (this process only)."""
    mavutil.AP_MAV_TYPE_MODE_MAP[MAV_TYPE_SUBMARINE] = dict(names_by_number)


def decode_available_modes(msgbuf: bytes):
    """An AVAILABLE_MODES message from its packet bytes (any dialect received it), or None."""
    parser = development.MAVLink(None)
    parser.robust_parsing = True
    try:
        msgs = parser.parse_buffer(bytes(msgbuf)) or []
    except Exception:  # noqa: BLE001 - a packet that is not one is simply not used
        return None
    return next((m for m in msgs if m.get_type() == "AVAILABLE_MODES"), None)


try:  # MAVProxy is a test and station dependency, not the vehicle's: the helpers above work without it
    from MAVProxy.modules.lib import mp_module
except ImportError:  # pragma: no cover - used by --write-mode-map on a machine without MAVProxy
    mp_module = None


if mp_module is not None:
    class AuvModule(mp_module.MPModule):
        def __init__(self, mpstate) -> None:
            super().__init__(mpstate, "auv", "AUV: the vehicle's modes by name (AVAILABLE_MODES)", public=True)
            self.modes: dict[int, str] = {}  # number -> name, once every mode has arrived
            self.found: dict[int, tuple[int, str]] = {}  # mode_index -> (number, name) so far
            self.expected: int | None = None
            self.asked_at: float | None = None
            self.installed = False
            self.add_command("auvmodes", self.cmd_modes, "show the vehicle's modes (from AVAILABLE_MODES)")

        def cmd_modes(self, args) -> None:
            if not self.installed:
                print("auv: modes not received yet")
                return
            print("auv modes: " + ", ".join(f"{n} {name}" for n, name in sorted(self.modes.items())))

        def _ask(self, m) -> None:
            self.asked_at = time.monotonic()
            self.master.mav.command_long_send(m.get_srcSystem(), m.get_srcComponent(),
                                              mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                              AVAILABLE_MODES_ID, 0, 0, 0, 0, 0, 0)

        def mavlink_packet(self, m) -> None:
            kind = m.get_type()
            if kind == "HEARTBEAT" and m.type == MAV_TYPE_SUBMARINE and not self.installed:
                if self.asked_at is None or time.monotonic() - self.asked_at > RETRY_S:
                    self._ask(m)
                return
            if kind not in ("AVAILABLE_MODES", f"UNKNOWN_{AVAILABLE_MODES_ID}"):
                return
            am = m if kind == "AVAILABLE_MODES" else decode_available_modes(m.get_msgbuf())
            if am is None:
                return
            name = am.mode_name.decode("ascii", "replace") if isinstance(am.mode_name, bytes) else am.mode_name
            self.found[int(am.mode_index)] = (int(am.custom_mode), name.split("\0", 1)[0])
            self.expected = int(am.number_modes)
            if len(self.found) == self.expected and not self.installed:
                self.modes = dict(self.found.values())
                install(self.modes)
                self.installed = True
                print("auv: modes " + ", ".join(self.modes[k] for k in sorted(self.modes)))

    def init(mpstate):
        return AuvModule(mpstate)


def write_mode_map(path: Path) -> Path:
    """pymavlink's custom mode map file with this vehicle's modes for MAV_TYPE_SUBMARINE."""
    from configs.modes import MODE_NAMES_BY_NUMBER

    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(path.read_text()) if path.is_file() else {}
    data[str(MAV_TYPE_SUBMARINE)] = {str(k): v for k, v in sorted(MODE_NAMES_BY_NUMBER.items())}
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write-mode-map", nargs="?", const=str(Path.home() / ".pymavlink" / "custom_mode_map.json"),
                    metavar="PATH",
                    help="write pymavlink's custom mode map (default ~/.pymavlink/custom_mode_map.json)")
    args = ap.parse_args(argv)
    if args.write_mode_map:
        print(write_mode_map(Path(args.write_mode_map)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
