"""Docking judge: decides, from simulator truth only, whether and how a run ended. Pure: no I/O, no clock.

Vehicle: the hull is a capsule of radius hull_radius_m around the segment from the stern to the bow,
stern/bow = position +- R(phi, theta, psi) [L/2, 0, 0] (L the vehicle length, 5.3 m for the NPS AUV); the
bow point is the nose.

Dock (the pose handed in each step): the entrance plane passes through the dock origin normal to the dock
axis; the platform body is the box 0 <= x <= platform_length, |y| <= width / 2, |z| <= height / 2 in the
dock frame (behind the entrance plane, centred on the axis at the dock's depth).

Decisions, in this order within a step:
1. Entry: the bow crosses the entrance plane from -x to +x (dock frame, the previous step's point taken in
   the previous step's dock frame, i.e. relative motion) at a point within the platform's face inflated by
   the hull radius (|y| <= W/2 + r, |z| <= H/2 + r; a crossing beside the platform is no event). The
   crossing point and time are interpolated linearly between the two steps. Docked when all hold:
   |lateral| <= lateral_window_m, |vertical| <= vertical_window_m, |heading - axis heading| <=
   heading_tol, |pitch| <= pitch_tol, speed_min <= speed <= speed_max, where speed is the vehicle's
   velocity over ground minus the dock's wander velocity, along the dock axis (for a fixed dock: the
   speed over ground along the axis). Otherwise a failure whose reason lists every violated condition,
   joined by '+': lateral, vertical, heading, pitch, too_fast, too_slow (e.g. "lateral" or
   "lateral+heading").
2. Obstacle: the hull capsule, projected horizontally, touches an obstacle (vertical columns): "obstacle".
3. Sea floor: the lower end of the hull capsule reaches the flat floor at water_depth_m (the DVL's water
   depth): "floor".
4. Platform: the hull capsule touches the platform box ("platform"); not tested while the bow point is in
   front of the face (x < 0) within the inflated face, where only the face itself can be touched and the
   entry test of step 1 decides when the bow crosses.
5. Time: t >= time_limit_s: "time_limit".
Errors are reported with signs: lateral = dock-frame y of the bow (+ starboard), vertical = dock-frame z
(+ below the axis), heading error = wrap(psi - axis heading), pitch = theta. For failures other than an
entry they are the values at the deciding step. Once decided, `update` keeps returning the same result.

Speed (once per 0.02 s step): plain floats, no numpy. A step computes the bow point in the dock frame (the
entry test is one comparison unless the bow crosses the plane); the errors and speeds are computed only
when a decision is made. Obstacles: the exact test runs only within an obstacle's bounding circle (inflated
by the half length and the hull radius, tested on the vehicle's position); the distance to the nearest
such circle is kept, so the circles are looked at again only once the vehicle has moved that far.
Platform: the exact capsule-box test runs only within a sphere around the dock origin that contains every
hull touching the box, and after a box-to-box bound (the segment's bounding box against the platform box)
cannot clear it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from configs.scenario import JudgeConfig, Scenario
from geometry.angles import wrap_pi
from sitl.dock import DockPose
from sitl.sensors import fast_frozen_init, state_list

__all__ = ["JudgeResult", "DockingJudge", "segment_box_distance"]



@fast_frozen_init
@dataclass(frozen=True)
class JudgeResult:
    docked: bool
    reason: str  # "docked", or the failure causes joined by '+'
    time_s: float  # the (interpolated) crossing time for an entry, else the deciding step's time
    lateral_err_m: float
    vertical_err_m: float
    heading_err_deg: float
    speed_m_s: float  # along the dock axis, relative to the dock
    pitch_err_deg: float = 0.0
    ground_speed_m_s: float = 0.0  # total speed over ground
    obstacle_index: int | None = None
    detail: str = ""


def _point_box_distance(px: float, py: float, pz: float, lo: tuple, hi: tuple) -> float:
    dx = lo[0] - px if px < lo[0] else (px - hi[0] if px > hi[0] else 0.0)
    dy = lo[1] - py if py < lo[1] else (py - hi[1] if py > hi[1] else 0.0)
    dz = lo[2] - pz if pz < lo[2] else (pz - hi[2] if pz > hi[2] else 0.0)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def _seg_box_lower_bound(a: tuple, b: tuple, lo: tuple, hi: tuple) -> float:
    """Distance between the segment's bounding box and the box: a lower bound of the segment's distance."""
    s = 0.0
    for k in range(3):
        smin, smax = (a[k], b[k]) if a[k] <= b[k] else (b[k], a[k])
        g = lo[k] - smax if smax < lo[k] else (smin - hi[k] if smin > hi[k] else 0.0)
        s += g * g
    return math.sqrt(s)


def segment_box_distance(a: object, b: object, lo: object, hi: object) -> float:
    """Distance from segment ab to the axis-aligned box [lo, hi] (3-D): the distance to a convex set is
    convex along the segment, so a golden-section search finds its minimum (to ~1e-9 of the length)."""
    ax, ay, az = (float(v) for v in a)  # type: ignore[attr-defined]
    bx, by, bz = (float(v) for v in b)  # type: ignore[attr-defined]
    lo_t = tuple(float(v) for v in lo)  # type: ignore[attr-defined]
    hi_t = tuple(float(v) for v in hi)  # type: ignore[attr-defined]
    ex, ey, ez = bx - ax, by - ay, bz - az
    g = (math.sqrt(5.0) - 1.0) / 2.0

    def f(s: float) -> float:
        return _point_box_distance(ax + s * ex, ay + s * ey, az + s * ez, lo_t, hi_t)

    s0, s1 = 0.0, 1.0
    x1, x2 = s1 - g * (s1 - s0), s0 + g * (s1 - s0)
    f1, f2 = f(x1), f(x2)
    for _ in range(45):
        if f1 <= f2:
            s1, x2, f2 = x2, x1, f1
            x1 = s1 - g * (s1 - s0)
            f1 = f(x1)
        else:
            s0, x1, f1 = x1, x2, f2
            x2 = s0 + g * (s1 - s0)
            f2 = f(x2)
    return min(f(0.0), f(1.0), f1, f2)


class DockingJudge:
    """`update(t, truth_state, dock_pose)` once per step -> None while undecided, else the JudgeResult."""

    def __init__(self, config: JudgeConfig) -> None:
        self.config = config
        c = config
        self._half_l = 0.5 * c.vehicle_length_m
        self._r = c.hull_radius_m
        self._face_y = 0.5 * c.platform_width_m + c.hull_radius_m
        self._face_z = 0.5 * c.platform_height_m + c.hull_radius_m
        self._box_lo = (0.0, -0.5 * c.platform_width_m, -0.5 * c.platform_height_m)
        self._box_hi = (c.platform_length_m, 0.5 * c.platform_width_m, 0.5 * c.platform_height_m)
        diag = math.dist(self._box_lo, self._box_hi)
        self._near_m = c.vehicle_length_m + c.hull_radius_m + diag
        self._near2 = self._near_m * self._near_m
        # bounding circles of the obstacles (inflated by the reach of the hull from the vehicle's position),
        # for a cheap rejection before the exact test
        self._bounds: list[tuple[float, float, float]] = []
        for ob in c.obstacles:
            pts = np.array([ob.center]) if hasattr(ob, "center") else np.asarray(ob.vertices, dtype=float)
            ctr = pts.mean(axis=0)
            rad = float(getattr(ob, "radius_m", 0.0)) + float(np.max(np.hypot(*(pts - ctr).T)))
            self._bounds.append((float(ctr[0]), float(ctr[1]), rad + self._half_l + self._r))
        # the vehicle is outside every bounding circle while within _clear_m of (_clear_n, _clear_e)
        self._clear_n = self._clear_e = 0.0
        self._clear2 = -1.0
        self._prev: tuple[float, float, float, float] | None = None
        self.result: JudgeResult | None = None

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> DockingJudge:
        return cls(scenario.judge)

    def _result(self, docked: bool, reason: str, t: float, bow_d: tuple, xs: list, pose: DockPose,
                obstacle: int | None = None, detail: str = "") -> JudgeResult:
        head, pitch, speed, gspeed = self._errors(xs, pose)
        self.result = JudgeResult(
            docked=docked,
            reason=reason,
            time_s=float(t),
            lateral_err_m=float(bow_d[1]),
            vertical_err_m=float(bow_d[2]),
            heading_err_deg=math.degrees(head),
            speed_m_s=float(speed),
            pitch_err_deg=math.degrees(pitch),
            ground_speed_m_s=float(gspeed),
            obstacle_index=obstacle,
            detail=detail,
        )
        return self.result

    @staticmethod
    def _errors(xs: list, pose: DockPose) -> tuple[float, float, float, float]:
        """Heading error, pitch, speed along the dock axis relative to the dock, speed over ground."""
        u, v, w = xs[0], xs[1], xs[2]
        phi, theta, psi = xs[9], xs[10], xs[11]
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        vn = cp * ct * u + (-sp * cf + cp * st * sf) * v + (sp * sf + cp * cf * st) * w
        ve = sp * ct * u + (cp * cf + sf * st * sp) * v + (-cp * sf + st * sp * cf) * w
        vd = -st * u + ct * sf * v + ct * cf * w
        h = pose.heading_rad
        speed = (vn - pose.north_rate_m_s) * math.cos(h) + (ve - pose.east_rate_m_s) * math.sin(h)
        gspeed = math.sqrt(vn * vn + ve * ve + vd * vd)
        head = wrap_pi(psi - h)
        pitch = wrap_pi(theta)
        return head, pitch, speed, gspeed

    def _obstacle_hit(self, n: float, e: float, stern: tuple, bow: tuple) -> int | None:
        """Index of the first obstacle the hull touches, else None (exact tests only within the bounding
        circles); refreshes the clear disc: the distance from (n, e) to the nearest circle, or none when
        (n, e) is inside one."""
        clear = math.inf
        hit = None
        for i, (cx, cy, reach) in enumerate(self._bounds):
            gap = math.hypot(n - cx, e - cy) - reach
            if gap > 0.0:
                clear = min(clear, gap)
                continue
            clear = 0.0
            if hit is None and self.config.obstacles[i].segment_distance(stern, bow) < self._r:
                hit = i
        self._clear_n, self._clear_e = n, e
        self._clear2 = clear * clear if clear > 0.0 else -1.0
        return hit

    def update(self, t: float, truth_state: np.ndarray, dock_pose: DockPose) -> JudgeResult | None:
        if self.result is not None:
            return self.result
        c = self.config
        t = float(t)
        xs = state_list(truth_state)
        n, e, d = xs[6], xs[7], xs[8]
        theta, psi = xs[10], xs[11]
        ct = math.cos(theta)
        hl = self._half_l
        hn, he, hd = math.cos(psi) * ct * hl, math.sin(psi) * ct * hl, -math.sin(theta) * hl
        bn, be, bdn = n + hn, e + he, d + hd
        pn, pe, pd = dock_pose.north_m, dock_pose.east_m, dock_pose.down_m
        ch, sh = math.cos(dock_pose.heading_rad), math.sin(dock_pose.heading_rad)
        rn, re = bn - pn, be - pe
        bx = ch * rn + sh * re
        by = ch * re - sh * rn
        bz = bdn - pd
        prev, self._prev = self._prev, (t, bx, by, bz)

        # 1. entry through the entrance plane
        if prev is not None and prev[1] < 0.0 <= bx:
            tp, px, py, pz = prev
            s = -px / (bx - px)
            cy, cz = py + s * (by - py), pz + s * (bz - pz)
            if abs(cy) <= self._face_y and abs(cz) <= self._face_z:
                head, pitch, speed, _ = self._errors(xs, dock_pose)
                why = []
                if abs(cy) > c.lateral_window_m:
                    why.append("lateral")
                if abs(cz) > c.vertical_window_m:
                    why.append("vertical")
                if abs(head) > c.heading_tol_rad:
                    why.append("heading")
                if abs(pitch) > c.pitch_tol_rad:
                    why.append("pitch")
                if speed > c.speed_max_m_s:
                    why.append("too_fast")
                if speed < c.speed_min_m_s:
                    why.append("too_slow")
                t_cross = tp + s * (t - tp)
                detail = (
                    f"entry at lateral {cy:+.3f} m, vertical {cz:+.3f} m,"
                    f" heading {math.degrees(head):+.2f} deg,"
                    f" pitch {math.degrees(pitch):+.2f} deg, speed {speed:.3f} m/s"
                )
                reason = "+".join(why) or "docked"
                return self._result(not why, reason, t_cross, (0.0, cy, cz), xs, dock_pose, detail=detail)

        # 2. obstacles (vertical columns): the capsule projected horizontally
        if self._bounds:
            dn, de = n - self._clear_n, e - self._clear_e
            if dn * dn + de * de >= self._clear2:
                i = self._obstacle_hit(n, e, (n - hn, e - he, d - hd), (bn, be, bdn))
                if i is not None:
                    return self._result(False, "obstacle", t, (bx, by, bz), xs, dock_pose, obstacle=i,
                                        detail=f"hull touches obstacle {i}")

        # 3. the sea floor: the lower of the two hull ends, plus the hull's radius
        if max(d - hd, bdn) + self._r >= c.water_depth_m:
            return self._result(False, "floor", t, (bx, by, bz), xs, dock_pose,
                                detail=f"hull touches the sea floor at {c.water_depth_m:.1f} m")

        # 4. the platform body outside the entrance
        qn, qe, qd = n - pn, e - pe, d - pd
        if qn * qn + qe * qe + qd * qd < self._near2:
            in_front = bx < 0.0 and abs(by) <= self._face_y and abs(bz) <= self._face_z
            if not in_front:
                sn, se = qn - hn, qe - he
                stern_d = (ch * sn + sh * se, ch * se - sh * sn, qd - hd)
                bow_d = (bx, by, bz)
                lo, hi = self._box_lo, self._box_hi
                if (_seg_box_lower_bound(stern_d, bow_d, lo, hi) < self._r
                        and segment_box_distance(stern_d, bow_d, lo, hi) < self._r):
                    return self._result(False, "platform", t, bow_d, xs, dock_pose,
                                        detail="hull touches the platform outside the entrance")

        # 5. time limit
        if t >= c.time_limit_s:
            return self._result(False, "time_limit", t, (bx, by, bz), xs, dock_pose,
                                detail=f"undecided at {t:.2f} s (limit {c.time_limit_s:.2f} s)")
        return None
