"""The flight log (autopilot.flight_log) as a MAVLink telemetry log, so the viewers a MAVLink user already has
(MAVExplorer, mavlogdump.py, MAVProxy's replay, QGroundControl's log replay) plot it: per sample, at the flight
log's rate (10 Hz) and on the vehicle's own time line, HEARTBEAT (the mode by its number), ATTITUDE (heading;
the flight log keeps no roll or pitch), LOCAL_POSITION_NED and GLOBAL_POSITION_INT (the navigation estimate,
z = depth), NAV_CONTROLLER_OUTPUT (heading set-point, depth error), SERVO_OUTPUT_RAW (fins and propeller, as
the live telemetry scales them) and NAMED_VALUE_FLOAT (the sliding surfaces, the position sigma). Written once,
at the end of a flight, from the recorded samples: the loop pays nothing for it."""
from __future__ import annotations

import math
import os
import struct
from pathlib import Path
from typing import Any

from autopilot.flight_log import SAMPLE_COLUMNS, FlightLog
from autopilot.gcs.mission_items import ned_to_geodetic
from autopilot.gcs.telemetry import (
    FIN_PWM_US,  # SERVO_OUTPUT_RAW scaled as the live telemetry scales it
)
from configs.modes import MODE_NUMBERS_BY_NAME
from geometry.angles import wrap_2pi

_STAMP = struct.Struct(">Q")


def _pwm(x: float, limit: float) -> int:
    v = 0.0 if not math.isfinite(x) else max(-1.0, min(1.0, x / limit))
    return round(1500 + FIN_PWM_US * v)


def _num(x: float) -> float:
    return float(x) if math.isfinite(x) else 0.0


def write_tlog(log: FlightLog, path: Path | str, mav: Any, *, start_unix_s: float, origin: tuple[float, float],
               fin_max_rad: float, rpm_max: float) -> int:
    """Write `log` as a .tlog (atomically); `mav` a pymavlink MAVLink encoder of the vehicle (system id,
    component 1). Returns the number of packets."""
    a = log.arrays()["samples"]
    col = {c: i for i, c in enumerate(SAMPLE_COLUMNS)}
    chunks: list[bytes] = []

    def put(t: float, msg: Any) -> None:
        chunks.append(_STAMP.pack(int((start_unix_s + t) * 1e6)) + msg.pack(mav))

    for row in a:
        t = float(row[col["t_s"]])
        ms = int(max(0.0, t) * 1000.0) & 0xFFFFFFFF
        mode = log.modes[int(row[col["mode"]])] if 0 <= int(row[col["mode"]]) < len(log.modes) else "MANUAL"
        put(t, mav.heartbeat_encode(12, 0, 1, MODE_NUMBERS_BY_NAME.get(mode, 0), 4))
        psi = _num(row[col["psi_rad"]])
        put(t, mav.attitude_encode(ms, 0.0, 0.0, psi, 0.0, 0.0, 0.0))
        n, e, depth = row[col["nav_n"]], row[col["nav_e"]], row[col["depth_m"]]
        if math.isfinite(n) and math.isfinite(e):
            put(t, mav.local_position_ned_encode(ms, float(n), float(e), _num(depth), 0.0, 0.0, 0.0))
            lat, lon = ned_to_geodetic(float(n), float(e), *origin)
            alt_mm = round(-_num(depth) * 1000.0)
            hdg = round(math.degrees(wrap_2pi(psi)) * 100.0) % 36000
            put(t, mav.global_position_int_encode(ms, round(lat * 1e7), round(lon * 1e7), alt_mm, alt_mm,
                                                  0, 0, 0, hdg))
        psi_d, depth_d = row[col["psi_d_rad"]], row[col["depth_d_m"]]
        alt_err = float(depth - depth_d) if math.isfinite(depth) and math.isfinite(depth_d) else 0.0
        nav_b = round(math.degrees(psi_d)) if math.isfinite(psi_d) else 0
        put(t, mav.nav_controller_output_encode(0.0, 0.0, nav_b, nav_b, 0, alt_err, 0.0, 0.0))
        fins = [_pwm(row[col[c]], fin_max_rad) for c in ("cmd_rudder_rad", "cmd_stern_rad", "cmd_bow_port_rad",
                                                         "cmd_bow_stbd_rad")]
        put(t, mav.servo_output_raw_encode(int(max(0.0, t) * 1e6) & 0xFFFFFFFF, 0, *fins,
                                           _pwm(row[col["cmd_rpm"]], rpm_max), 0, 0, 0))
        for name, c in ((b"SIG_HDG", "sigma_heading"), (b"SIG_DEP", "sigma_depth"), (b"POS_SIG", "pos_sigma_m")):
            if math.isfinite(row[col[c]]):
                put(t, mav.named_value_float_encode(ms, name, float(row[col[c]])))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(b"".join(chunks))
    os.replace(tmp, path)
    return len(chunks)


__all__ = ["write_tlog"]
