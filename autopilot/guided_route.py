"""GUIDED's way round the chart. The transit steers straight for the point it makes for (the point, or its
staging point down-current), and sent to a point behind an obstacle it ran into it (point (100, 70) from the
default start: obstacle 0 touched 54 s in; at N 90 E 100, 7 of 19 sweep cases touched). Once a second, when
that line, or the turn onto it at MIS_HOME_TURN_R, passes closer to the chart than the homing safety radius,
this plans a way round with homing's planner (guidance.homing.plan_home_from_pose, from the vehicle's pose, on
a grid over the box round the vehicle and the point grown by MIS_PLAN_MARGIN) and follows it by line of sight
(guidance.los, eq. 24, corners turned at MIS_HOME_TURN_R); on its last leg, a straight line clear of the
chart, the transit steers for the point again. As ArduPilot's object avoidance (Dijkstra round the fence)
does for GUIDED. With no turn from the pose onto a way round that keeps clear (or no start outside the
safety radius, or a planner that failed), the vehicle keeps clear of the chart and plans again every
MIS_REPLAN_S; when the planner finds no way to the point (none inside the box, or the point itself inside the
chart's inflation), the caller gives the point up. After a route, the line from its last leg is judged at half
the safety radius for the rest of the target (it grazes the radius it was planned at). The chart it is given
is the caller's: autopilot.core adds the platform, a keep-out round the dock estimate.

The planner runs on the autopilot's executor when it has one (the daemon's planner process: 30-60 ms a plan),
inside the tick otherwise (lockstep, tests). No I/O here: positions, the chart and time in, a step out."""
from __future__ import annotations

import math
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np

from geometry.planar import Obstacle, points_clearance, segment_clearance
from guidance.hold import clearance_needed, keep_clear_heading
from guidance.homing import HomingPlan, PotentialParams, Workspace, plan_home_from_pose, turn_arc
from guidance.los import LosParams, LosState, los_step


@dataclass(frozen=True)
class RouteSettings:
    """The homing planner's settings (configs/homing.toml, configs/autopilot.toml [mission]) and LoS's."""
    safety_radius_m: float
    resolution_m: float
    margin_m: float
    turn_radius_m: float
    potential: PotentialParams
    los: LosParams
    replan_s: float = 10.0  # MIS_REPLAN_S
    clear_lookahead_m: float = 40.0  # [mission] wait_lookahead_m: the course kept clear while there is no way round
    recheck_s: float = 1.0  # MIS_CLEAR_S: the straight line is checked this often while it is flown


class RouteStep(NamedTuple):
    """What the transit does this tick: 'direct' (steer for the point: the line is clear, or this is the route's
    last leg), 'route' (psi_d_rad along the route, to_go_m of it left to its end), 'clear' (keep clear of the
    chart: a plan is being made, or none could be turned onto from here and one is made again in MIS_REPLAN_S),
    or 'failed' (no way round to the point: `reason`)."""
    kind: Literal["direct", "route", "clear", "failed"]
    psi_d_rad: float = math.nan
    reason: str = ""
    to_go_m: float = math.nan


def line_blocked(pos_ne: np.ndarray, goal_ne: np.ndarray, obstacles: tuple[Obstacle, ...], clearance_m: float) -> bool:
    """Whether the straight line from the vehicle to the goal passes closer to the chart than `clearance_m`, or
    than the vehicle itself is when it is already closer (it is leaving an obstacle it passed: the line from
    there is no worse than where it is)."""
    if not obstacles:
        return False
    need = clearance_needed(pos_ne, obstacles, clearance_m)
    return segment_clearance(tuple(pos_ne.tolist()), tuple(goal_ne.tolist()), obstacles) < need


def turn_blocked(pos_ne: np.ndarray, psi_rad: float, goal_ne: np.ndarray, obstacles: tuple[Obstacle, ...],
                 radius_m: float, clearance_m: float) -> bool:
    """Whether the turn onto the goal's bearing, flown on a circle of radius_m (guidance.homing.turn_arc), and the
    line from its end to the goal pass closer to the chart than `clearance_m` (or than the vehicle already is).
    The line alone does not say it: heading away from the point between obstacles 0 and 3, going back from a
    hold 10 m off (sweep 2#2, point (90, 100)), the vehicle turned round through 5.5 m of obstacle 3 and then,
    turning 74 deg more onto a clear line, ran 24 m on into obstacle 0, 15 m ahead; the planner's start-pose
    arcs (plan_home_from_pose) choose a turn that keeps clear."""
    if not obstacles:
        return False
    turn = (math.atan2(goal_ne[1] - pos_ne[1], goal_ne[0] - pos_ne[0]) - psi_rad + math.pi) % (2.0 * math.pi) - math.pi
    arc, _ = turn_arc(tuple(pos_ne.tolist()), psi_rad, turn, radius_m, 0.25 * radius_m)
    need = clearance_needed(pos_ne, obstacles, clearance_m)
    end = tuple(arc[-1].tolist())
    return points_clearance(arc, obstacles) < need or segment_clearance(end, tuple(goal_ne.tolist()), obstacles) < need


class GuidedRoute:
    """One GUIDED target's route round the chart (reset with a new target or a new chart)."""

    def __init__(self) -> None:
        self.path: np.ndarray | None = None
        self.los = LosState()
        self.job: Future | None = None
        self.checked_s = -math.inf
        self.routed = False  # a route has been flown for this target: the line is then judged at half the radius
        self.retry_s = -math.inf  # no plan before this: the last found no clear turn, or no start off the chart
        self.said = ""  # why there is no way round from here, as last said (an event once, not at every retry)
        self.clear_psi = math.nan  # the heading kept meanwhile (keep_clear_heading, chosen once per wait)

    def step(self, t: float, pos_ne: np.ndarray, psi: float, goal_ne: np.ndarray, obstacles: tuple[Obstacle, ...],
             s: RouteSettings, planner: Any, events: list[str], plan_goal_ne: np.ndarray | None = None) -> RouteStep:
        """This tick's transit towards `goal_ne`, where the transit steers (see RouteStep); a route, when the line
        there is not clear, goes to `plan_goal_ne` (default: the goal): the staging point for a carrot on the
        approach line, which moves with the vehicle and is joined from anywhere in the cone down-current."""
        if self.job is not None:
            if not self.job.done():
                return RouteStep("clear", self.clear_psi)
            job, self.job = self.job, None
            try:
                plan = job.result()
            except Exception as exc:  # noqa: BLE001 - the planner's failure must not stop the vehicle's loop
                # says nothing of the point (the daemon's planner process broke): keep clear, plan again later
                self.retry_s = t + s.replan_s
                events.append(f"guided: the planner failed ({type(exc).__name__}: {exc}): keeping clear of the "
                              f"chart, planning again in {s.replan_s:.0f} s")
                return RouteStep("clear", self.clear_psi)
            return self._adopt(t, pos_ne, plan, s, events)
        if self.path is not None:
            return self._follow(t, pos_ne, s, events)
        if t < self.retry_s:
            return RouteStep("clear", self.clear_psi)
        if t - self.checked_s < s.recheck_s:
            return RouteStep("direct")
        self.checked_s = t
        # after a route the line from its last leg may graze the radius it was planned at: half of it then
        clearance = (0.5 if self.routed else 1.0) * s.safety_radius_m
        if not (line_blocked(pos_ne, goal_ne, obstacles, clearance)
                or turn_blocked(pos_ne, psi, goal_ne, obstacles, s.turn_radius_m, clearance)):
            self.said = ""
            return RouteStep("direct")
        goal = goal_ne if plan_goal_ne is None else plan_goal_ne
        lo = np.minimum(pos_ne, goal) - s.margin_m
        hi = np.maximum(pos_ne, goal) + s.margin_m
        ws = Workspace(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), s.resolution_m)
        # the planner frees a cell only beyond the radius plus half a cell's diagonal, so a goal the transit
        # accepts at just over the radius (a point at 10.0-10.2 m, a staging point on a line that keeps 10.07 m)
        # had no free cell and the point was given up: planned then at a radius that frees the goal's cell
        goal_clear = min((ob.distance(goal) for ob in obstacles), default=math.inf)
        safety = max(0.5 * s.safety_radius_m, min(s.safety_radius_m, goal_clear - 0.75 * s.resolution_m))
        args = (tuple(float(v) for v in pos_ne), psi, tuple(float(v) for v in goal), obstacles, ws,
                safety, s.potential, s.turn_radius_m)
        self.clear_psi = keep_clear_heading(pos_ne, psi, obstacles, s.turn_radius_m, s.clear_lookahead_m,
                                            s.safety_radius_m)
        if planner is None:
            return self._adopt(t, pos_ne, plan_home_from_pose(*args), s, events)
        self.job = planner.submit(plan_home_from_pose, *args)
        return RouteStep("clear", self.clear_psi)

    def _adopt(self, t: float, pos_ne: np.ndarray, plan: HomingPlan, s: RouteSettings,
               events: list[str]) -> RouteStep:
        if plan.found and plan.turn_feasible:
            self.path, self.los, self.routed, self.said = plan.waypoints, LosState(), True, ""
            events.append(f"guided: round the chart to the point, {len(plan.waypoints)} waypoints, "
                          f"{plan.length_m:.0f} m, clearance {plan.min_clearance_m:.1f} m")
            return self._follow(t, pos_ne, s, events)
        if plan.found or plan.reason.startswith("start"):
            # no turn from the pose onto the way keeps clear, or the vehicle is within the safety radius of the
            # chart (a hold that swung out, a turn round) and has no grid cell to start from; neither says
            # anything of the point. Keep clear of the chart (keep_clear_heading) and plan again later.
            # Flown on straight, going back from a hold 10 m off between obstacles 0 and 3 (sweep 2#2, point
            # (90, 100)), the vehicle turned round through 5.5 m of one and ran into the other
            self.retry_s = t + s.replan_s
            why = "no turn onto it keeps clear" if plan.found else "within the safety radius of the chart"
            if why != self.said:  # said once, not at every plan again
                events.append(f"guided: no way round the chart from here ({why}): keeping clear of it, planning "
                              f"again every {s.replan_s:.0f} s")
            self.said = why
            return RouteStep("clear", self.clear_psi)
        return RouteStep("failed", reason=plan.reason)

    def _follow(self, t: float, pos_ne: np.ndarray, s: RouteSettings, events: list[str]) -> RouteStep:
        """Along the route by LoS; handed back to the transit on its last leg (or at its end)."""
        assert self.path is not None  # only called with a route
        out, self.los = los_step(s.los, self.path, self.los, t, pos_ne, turn_radius_m=s.turn_radius_m)
        if not (out.done or out.leg >= len(self.path) - 2):
            legs = np.diff(self.path[out.leg + 1:], axis=0)
            return RouteStep("route", out.psi_d_rad, to_go_m=out.dist_to_wp_m + float(np.hypot(*legs.T).sum()))
        self.path, self.checked_s = None, t
        events.append("guided: round the chart, on the last leg to the point")
        return RouteStep("direct")
