"""Telemetry for ground stations: which messages exist, their stream groups and scheduling (per link, wall
clock), and the pure builders that turn the autopilot's latest state into message fields."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from autopilot.gcs.mission_items import ned_to_geodetic
from autopilot.gcs.modes import base_mode, custom_mode
from configs.autopilot import MAX_STREAM_HZ
from geometry.angles import wrap_2pi
from guidance.los import leg_geometry

# stream groups of REQUEST_DATA_STREAM (MAV_DATA_STREAM ids) and the messages in each (ArduPilot's grouping)
GROUPS: dict[str, tuple[int, tuple[str, ...]]] = {
    "extended_status": (2, ("SYS_STATUS", "MISSION_CURRENT", "NAV_CONTROLLER_OUTPUT", "SYSTEM_TIME")),
    "position": (6, ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT")),
    "extra1": (10, ("ATTITUDE",)),
    "extra2": (11, ("VFR_HUD",)),
    "rc_channels": (3, ("SERVO_OUTPUT_RAW",)),
    "raw_controller": (4, ("NAMED_VALUE_FLOAT",)),
}
STREAM_IDS = {sid: name for name, (sid, _m) in GROUPS.items()}
MSG_GROUP = {m: name for name, (_sid, msgs) in GROUPS.items() for m in msgs}
# message ids a ground station may ask for by SET_MESSAGE_INTERVAL / REQUEST_MESSAGE
MSG_IDS = {"HEARTBEAT": 0, "SYS_STATUS": 1, "ATTITUDE": 30, "LOCAL_POSITION_NED": 32, "GLOBAL_POSITION_INT": 33,
           "SERVO_OUTPUT_RAW": 36, "MISSION_CURRENT": 42, "NAV_CONTROLLER_OUTPUT": 62, "VFR_HUD": 74,
           "NAMED_VALUE_FLOAT": 251, "AUTOPILOT_VERSION": 148, "HOME_POSITION": 242, "SYSTEM_TIME": 2,
           "CURRENT_MODE": 436, "AVAILABLE_MODES_MONITOR": 437, "COMPONENT_METADATA": 397}
# sent on request and on their own schedule only (SET_MESSAGE_INTERVAL refuses them)
NOT_STREAMABLE = frozenset({"AUTOPILOT_VERSION", "HOME_POSITION", "HEARTBEAT", "CURRENT_MODE",
                            "AVAILABLE_MODES_MONITOR", "COMPONENT_METADATA"})
MSG_NAMES = {v: k for k, v in MSG_IDS.items()}
STREAMED = tuple(MSG_GROUP)

S = {  # MAV_SYS_STATUS bits
    "gyro": 1, "accel": 2, "mag": 4, "pressure": 8, "rate_ctl": 1024, "att_ctl": 2048, "yaw_ctl": 4096,
    "z_ctl": 8192, "xy_ctl": 16384, "motors": 32768, "geofence": 1 << 20, "ahrs": 1 << 21, "logging": 1 << 24,
}
MAV_STATE_BOOT, MAV_STATE_STANDBY, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL = 1, 3, 4, 5
FIN_PWM_US = 500.0  # SERVO_OUTPUT_RAW: 1500 us +- this for a fin at +- its limit


@dataclass
class LinkStreams:
    """Per-link telemetry schedule: group rates (REQUEST_DATA_STREAM) and explicit per-message intervals
    (SET_MESSAGE_INTERVAL), which an old-style stream request does not clobber."""

    group_hz: dict[str, float]
    explicit_s: dict[str, float] = field(default_factory=dict)  # message -> interval (inf = off)
    next_due: dict[str, float] = field(default_factory=dict)

    def interval_s(self, msg: str) -> float:
        if msg in self.explicit_s:
            return self.explicit_s[msg]
        hz = self.group_hz.get(MSG_GROUP.get(msg, ""), 0.0)
        return 1.0 / hz if hz > 0 else math.inf

    def request_stream(self, stream_id: int, rate_hz: float, start: bool) -> bool:
        """REQUEST_DATA_STREAM: a group (0: all) at rate_hz, at most MAX_STREAM_HZ (the request's field is up to
        65535 Hz); stop, a rate <= 0 or NaN turns it off."""
        names = list(GROUPS) if stream_id == 0 else ([STREAM_IDS[stream_id]] if stream_id in STREAM_IDS else [])
        for n in names:
            self.group_hz[n] = min(rate_hz, MAX_STREAM_HZ) if start and rate_hz > 0 else 0.0
            for m in GROUPS[n][1]:
                self.next_due.pop(m, None)
        return bool(names)

    def set_interval(self, msg: str, interval_us: float, default_s: float) -> None:
        """interval_us: -1 off, 0 the default rate, else the interval."""
        if interval_us < 0:
            self.explicit_s[msg] = math.inf
        elif interval_us == 0:
            self.explicit_s.pop(msg, None)
            if default_s != self.interval_s(msg):
                self.explicit_s[msg] = default_s
        else:
            self.explicit_s[msg] = max(interval_us * 1e-6, 1.0 / MAX_STREAM_HZ)
        self.next_due.pop(msg, None)

    def due(self, now: float) -> list[str]:
        out = []
        for m in STREAMED:
            iv = self.interval_s(m)
            if iv == math.inf:
                continue
            nd = self.next_due.get(m)
            if nd is None or now >= nd:
                out.append(m)
                # keep the phase (no drift), but never schedule into the past after a pause
                self.next_due[m] = now + iv if nd is None or now - nd > iv else nd + iv
        return out


@dataclass(frozen=True)
class Origin:
    lat_deg: float
    lon_deg: float


def _ms(t: float | None) -> int:
    return 0 if t is None else int(max(0.0, t) * 1000.0) & 0xFFFFFFFF




class Builders:
    """Message fields from the autopilot's public state (`ap` is an autopilot.core.Autopilot; read-only)."""

    def __init__(self, ap: Any, origin: Origin, fin_max_rad: float, rpm_max: float) -> None:
        self.ap = ap
        self.origin = origin
        self.fin_max = fin_max_rad
        self.rpm_max = rpm_max

    # -- helpers ------------------------------------------------------------------------------------------
    def _nav(self) -> tuple[np.ndarray | None, np.ndarray]:
        ekf = self.ap.ekf
        if not ekf.initialised:
            return None, np.zeros(2)
        return np.asarray(ekf.position, dtype=float), np.asarray(ekf.ground_velocity, dtype=float)

    def system_status(self) -> int:
        ap = self.ap
        if ap.failsafes.active:
            return MAV_STATE_CRITICAL
        if ap.last_att is None:
            return MAV_STATE_BOOT
        return MAV_STATE_ACTIVE if ap.armed else MAV_STATE_STANDBY

    def heartbeat(self) -> tuple:
        ap = self.ap
        return (12, 0, base_mode(ap.armed), custom_mode(ap.mode), self.system_status())

    def leg(self) -> tuple[float, float, float]:
        """(bearing to the active waypoint rad, distance to it m, cross-track m) of the path being followed: an
        uploaded mission's waypoint leg in AUTO, else the homing or docking plan."""
        m = self.ap.mission
        pos, _v = self._nav()
        seq = self.ap.sequencer.active_leg() if self.ap.mode.value == "AUTO" else None
        path, los = seq if seq is not None else (getattr(m, "path", None), m.los_state)
        if pos is None or path is None or len(path) < 2:
            return math.nan, math.nan, 0.0
        k = min(los.leg, len(path) - 2)
        _alpha, _s, e, _l = leg_geometry(path, k, pos)
        d = path[k + 1] - pos
        return math.atan2(d[1], d[0]), float(np.hypot(*d)), float(e)

    # -- messages (argument tuples of the pymavlink <name>_encode methods) --------------------------------
    def sys_status(self, load_permille: int, comm_errors: int) -> tuple:
        ap = self.ap
        present = sum(S.values())
        fs = ap.failsafes.active
        health = present
        if ap.last_att is None:
            health &= ~(S["gyro"] | S["accel"] | S["mag"] | S["ahrs"])
        if ap.last_depth_m is None or "depth" in fs:
            health &= ~(S["pressure"] | S["z_ctl"])
        if not ap.ekf.initialised or "nav" in fs:
            health &= ~S["xy_ctl"]
        if "fin" in fs:
            health &= ~(S["motors"] | S["att_ctl"] | S["yaw_ctl"])
        return (present, present, health, load_permille, 0xFFFF, -1, -1, 0, min(comm_errors, 0xFFFF), 0, 0, 0, 0)

    def attitude(self) -> tuple | None:
        a = self.ap.last_att
        if a is None:
            return None
        return (_ms(self.ap.last_t), a.roll_rad, a.pitch_rad, a.yaw_rad, a.p_rad_s, a.q_rad_s, a.r_rad_s)

    def local_position_ned(self) -> tuple | None:
        pos, v = self._nav()
        if pos is None or self.ap.last_depth_m is None:
            return None
        return (_ms(self.ap.last_t), float(pos[0]), float(pos[1]), float(self.ap.last_depth_m),
                float(v[0]), float(v[1]), 0.0)

    def global_position_int(self) -> tuple | None:
        pos, v = self._nav()
        if pos is None or self.ap.last_depth_m is None or self.ap.last_att is None:
            return None
        lat, lon = ned_to_geodetic(float(pos[0]), float(pos[1]), self.origin.lat_deg, self.origin.lon_deg)
        alt_mm = int(round(-self.ap.last_depth_m * 1000.0))
        hdg = int(round(math.degrees(wrap_2pi(self.ap.last_att.yaw_rad)) * 100.0)) % 36000
        return (_ms(self.ap.last_t), int(round(lat * 1e7)), int(round(lon * 1e7)), alt_mm, alt_mm,
                int(round(v[0] * 100)), int(round(v[1] * 100)), 0, hdg)

    def vfr_hud(self) -> tuple | None:
        ap = self.ap
        if ap.last_att is None:
            return None
        _pos, v = self._nav()
        u = ap.u_water if ap.u_water is not None else 0.0
        hdg = int(round(math.degrees(wrap_2pi(ap.last_att.yaw_rad)))) % 360
        thr = int(round(100.0 * abs(ap.last_command[4]) / self.rpm_max))
        depth = ap.last_depth_m if ap.last_depth_m is not None else 0.0
        return (float(u), float(np.hypot(*v)), hdg, min(thr, 100), -float(depth), 0.0)

    def nav_controller_output(self) -> tuple | None:
        ap = self.ap
        if ap.last_att is None:
            return None
        bearing, dist, xte = self.leg()
        psi_d = ap.last_psi_d_rad
        nav_b = int(round(math.degrees(psi_d))) if math.isfinite(psi_d) else 0
        tgt_b = int(round(math.degrees(bearing))) if math.isfinite(bearing) else nav_b
        wp = int(min(round(dist), 65535)) if math.isfinite(dist) else 0
        alt_err = (ap.last_depth_m - ap.last_depth_d_m) if ap.last_depth_m is not None and \
            math.isfinite(ap.last_depth_d_m) else 0.0
        return (0.0, 0.0, nav_b, tgt_b, wp, float(alt_err), 0.0, float(xte))

    def servo_output_raw(self) -> tuple:
        c = self.ap.last_command
        pwm = [int(round(1500 + FIN_PWM_US * max(-1.0, min(1.0, f / self.fin_max)))) for f in c[:4]]
        pwm.append(int(round(1500 + FIN_PWM_US * max(-1.0, min(1.0, c[4] / self.rpm_max)))))
        t_us = int(max(0.0, self.ap.last_t or 0.0) * 1e6) & 0xFFFFFFFF
        return (t_us, 0, *pwm, 0, 0, 0)

    def named_values(self) -> list[tuple]:
        """Controller internals: the sliding surfaces, the SDRE gains (per state), the distance to the dock."""
        ap = self.ap
        t = _ms(ap.last_t)
        out: list[tuple] = []
        st = ap.last_steering
        if st is not None:
            out += [(t, b"SIG_HDG", float(st.sigma_heading)), (t, b"SIG_DEP", float(st.sigma_depth))]
        for tag, law in (("KH", ap.steering.heading), ("KD", ap.steering.depth)):
            gain = getattr(law, "last_gain", None)
            if gain is not None:
                out += [(t, f"{tag}{i}".encode(), float(g)) for i, g in enumerate(gain)]
        d = ap.dock.estimate(ap.last_t) if ap.last_t is not None else None
        pos, _v = self._nav()
        if d is not None and pos is not None:
            out.append((t, b"DOCK_DIST", float(np.hypot(*(pos - np.asarray(d.position_ned[:2]))))))
        return out

    def home_position(self) -> tuple:
        """Home is the dock (the mission's destination) once reported, before that the geodetic origin."""
        ap = self.ap
        d = ap.dock.estimate(ap.last_t) if ap.last_t is not None else None
        n, e, z = (float(d.position_ned[0]), float(d.position_ned[1]), float(d.position_ned[2])) if d else \
            (0.0, 0.0, 0.0)
        lat, lon = ned_to_geodetic(n, e, self.origin.lat_deg, self.origin.lon_deg)
        return (int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(-z * 1000)), n, e, z, (1.0, 0.0, 0.0, 0.0),
                0.0, 0.0, 0.0, int(max(0.0, ap.last_t or 0.0) * 1e6))
