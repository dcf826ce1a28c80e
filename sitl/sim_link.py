"""The simulator's MAVLink messages to the autopilot, built from sensor samples (never from truth):
ATTITUDE (AHRS), SCALED_PRESSURE (depth), AUV_DVL, AUV_LBL_RANGE, AUV_DOCK_BEACONS, AUV_DOCK_USBL, the start's
AUV_POSITION_FIX (first step only, when the scenario gives a prior), and last
HIL_SENSOR, whose time_usec is the step's simulated time: in lockstep the autopilot runs one tick on it.

`step_messages(mav, ...)` builds pymavlink message objects; `step_packets(link, ...)` the same messages as
finished packets (drivers.mavlink_link.packet_encoder: no message objects), one datagram's worth, byte for byte
what send_many(link, step_messages(link.mav, ...)) sends."""
from __future__ import annotations

import math
from typing import Any

from drivers.mavlink_link import packet_encoder
from sitl.world import Sensed

HIL_SENSOR_GYRO = 0b111 << 3  # fields_updated bits: xgyro, ygyro, zgyro
HIL_SENSOR_ABS_PRESSURE = 1 << 9


# the messages step_messages sends (their encoders are made before the first step: see prepare)
STEP_MESSAGES = ("attitude", "scaled_pressure", "auv_dvl", "auv_lbl_range", "auv_dock_beacons", "auv_dock_usbl",
                 "auv_position_fix", "auv_sim_status", "hil_sensor")


def prepare(link: Any) -> Any:
    """The link's packet encoder with the step messages' encoders generated now (not in the first steps)."""
    enc = packet_encoder(link)
    for name in STEP_MESSAGES:
        getattr(enc, f"{name}_encode")
    return enc


def usec(t_s: float) -> int:
    return int(round(t_s * 1e6))


def step_messages(mav: Any, s: Sensed, sound_speed_m_s: float, dock_id: int = 1,
                  status: tuple | None = None) -> list:
    """The messages of one step, HIL_SENSOR last; with status (the AUV_SIM_STATUS arguments) that message just
    before HIL_SENSOR. `mav` is anything with pymavlink's `<name>_encode` methods: link.mav gives message
    objects, a drivers.mavlink_link.PacketEncoder gives packed bytes."""
    t_us = usec(s.t_s)
    boot_ms = t_us // 1000
    out = []
    r = s.readings
    gyro = (0.0, 0.0, 0.0)
    fields = 0
    pressure = 0.0
    if r.ahrs is not None:
        a = r.ahrs
        out.append(mav.attitude_encode(boot_ms, a.roll_rad, a.pitch_rad, a.yaw_rad, a.p_rad_s, a.q_rad_s, a.r_rad_s))
        gyro = (a.p_rad_s, a.q_rad_s, a.r_rad_s)
        fields |= HIL_SENSOR_GYRO
    if r.depth is not None:
        pressure = r.depth.pressure_hpa
        out.append(mav.scaled_pressure_encode(boot_ms, pressure, 0.0, 1000))
        fields |= HIL_SENSOR_ABS_PRESSURE
    if r.dvl is not None:
        d = r.dvl
        vx, vy, vz = d.velocity_body_m_s
        out.append(mav.auv_dvl_encode(usec(d.time_s), vx, vy, vz, d.sigma_m_s, d.altitude_m, 0, int(d.valid)))
    if r.dvl_water is not None:
        d = r.dvl_water
        vx, vy, vz = d.velocity_body_m_s
        out.append(mav.auv_dvl_encode(usec(d.time_s), vx, vy, vz, d.sigma_m_s, d.altitude_m, 1, int(d.valid)))
    for rg in s.ranges:
        n, e, dd = rg.beacon_pos_ned
        out.append(mav.auv_lbl_range_encode(usec(rg.time_s), usec(rg.ping_time_s), rg.range_m, rg.sigma_m,
                                            n, e, dd, sound_speed_m_s, rg.beacon_id, 0))
    rep = s.dock.report
    if rep is not None:
        ids = [nid for nid, _ in rep.nodes][:4]
        pos = [p for _, p in rep.nodes][:4]
        pad = 4 - len(ids)
        out.append(mav.auv_dock_beacons_encode(
            usec(rep.measured_time_s),
            [p[0] for p in pos] + [math.nan] * pad, [p[1] for p in pos] + [math.nan] * pad,
            [p[2] for p in pos] + [math.nan] * pad,
            rep.position_ned[0], rep.position_ned[1], rep.position_ned[2], rep.heading_rad,
            rep.position_sigma_m, rep.heading_sigma_rad, ids + [0] * pad, len(ids), rep.docking_node_id, dock_id))
    u = s.dock.usbl
    if u is not None:
        out.append(mav.auv_dock_usbl_encode(usec(u.time_s), u.range_m, u.bearing_rad, u.elevation_rad,
                                            u.range_sigma_m, u.bearing_sigma_rad, u.elevation_sigma_rad, dock_id, 1,
                                            u.dock_heading_rad, u.dock_heading_sigma_rad))
    if s.position_fix is not None:
        n, e, sigma = s.position_fix
        out.append(mav.auv_position_fix_encode(t_us, n, e, sigma, 0))
    if status is not None:
        out.append(mav.auv_sim_status_encode(*status))
    out.append(mav.hil_sensor_encode(t_us, 0.0, 0.0, 0.0, gyro[0], gyro[1], gyro[2], 0.0, 0.0, 0.0, pressure, 0.0,
                                     0.0, 10.0, fields, 0))
    return out


def step_packets(link: Any, s: Sensed, sound_speed_m_s: float, dock_id: int = 1, status: tuple | None = None) -> bytes:
    """The step's messages packed back to back (one datagram), without pymavlink message objects."""
    return b"".join(step_messages(packet_encoder(link), s, sound_speed_m_s, dock_id, status))
