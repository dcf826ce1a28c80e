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
3. Platform: the hull capsule touches the platform box ("platform"); not tested while the bow point is in
   front of the face (x < 0) within the inflated face, where only the face itself can be touched and the
   entry test of step 1 decides when the bow crosses.
4. Time: t >= time_limit_s: "time_limit".
Errors are reported with signs: lateral = dock-frame y of the bow (+ starboard), vertical = dock-frame z
(+ below the axis), heading error = wrap(psi - axis heading), pitch = theta. For failures other than an
entry they are the values at the deciding step. Once decided, `update` keeps returning the same result.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from configs.scenario import JudgeConfig, Scenario
from sitl.dock import DockPose
from sitl.sensors import wrap_pi
from sitl.vehicle.kinematics import rotation_body_to_ned

__all__ = ["JudgeResult", "DockingJudge", "segment_box_distance"]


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


def _point_box_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    return float(np.linalg.norm(np.maximum(0.0, np.maximum(lo - p, p - hi))))


def segment_box_distance(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Distance from segment ab to the axis-aligned box [lo, hi] (3-D): the distance to a convex set is
    convex along the segment, so a golden-section search finds its minimum (to ~1e-9 of the length)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    g = (math.sqrt(5.0) - 1.0) / 2.0
    s0, s1 = 0.0, 1.0
    f = lambda s: _point_box_distance(a + s * (b - a), lo, hi)  # noqa: E731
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
        self._box_lo = np.array([0.0, -0.5 * c.platform_width_m, -0.5 * c.platform_height_m])
        self._box_hi = np.array([c.platform_length_m, 0.5 * c.platform_width_m, 0.5 * c.platform_height_m])
        self._near_m = c.vehicle_length_m + c.hull_radius_m + float(np.linalg.norm(self._box_hi - self._box_lo))
        # bounding circles of the obstacles, for a cheap rejection before the exact test
        self._bounds = []
        for ob in c.obstacles:
            pts = np.array([ob.center]) if hasattr(ob, "center") else np.asarray(ob.vertices, dtype=float)
            ctr = pts.mean(axis=0)
            rad = float(getattr(ob, "radius_m", 0.0)) + float(np.max(np.hypot(*(pts - ctr).T)))
            self._bounds.append((float(ctr[0]), float(ctr[1]), rad + self._half_l + self._r))
        self._prev: tuple[float, np.ndarray] | None = None
        self.result: JudgeResult | None = None

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "DockingJudge":
        return cls(scenario.judge)

    def _result(self, docked: bool, reason: str, t: float, bow_d: np.ndarray, head: float, pitch: float,
                speed: float, gspeed: float, obstacle: int | None = None, detail: str = "") -> JudgeResult:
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

    def update(self, t: float, truth_state: np.ndarray, dock_pose: DockPose) -> JudgeResult | None:
        if self.result is not None:
            return self.result
        c = self.config
        x = np.asarray(truth_state, dtype=float)
        nu, eta = x[0:6], x[6:12]
        rot = rotation_body_to_ned(eta[3], eta[4], eta[5])
        half = rot[:, 0] * self._half_l
        pos = eta[0:3]
        bow, stern = pos + half, pos - half
        v_ned = rot @ nu[0:3]
        speed = float((v_ned - dock_pose.velocity_ned) @ dock_pose.axis_ned)
        gspeed = float(np.linalg.norm(v_ned))
        head = float(wrap_pi(eta[5] - dock_pose.heading_rad))
        pitch = float(wrap_pi(eta[4]))
        bow_d = dock_pose.to_dock(bow)
        prev, self._prev = self._prev, (float(t), bow_d)

        # 1. entry through the entrance plane
        if prev is not None and prev[1][0] < 0.0 <= bow_d[0]:
            tp, pd = prev
            s = -pd[0] / (bow_d[0] - pd[0])
            cross = pd + s * (bow_d - pd)
            cross[0] = 0.0
            if abs(cross[1]) <= self._face_y and abs(cross[2]) <= self._face_z:
                why = []
                if abs(cross[1]) > c.lateral_window_m:
                    why.append("lateral")
                if abs(cross[2]) > c.vertical_window_m:
                    why.append("vertical")
                if abs(head) > c.heading_tol_rad:
                    why.append("heading")
                if abs(pitch) > c.pitch_tol_rad:
                    why.append("pitch")
                if speed > c.speed_max_m_s:
                    why.append("too_fast")
                if speed < c.speed_min_m_s:
                    why.append("too_slow")
                t_cross = tp + s * (float(t) - tp)
                detail = (
                    f"entry at lateral {cross[1]:+.3f} m, vertical {cross[2]:+.3f} m,"
                    f" heading {math.degrees(head):+.2f} deg,"
                    f" pitch {math.degrees(pitch):+.2f} deg, speed {speed:.3f} m/s"
                )
                reason = "+".join(why) or "docked"
                return self._result(not why, reason, t_cross, cross, head, pitch, speed, gspeed, detail=detail)

        # 2. obstacles (vertical columns): the capsule projected horizontally
        for i, ob in enumerate(c.obstacles):
            cx, cy, reach = self._bounds[i]
            if math.hypot(pos[0] - cx, pos[1] - cy) > reach:
                continue
            if ob.segment_distance(stern, bow) < self._r:
                return self._result(False, "obstacle", t, bow_d, head, pitch, speed, gspeed, obstacle=i,
                                    detail=f"hull touches obstacle {i}")

        # 3. the platform body outside the entrance
        if float(np.linalg.norm(pos - dock_pose.position_ned)) < self._near_m:
            in_front = bow_d[0] < 0.0 and abs(bow_d[1]) <= self._face_y and abs(bow_d[2]) <= self._face_z
            if not in_front:
                stern_d = dock_pose.to_dock(stern)
                d = segment_box_distance(stern_d, bow_d, self._box_lo, self._box_hi)
                if d < self._r:
                    return self._result(False, "platform", t, bow_d, head, pitch, speed, gspeed,
                                        detail="hull touches the platform outside the entrance")

        # 4. time limit
        if t >= c.time_limit_s:
            return self._result(False, "time_limit", t, bow_d, head, pitch, speed, gspeed,
                                detail=f"undecided at {t:.2f} s (limit {c.time_limit_s:.2f} s)")
        return None
