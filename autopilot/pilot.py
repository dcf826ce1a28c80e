"""A pilot's MANUAL_CONTROL sticks to fin and propeller commands (MANUAL mode), in ArduSub's conventions so that a
joystick set up for ArduSub in QGroundControl or MAVProxy flies this vehicle the way it expects:

- x (-1000..1000, forward positive): the propeller, full ahead to full astern;
- r (-1000..1000, yaw right positive): the rudder, full deflection at +-1000, turning the vehicle to starboard
  for r > 0 (heading increasing);
- z (0..1000, 500 neutral, up positive as ArduSub's throttle): the stern planes, z > 500 pitching the nose up
  so the vehicle climbs;
- y (lateral) has nothing to drive (no tunnel thrusters) and is ignored.

Which way a fin must go for a turn or a climb is read from the sign of the vehicle file's control derivatives
(Ndr, Mds), not assumed: the NPS AUV's Ndr < 0, so a starboard turn takes a negative rudder. Pure: no I/O."""
from __future__ import annotations

import math
from dataclasses import dataclass

INVALID = 32767  # MANUAL_CONTROL: INT16_MAX marks an axis the sender does not drive


@dataclass(frozen=True)
class PilotInput:
    x: int
    y: int
    z: int
    r: int


@dataclass(frozen=True)
class PilotMap:
    fin_max_rad: float
    rpm_max: float
    rudder_sign: float  # sign of Ndr: the sign of the yaw moment of a positive rudder
    stern_sign: float  # sign of Mds: the sign of the pitch moment of a positive stern plane

    @classmethod
    def from_vehicle(cls, vehicle) -> PilotMap:
        """From a configs.vehicle.VehicleConfig."""
        return cls(vehicle.fin_max_rad, vehicle.prop_max_rpm,
                   math.copysign(1.0, vehicle.hydro["Ndr"].value), math.copysign(1.0, vehicle.hydro["Mds"].value))


def _axis(v: int, lo: int, hi: int, centre: int) -> float:
    """An axis as -1..1 about its centre (an invalid or absent axis reads as centred)."""
    if v == INVALID:
        return 0.0
    v = min(hi, max(lo, int(v)))
    return (v - centre) / (hi - centre) if v >= centre else (v - centre) / (centre - lo)


def pilot_command(p: PilotInput, m: PilotMap) -> tuple[float, float, float, float, float]:
    """(rudder, stern, bow port, bow starboard, rpm) for the sticks (module docstring)."""
    yaw, climb, fwd = _axis(p.r, -1000, 1000, 0), _axis(p.z, 0, 1000, 500), _axis(p.x, -1000, 1000, 0)
    # a yaw moment of the sign of `yaw` (starboard positive) needs a rudder of sign yaw * sign(Ndr); a nose-up
    # pitch moment needs a stern plane of sign sign(Mds)
    rudder = yaw * m.rudder_sign * m.fin_max_rad
    stern = climb * m.stern_sign * m.fin_max_rad
    return (rudder, stern, 0.0, 0.0, fwd * m.rpm_max)
