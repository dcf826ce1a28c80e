"""The vehicle's hard turn, flown on the 6-DOF model: the track of a full-rudder turn from a straight run at
a given speed (after a reaction time flown straight), and the classic turning-circle figures (advance and
transfer when the course has turned 90 deg, tactical diameter at 180 deg of heading). Used by the sweep's start
rule (harness.variations): a start is drawn only where such a turn, to one side or the other, keeps a margin
from every obstacle.

For the NPS AUV at 1.5 m/s and 20 deg of rudder (tests/test_sea.py checks it): advance 23.7 m and transfer
16.9 m at 90 deg of course, tactical diameter 32.5 m, 42.8 s to turn 180 deg (the speed falls to 1.1 m/s).
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from configs.vehicle import VehicleConfig, load_vehicle
from sitl.vehicle.dynamics import SixDofModel, still_water


class TurningCircle(NamedTuple):
    advance_m: float  # forward travel when the course has changed by 90 deg (from the rudder order)
    transfer_m: float  # sideways travel then
    tactical_diameter_m: float  # sideways travel at 180 deg
    time_180_s: float


def hard_turn_track(cfg: VehicleConfig, speed_m_s: float, reaction_s: float = 0.0, turn_rad: float = math.pi,
                    dt_s: float = 0.05) -> np.ndarray:
    """(k, 2) body-frame positions (x forward, y to starboard, m) of the centre of gravity from the start: straight
    for reaction_s at speed_m_s, then full starboard rudder (the port turn is the mirror image, y -> -y) until the
    heading has changed by turn_rad. Still water, level at 10 m, the propeller at the speed's rpm."""
    m = SixDofModel(cfg)
    x = m.trim_state(speed_m_s, depth_m=10.0, psi_rad=0.0)
    rpm = cfg.propeller_rpm_for_speed(speed_m_s)
    x[16] = rpm
    env = still_water()
    pts = [(0.0, 0.0)]
    straight = np.array([0.0, 0.0, 0.0, 0.0, rpm])
    # positive rudder turns to port (-N): starboard is -fin_max
    hard = np.array([-cfg.fin_max_rad, 0.0, 0.0, 0.0, rpm])
    t = 0.0
    while t < reaction_s:
        x = m.step(x, straight, env, dt_s)
        t += dt_s
        pts.append((float(x[6]), float(x[7])))
    psi0 = float(x[11])
    while abs(float(x[11]) - psi0) < turn_rad and t < reaction_s + 600.0:
        x = m.step(x, hard, env, dt_s)
        t += dt_s
        pts.append((float(x[6]), float(x[7])))
    return np.array(pts)


@lru_cache(maxsize=16)
def _cached_track(vehicle_file: str, speed_m_s: float, reaction_s: float) -> np.ndarray:
    track = hard_turn_track(load_vehicle(vehicle_file), speed_m_s, reaction_s)
    track.flags.writeable = False
    return track


def cached_hard_turn_track(vehicle_file: str, speed_m_s: float, reaction_s: float) -> np.ndarray:
    """hard_turn_track of a vehicle file (the nominal vehicle), computed once per (file, speed, reaction)."""
    return _cached_track(str(vehicle_file), float(speed_m_s), float(reaction_s))


def turning_circle(cfg: VehicleConfig, speed_m_s: float) -> TurningCircle:
    """The turning-circle figures of a full-rudder turn from a straight run at speed_m_s."""
    dt = 0.05
    track = hard_turn_track(cfg, speed_m_s, 0.0, math.pi, dt)
    d = np.diff(track, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    i90 = int(np.argmax(np.abs(heading) >= 0.5 * math.pi)) + 1
    return TurningCircle(float(track[i90, 0]), float(abs(track[i90, 1])), float(abs(track[-1, 1])),
                         (len(track) - 1) * dt)
