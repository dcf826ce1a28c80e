"""Sensor messages from the vehicle's MAVLink link, collected into one snapshot per tick. In lockstep the tick
is HIL_SENSOR (its time_usec is the tick's time); everything that arrived before it belongs to that tick."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

DVL_BOTTOM, DVL_WATER = 0, 1  # AUV_DVL_REFERENCE (configs/mavlink/auv.xml)


@dataclass(frozen=True)
class Attitude:
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    p_rad_s: float
    q_rad_s: float
    r_rad_s: float


@dataclass(frozen=True)
class Range:
    beacon_id: int
    range_m: float
    sigma_m: float
    beacon_ned: tuple[float, float, float]
    ping_time_s: float
    rx_time_s: float


@dataclass(frozen=True)
class DockReportMsg:
    time_s: float  # when the dock measured it
    position_ned: tuple[float, float, float]
    heading_rad: float
    nodes: tuple[tuple[int, tuple[float, float, float]], ...]
    docking_node_id: int
    position_sigma_m: float
    heading_sigma_rad: float


@dataclass(frozen=True)
class UsblMsg:
    time_s: float
    range_m: float
    bearing_rad: float
    elevation_rad: float
    sigma_range_m: float
    sigma_bearing_rad: float
    sigma_elevation_rad: float
    dock_heading_rad: float = 0.0  # the dock's compass at the fix
    sigma_dock_heading_rad: float = 0.0  # 0: no heading in the fix


@dataclass
class Snapshot:
    """What one tick gets: the newest of each sensor, every range and report since the last tick."""

    t_s: float | None = None
    attitude: Attitude | None = None
    pressure_hpa: float | None = None
    dvl_body: tuple[float, float, float] | None = None  # bottom track (over ground), valid samples only
    dvl_water_body: tuple[float, float, float] | None = None  # water track (through the water), valid only
    ranges: list[Range] = field(default_factory=list)
    dock_reports: list[DockReportMsg] = field(default_factory=list)
    usbl: list[UsblMsg] = field(default_factory=list)
    position_fixes: list[tuple[float, float, float, float]] = field(default_factory=list)  # (t, north, east, sigma)
    rejected: int = 0  # messages with values that make no sense (NaN where not allowed, ...)
    pressure_new: bool = False  # pressure_hpa is a new sample (not carried over from an earlier tick)
    attitude_new: bool = False  # attitude likewise


# the fields of each message type the collector reads, in the order its handlers take them (one source for the
# message-object path, feed, and the wire path, feed_fields with drivers.mavlink_link.FieldReader)
FIELDS: dict[str, tuple[str, ...]] = {
    "ATTITUDE": ("roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed"),
    "SCALED_PRESSURE": ("press_abs",),
    "AUV_DVL": ("valid", "vx", "vy", "vz", "reference"),
    "AUV_LBL_RANGE": ("range_m", "sigma_m", "beacon_id", "beacon_north", "beacon_east", "beacon_down",
                      "ping_time_usec", "time_usec"),
    "AUV_DOCK_BEACONS": ("count", "beacon_id", "beacon_north", "beacon_east", "beacon_down", "dock_heading_rad",
                         "time_usec", "dock_north", "dock_east", "dock_down", "docking_beacon_id",
                         "position_sigma_m", "heading_sigma_rad"),
    "AUV_DOCK_USBL": ("valid", "range_m", "time_usec", "bearing_rad", "elevation_rad", "sigma_range_m",
                      "sigma_bearing_rad", "sigma_elevation_rad", "dock_heading_rad", "sigma_dock_heading_rad"),
    "AUV_POSITION_FIX": ("time_usec", "north", "east", "sigma_m"),
    "HIL_SENSOR": ("time_usec",),
}


class InputCollector:
    """Feed every received message; `tick_ready` is True once a HIL_SENSOR closed the current snapshot.
    `feed(m)` takes a pymavlink message, `feed_fields(type, values)` the FIELDS of one (the same result)."""

    def __init__(self) -> None:
        self._cur = Snapshot()
        self.tick_ready = False
        self.last_attitude: Attitude | None = None
        self.last_pressure_hpa: float | None = None
        self.last_sensor_t: float | None = None  # the sensors' clock (HIL_SENSOR time_usec)
        self._handlers = {"ATTITUDE": self._attitude, "SCALED_PRESSURE": self._pressure, "AUV_DVL": self._dvl,
                          "AUV_LBL_RANGE": self._range, "AUV_DOCK_BEACONS": self._beacons,
                          "AUV_DOCK_USBL": self._usbl, "AUV_POSITION_FIX": self._position_fix,
                          "HIL_SENSOR": self._hil_sensor}

    def feed(self, m: Any) -> None:
        t = m.get_type()
        names = FIELDS.get(t)
        if names is not None:
            self._handlers[t](tuple(getattr(m, f) for f in names))

    def feed_fields(self, msg_type: str, values: tuple) -> None:
        """One message as its FIELDS[msg_type] values (other types are ignored)."""
        h = self._handlers.get(msg_type)
        if h is not None:
            h(values)

    def _attitude(self, vals: tuple) -> None:
        if all(v == v for v in vals):
            self._cur.attitude = Attitude(*vals)
        else:
            self._cur.rejected += 1

    def _pressure(self, vals: tuple) -> None:
        p = vals[0]
        if p == p and p > 0:
            self._cur.pressure_hpa = p
        else:
            self._cur.rejected += 1

    def _dvl(self, vals: tuple) -> None:
        """Bottom track (reference 0) is the velocity over ground, water track (1) through the water; a
        reference this autopilot does not know is rejected (taking it for bottom track would corrupt the
        filter's current)."""
        valid, vx, vy, vz, reference = vals
        if reference not in (DVL_BOTTOM, DVL_WATER):
            self._cur.rejected += 1
        elif valid and vx == vx and vy == vy and vz == vz:
            if reference == DVL_BOTTOM:
                self._cur.dvl_body = (vx, vy, vz)
            else:
                self._cur.dvl_water_body = (vx, vy, vz)

    def _range(self, vals: tuple) -> None:
        range_m, sigma_m, beacon_id, bn, be, bd, ping_us, t_us = vals
        if range_m == range_m and range_m > 0 and sigma_m > 0:
            self._cur.ranges.append(Range(beacon_id, range_m, sigma_m, (bn, be, bd), ping_us * 1e-6, t_us * 1e-6))
        else:
            self._cur.rejected += 1

    def _beacons(self, vals: tuple) -> None:
        count, ids, bn, be, bd, heading, t_us, dn, de, dd, docking_id, pos_sigma, heading_sigma = vals
        n = min(int(count), 4)
        nodes = tuple((int(ids[i]), (bn[i], be[i], bd[i])) for i in range(n))
        if n >= 3 and all(v == v for _, p in nodes for v in p) and heading == heading:
            self._cur.dock_reports.append(DockReportMsg(t_us * 1e-6, (dn, de, dd), heading, nodes, int(docking_id),
                                                        pos_sigma, heading_sigma))
        else:
            self._cur.rejected += 1

    def _usbl(self, vals: tuple) -> None:
        valid, range_m, t_us, bearing, elevation, s_range, s_bearing, s_elevation, heading, s_heading = vals
        if valid and range_m == range_m and range_m > 0:
            if not (math.isfinite(heading) and math.isfinite(s_heading) and 0.0 < s_heading < math.pi):
                heading, s_heading = 0.0, 0.0  # no usable heading: the fix without it
            self._cur.usbl.append(UsblMsg(t_us * 1e-6, range_m, bearing, elevation, s_range, s_bearing, s_elevation,
                                          heading, s_heading))

    def _position_fix(self, vals: tuple) -> None:
        t_us, north, east, sigma = vals
        if north == north and east == east and abs(north) < 1e7 and abs(east) < 1e7 and sigma > 0 and sigma < 1e4:
            self._cur.position_fixes.append((t_us * 1e-6, north, east, sigma))
        else:
            self._cur.rejected += 1

    def _hil_sensor(self, vals: tuple) -> None:
        self._cur.t_s = self.last_sensor_t = vals[0] * 1e-6
        self.tick_ready = True

    def take(self) -> Snapshot:
        """The snapshot of this tick; attitude and pressure carry over when no new sample came."""
        s = self._cur
        s.attitude_new = s.attitude is not None
        if s.attitude is None:
            s.attitude = self.last_attitude
        s.pressure_new = s.pressure_hpa is not None
        if s.pressure_hpa is None:
            s.pressure_hpa = self.last_pressure_hpa
        self.last_attitude, self.last_pressure_hpa = s.attitude, s.pressure_hpa
        self._cur = Snapshot()
        self.tick_ready = False
        return s
