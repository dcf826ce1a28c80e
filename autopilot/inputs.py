"""Sensor messages from the vehicle's MAVLink link, collected into one snapshot per tick. In lockstep the tick
is HIL_SENSOR (its time_usec is the tick's time); everything that arrived before it belongs to that tick."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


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


@dataclass
class Snapshot:
    """What one tick gets: the newest of each sensor, every range and report since the last tick."""

    t_s: float | None = None
    attitude: Attitude | None = None
    pressure_hpa: float | None = None
    dvl_body: tuple[float, float, float] | None = None  # valid samples only
    ranges: list[Range] = field(default_factory=list)
    dock_reports: list[DockReportMsg] = field(default_factory=list)
    usbl: list[UsblMsg] = field(default_factory=list)
    rejected: int = 0  # messages with values that make no sense (NaN where not allowed, ...)


class InputCollector:
    """Feed every received message; `tick_ready` is True once a HIL_SENSOR closed the current snapshot."""

    def __init__(self) -> None:
        self._cur = Snapshot()
        self.tick_ready = False
        self.last_attitude: Attitude | None = None
        self.last_pressure_hpa: float | None = None
        self.last_sensor_t: float | None = None  # the sensors' clock (HIL_SENSOR time_usec)

    def feed(self, m: Any) -> None:
        t = m.get_type()
        s = self._cur
        if t == "ATTITUDE":
            vals = (m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed)
            if all(v == v for v in vals):
                s.attitude = Attitude(*vals)
            else:
                s.rejected += 1
        elif t == "SCALED_PRESSURE":
            if m.press_abs == m.press_abs and m.press_abs > 0:
                s.pressure_hpa = m.press_abs
            else:
                s.rejected += 1
        elif t == "AUV_DVL":
            if m.valid and m.vx == m.vx and m.vy == m.vy and m.vz == m.vz:
                s.dvl_body = (m.vx, m.vy, m.vz)
        elif t == "AUV_LBL_RANGE":
            if m.range_m == m.range_m and m.range_m > 0 and m.sigma_m > 0:
                s.ranges.append(Range(m.beacon_id, m.range_m, m.sigma_m, (m.beacon_north, m.beacon_east, m.beacon_down),
                                      m.ping_time_usec * 1e-6, m.time_usec * 1e-6))
            else:
                s.rejected += 1
        elif t == "AUV_DOCK_BEACONS":
            n = min(int(m.count), 4)
            nodes = tuple((int(m.beacon_id[i]), (m.beacon_north[i], m.beacon_east[i], m.beacon_down[i]))
                          for i in range(n))
            if n >= 3 and all(v == v for _, p in nodes for v in p) and m.dock_heading_rad == m.dock_heading_rad:
                s.dock_reports.append(DockReportMsg(m.time_usec * 1e-6, (m.dock_north, m.dock_east, m.dock_down),
                                                    m.dock_heading_rad, nodes, int(m.docking_beacon_id),
                                                    m.position_sigma_m, m.heading_sigma_rad))
            else:
                s.rejected += 1
        elif t == "AUV_DOCK_USBL":
            if m.valid and m.range_m == m.range_m and m.range_m > 0:
                s.usbl.append(UsblMsg(m.time_usec * 1e-6, m.range_m, m.bearing_rad, m.elevation_rad, m.sigma_range_m,
                                      m.sigma_bearing_rad, m.sigma_elevation_rad))
        elif t == "HIL_SENSOR":
            s.t_s = self.last_sensor_t = m.time_usec * 1e-6
            self.tick_ready = True

    def take(self) -> Snapshot:
        """The snapshot of this tick; attitude and pressure carry over when no new sample came."""
        s = self._cur
        if s.attitude is None:
            s.attitude = self.last_attitude
        if s.pressure_hpa is None:
            s.pressure_hpa = self.last_pressure_hpa
        self.last_attitude, self.last_pressure_hpa = s.attitude, s.pressure_hpa
        self._cur = Snapshot()
        self.tick_ready = False
        return s
