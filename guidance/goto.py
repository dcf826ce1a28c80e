"""Go to a point and hold there, for an underactuated vehicle (GUIDED): a propeller and a rudder, no thruster
that pushes sideways, so it cannot hover, and it turns on a circle of some 20 m whatever its speed (the fin
force and the hull's inertia both scale with u^2). Pure: positions and velocities in, a heading and a speed out.

The transit asks for a velocity over ground towards the point with a braking-limited speed,
v(s) = min(v_max, sqrt(2 a s), k s) for s metres to go (the 5.4 t hull sheds speed at only ~0.02 m/s^2, and
astern thrust takes most of the rudder's authority: Healey's fin terms carry the propeller factor), and turns
it into what the vehicle can be told, a heading and a speed through the water, by removing the estimated
current: v_w = v_g - v_c, psi_d = atan2(v_w,e, v_w,n), u_d = |v_w|. A point inside the turning circle
cannot be reached by turning towards it (pure pursuit orbits it for ever): while the point is more than
`extend_deg` off the bow and closer than `extend_m`, the vehicle holds its heading and opens the distance,
then turns back.

Arrived (within the acceptance radius), the hold in still water is a drift: propeller stopped and fins neutral
(below steerage way the laws have nothing to act with), until the vehicle is `hold_radius_m` away, when the
transit starts again. In a current a drift leaves the point at the current's speed, so the hold there is a
weathervane (`station_keep`): the nose into the current, the speed through the water the current's own plus a
slow speed over ground back to the point, v_w = k (p_d - p) - c, so the vehicle comes to rest over the point.
That needs the current to a few cm/s at low speed: the filter's estimate (from the propeller map's speed
through the water, which misses the fin and cross-flow drag of a slow, turning hull and the propeller astern)
was 0.1-1 m/s off there, the DVL's own (bottom less water track, autopilot.nav.water_track) is not. The hold is
taken only heading near into the current, so the transit in a current ends running up the line through the
point along the current, joined down-current of it (`approach_aim`, `upstream_aim`); a vehicle that arrives
otherwise goes on, past the point and round."""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from geometry.angles import wrap_pi
from geometry.planar import Obstacle, segments_clearance
from guidance.hold import disc_clearance


@dataclass(frozen=True)
class GotoSettings:
    gain_1_s: float  # k: speed over ground asked for per metre to go, near the point
    decel_m_s2: float  # a: the braking the speed profile allows
    max_speed_m_s: float  # v_max: the cap (the cruise speed)
    min_speed_m_s: float  # steerage way: a smaller demand through the water is held at zero
    extend_m: float  # a point closer than this ...
    extend_rad: float  # ... and farther off the bow than this: hold the heading, open the distance


@dataclass(frozen=True)
class GotoCommand:
    psi_d_rad: float
    speed_m_s: float  # through the water; 0: propeller stopped
    distance_m: float


def speed_profile(to_go_m: float, s: GotoSettings) -> float:
    """Speed over ground for `to_go_m` metres to go (braking-limited, module docstring)."""
    x = max(0.0, to_go_m)
    return min(s.max_speed_m_s, math.sqrt(2.0 * s.decel_m_s2 * x), s.gain_1_s * x)




def goto(pos_ne: np.ndarray, target_ne: np.ndarray, psi_rad: float, current_ne: np.ndarray | None,
         psi_prev_rad: float, s: GotoSettings) -> GotoCommand:
    """The heading and speed through the water that take the vehicle at `pos_ne`, heading `psi_rad`, to
    `target_ne` (module docstring). `psi_prev_rad`: the heading to keep when the demand is too small to steer
    by."""
    d = np.asarray(target_ne, dtype=float) - np.asarray(pos_ne, dtype=float)
    dist = float(math.hypot(d[0], d[1]))
    bearing = math.atan2(d[1], d[0])
    if dist < s.extend_m and abs(wrap_pi(bearing - psi_rad)) > s.extend_rad:
        return GotoCommand(psi_prev_rad, speed_profile(s.extend_m, s), dist)
    v_g = d * (speed_profile(dist, s) / dist) if dist > 1e-9 else np.zeros(2)
    v_w = v_g - (np.zeros(2) if current_ne is None else np.asarray(current_ne, dtype=float))
    speed = float(math.hypot(v_w[0], v_w[1]))
    if speed < s.min_speed_m_s:
        return GotoCommand(psi_prev_rad, 0.0, dist)
    return GotoCommand(math.atan2(v_w[1], v_w[0]), min(speed, s.max_speed_m_s), dist)


@dataclass(frozen=True)
class StationSettings:
    gain_1_s: float  # k: speed over ground asked for per metre off the point ...
    max_ground_m_s: float  # ... at most this
    max_off_rad: float  # the heading at most this far off into the current
    min_speed_m_s: float  # through the water: steerage way
    max_speed_m_s: float


def station_keep(pos_ne: np.ndarray, target_ne: np.ndarray, current_ne: np.ndarray,
                 s: StationSettings) -> GotoCommand:
    """The weathervane hold in a current (module docstring): the heading and speed through the water that hold
    `target_ne` against `current_ne`: v_w = v_d - c with v_d = k (p_d - p) over ground. The heading stays
    within `max_off_rad` of heading into the current: a hull that turned beam-on at 0.2 m/s would need
    minutes and ~30 m to turn back; the speed is the demand's component along it. While that is faster than
    the current (the point ahead), it is at least steerage way; slower (the point behind, up-current of it),
    it is as asked, below steerage way if need be, so that the current carries the vehicle back: held at
    steerage way (0.15 m/s), a hold in a 0.11-0.15 m/s current crept up-current out of its circle. No
    integral term: at 0.2 m/s the heading answers in minutes, and one (k_i = k^2 / 4) made the hold swing
    1.4-5.8 m off where the proportional law alone stays within 4.3 m; an error of the current of dc leaves an
    offset dc / k."""
    e = np.asarray(target_ne, dtype=float) - np.asarray(pos_ne, dtype=float)
    dist = float(math.hypot(e[0], e[1]))
    v_d = e * s.gain_1_s
    n = float(math.hypot(v_d[0], v_d[1]))
    if n > s.max_ground_m_s:
        v_d *= s.max_ground_m_s / n
    c = np.asarray(current_ne, dtype=float)
    n_c = float(math.hypot(c[0], c[1]))
    v_w = v_d - c
    upstream = math.atan2(-c[1], -c[0])
    off = wrap_pi(math.atan2(v_w[1], v_w[0]) - upstream)
    psi_d = wrap_pi(upstream + min(s.max_off_rad, max(-s.max_off_rad, off)))
    along = float(v_w[0] * math.cos(psi_d) + v_w[1] * math.sin(psi_d))
    floor = s.min_speed_m_s if along >= n_c else 0.0
    return GotoCommand(psi_d, min(s.max_speed_m_s, max(floor, along)), dist)


def upstream_aim(pos_ne: np.ndarray, target_ne: np.ndarray, current_ne: np.ndarray, lookahead_m: float) -> np.ndarray:
    """The carrot on the approach line (`approach_aim`, which uses it only down-current of the point): on the
    line through the point along the current, `lookahead_m` up-current of the vehicle's projection on it and
    no farther up than the point itself, so within a lookahead of the point it is the point."""
    t = np.asarray(target_ne, dtype=float)
    c = np.asarray(current_ne, dtype=float)
    n = float(math.hypot(c[0], c[1]))
    if n <= 0.0:
        return t
    up = -c / n
    along = float((np.asarray(pos_ne, dtype=float) - t) @ up)  # negative: down-current of the point
    out: np.ndarray = t + up * min(0.0, along + lookahead_m)
    return out


def approach_aim(pos_ne: np.ndarray, target_ne: np.ndarray, current_ne: np.ndarray, lookahead_m: float,
                 stage_m: float, cone_rad: float, on_line: bool) -> tuple[np.ndarray, bool]:
    """Where the transit steers in a current, and whether the vehicle is on the approach line (`on_line`, the
    caller's latch). The weathervane hold is taken only heading near into the current, so the transit ends
    running up the line through the point along the current: on the line, the carrot of `upstream_aim`. The
    vehicle joins it inside a cone down-current of the point (half-angle `cone_rad`, at least stage_m / 2
    down), and leaves it only past the point up-current by `lookahead_m` / 4 without having arrived. Outside
    the cone, it steers for a staging point `stage_m` down-current of the point, and passes the point on the
    way without holding (heading down-current). Without the staging point, a vehicle up-current of the point
    or beside it steered straight for it, came down onto it with the current, braking and turning at full
    rudder, and was taken by the arrival gate half-way round: 45-50 deg off into the current, drifting off at
    0.1 m/s with hardly any speed through the water to turn by, it swung out to 8.4-8.9 m. (A staging point
    tried before failed for another reason: the carrot moved with the vehicle, so the turning-circle rule,
    meant for a fixed point, held the course for 250 s; on the line the caller lifts that rule, since a carrot
    on a line is line-of-sight guidance, which converges from any heading.)"""
    t = np.asarray(target_ne, dtype=float)
    c = np.asarray(current_ne, dtype=float)
    n = float(math.hypot(c[0], c[1]))
    if n <= 0.0:
        return t, False
    up = -c / n
    rel = np.asarray(pos_ne, dtype=float) - t
    along = float(rel @ up)  # negative: down-current of the point
    across = abs(float(rel[0] * up[1] - rel[1] * up[0]))
    if on_line:
        on_line = along <= 0.25 * lookahead_m
    else:
        on_line = along <= -0.5 * stage_m and across <= -along * math.tan(cone_rad)
    if on_line:
        return upstream_aim(pos_ne, t, c, lookahead_m), True
    out: np.ndarray = t - up * stage_m
    return out, False


def clear_approach(target_ne: np.ndarray, current_ne: np.ndarray, stage_m: float, cone_rad: float,
                   obstacles: Sequence[Obstacle], clearance_m: float, step_rad: float = math.radians(5.0),
                   keep: np.ndarray | None = None, keep_margin_rad: float = math.radians(10.0)
                   ) -> np.ndarray | None:
    """The direction (a unit vector, from the point outward) of `approach_aim`'s line that is clear of the chart:
    the current's own when the line from the point out to the staging point (`stage_m` down-current) keeps
    `clearance_m` from every obstacle, else the current's turned by the least angle (in `step_rad` steps, to
    starboard first at a tie) up to `cone_rad` that does; None when none does. A point just up-current of an
    obstacle had its staging point inside it (point (100, 70) in the default 0.2 m/s current towards 200 deg,
    40 m down-current: N 62 E 56, inside obstacle 0). The hold itself still heads into the current, so the
    caller keeps `cone_rad` within the arrival gate (GUID_STN_ARR): running up a line that far off the current,
    the hull, crabbed into it, heads no farther off than the line.

    `keep`, the direction chosen last, is kept, when the current's own line is not clear, while its line is
    clear and it is within cone_rad plus keep_margin_rad of the current: the current's estimate wanders by
    degrees, and at (105, 30), where only lines some 40 deg off the current are clear, the line chosen came and
    went with it, the transit's aim jumped between the staging point and the point, and sweep 1#2 wandered
    round the point for 450 s. (So a kept line may be up to keep_margin_rad beyond the arrival gate; kept only
    within the cone, 1#2 wandered again and never arrived; with the margin it arrived at 470 s and held.)"""
    c = np.asarray(current_ne, dtype=float)
    n = float(math.hypot(c[0], c[1]))
    if n <= 0.0:
        return None
    down = math.atan2(c[1], c[0])
    own: np.ndarray = c / n
    t0 = np.asarray(target_ne, dtype=float)
    if not obstacles or float(segments_clearance(t0[None], (t0 + stage_m * own)[None], obstacles)[0]) >= clearance_m:
        return own
    if keep is not None:
        off = abs(wrap_pi(math.atan2(keep[1], keep[0]) - down))
        if off <= cone_rad + keep_margin_rad and float(segments_clearance(
                t0[None], (t0 + stage_m * keep)[None], obstacles)[0]) >= clearance_m:
            return keep
    k = int(math.floor(cone_rad / step_rad + 1e-9))
    offs = np.array([0.0] + [s * i * step_rad for i in range(1, k + 1) for s in (1.0, -1.0)])
    dirs = np.column_stack((np.cos(down + offs), np.sin(down + offs)))
    clear = segments_clearance(np.repeat(t0[None, :], len(dirs), axis=0), t0 + stage_m * dirs, obstacles)
    ok = np.nonzero(clear >= clearance_m)[0]
    if not len(ok):
        return None
    out: np.ndarray = dirs[int(ok[0])]
    return out


def clear_turn(pos_ne: np.ndarray, psi_rad: float, psi_d_rad: float, radius_m: float,
               obstacles: Sequence[Obstacle], clearance_m: float) -> float:
    """The heading to ask for a turn from `psi_rad` onto `psi_d_rad` of more than 90 deg: the shorter way round
    (the heading reference's way) unless the disc it turns on (`radius_m`, tangent at the vehicle, as
    guidance.hold's) comes within `clearance_m` of an obstacle and the other way's keeps farther from them;
    then the long way, asked 90 deg at a time. Sent back to a point behind it, a vehicle at cruise speed turned
    the short way into the obstacle beside it (sweep variation 2#3, 20 s after the start)."""
    d = wrap_pi(psi_d_rad - psi_rad)
    if abs(d) <= 0.5 * math.pi or not obstacles:
        return psi_d_rad
    side = 1.0 if d > 0.0 else -1.0  # +1: to starboard (clockwise seen from above)

    def clearance(sd: float) -> float:
        a = psi_rad + sd * 0.5 * math.pi
        centre = np.array([pos_ne[0] + radius_m * math.cos(a), pos_ne[1] + radius_m * math.sin(a)])
        return disc_clearance(centre, radius_m, obstacles)

    short, long = clearance(side), clearance(-side)
    if short >= clearance_m or long <= short:
        return psi_d_rad
    return wrap_pi(psi_rad - side * 0.5 * math.pi)


def upstream_off_rad(psi_rad: float, current_ne: np.ndarray) -> float:
    """How far the heading `psi_rad` is off heading into the current (rad, in [0, pi])."""
    return abs(wrap_pi(psi_rad - math.atan2(-float(current_ne[1]), -float(current_ne[0]))))


def rpm_for_speed(speed_d_m_s: float, speed_m_s: float, surge: tuple[float, float, float], tau_s: float,
                  rpm_min: float, rpm_max: float) -> float:
    """Propeller speed that brings the speed through the water to `speed_d_m_s` with time constant `tau_s`, from
    the design model's surge equation (m - X_udot) u_dot = r2 cd0 (|k n| k n - |u| u) solved for n with
    u_dot = (u_d - u) / tau. `surge` = (m - X_udot, r2 cd0, k). Thrust goes with n |n|, so a linear rpm law
    brakes hardly at all (-240 rpm is 4 % of the cruise thrust): this one asks for full astern when the vehicle
    is fast (the 5.4 t hull coasts from 1.4 to 0.6 m/s in ~55 s on drag alone). Held in [rpm_min, rpm_max]."""
    m11, r2cd0, k = surge
    kn2 = abs(speed_m_s) * speed_m_s + m11 * (speed_d_m_s - speed_m_s) / (tau_s * r2cd0)
    rpm = math.copysign(math.sqrt(abs(kn2)), kn2) / k * 60.0 / (2.0 * math.pi)
    return float(min(rpm_max, max(rpm_min, rpm)))
