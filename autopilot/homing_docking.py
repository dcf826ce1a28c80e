"""The homing-and-docking mission (paper section V) as a pure state machine: given the navigation solution and
the dock estimate at time t, it plans, replans and follows, and returns the heading, depth and propeller
set-points. Phases: WAIT_DOCK (no dock report yet: hold course) -> HOMING (grid potential-field plan to the
approach point in front of the dock, around the charted obstacles, then LoS) -> DOCKING (switched-weight
vector field over the dock's nodes, replanned as they move, LoS; final approach slowed to docking speed, depth
to the dock's) -> ARRIVED (the plan's end plane crossed)."""
from __future__ import annotations

import math
from concurrent.futures import Future
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, NamedTuple

import numpy as np

from autopilot.nav.dock_estimator import RelativeFixFilter, RelativeFixParams
from configs.autopilot import MissionConfig
from geometry.angles import wrap_pi
from geometry.planar import Circle, Obstacle, segments_clearance
from guidance.dubins import dubins_paths
from guidance.dubins import sample as dubins_sample
from guidance.homing import PotentialParams, Workspace, plan_home_from_pose
from guidance.los import LosParams, LosState, corner, los_repeat, los_step
from guidance.terminal import SetpointShaper, TerminalLaw, shape_setpoint, terminal_course
from guidance.vector_field import WeightSchedule, decimate, generate_docking_path

_LINE_CHECK_PERIOD_S = 1.0  # terminal homing's clear-line test, at most this often (0.8 m at the docking speed)


class Phase(str, Enum):
    WAIT_DOCK = "wait_dock"
    HOMING = "homing"
    DOCKING = "docking"
    BACKOFF = "backoff"  # an aborted approach: turning away from the dock's axis before homing again
    ARRIVED = "arrived"
    FAILED = "failed"


class DockEstimate(NamedTuple):
    position_ned: tuple[float, float, float]
    heading_rad: float  # the dock axis: the heading of a vehicle entering it
    nodes_ne: np.ndarray  # (n, 2) node positions, the docking node at dock_index
    dock_index: int
    time_s: float
    velocity_ne: tuple[float, float] = (0.0, 0.0)  # the dock origin's drift velocity
    heading_rate_rad_s: float = 0.0  # the rate of its axis heading


@dataclass(frozen=True)
class MissionSettings:
    """The mission's own settings (configs/autopilot.toml [mission]) and the guidance settings it plans with."""

    mission: MissionConfig
    homing_resolution_m: float
    safety_radius_m: float
    potential: PotentialParams
    schedule: WeightSchedule
    turn_radius_m: float
    path_step_s: float
    arrive_radius_m: float
    path_max_time_s: float
    capture_radius_m: float
    waypoint_spacing_m: float
    align_distance_m: float
    los: LosParams


@dataclass
class MissionOutput:
    psi_d_rad: float
    depth_d_m: float
    rpm: float
    phase: Phase
    xte_m: float = 0.0
    dist_to_dock_m: float = math.nan
    events: list[str] = field(default_factory=list)
    terminal: bool = False  # terminal homing steers (the heading loop may then run faster: MissionConfig)
    heading_rate_max_rad_s: float | None = None  # else: the heading reference's turn-rate limit for this phase
    psi_d_rate_rad_s: float = 0.0  # the rate of psi_d the path's curve asks for (fed forward to the reference)


class Mission:
    """One mission run; `step` is called every tick with the navigation solution.

    planner: None (the default, lockstep and tests) plans homing inside `step`, deterministic. An executor
    (`submit(fn, *args) -> Future`, e.g. the real-time daemon's one-process ProcessPoolExecutor) plans it in
    the background instead, so that the 30-60 ms of a plan do not hold up the control loop: the request is
    made at the tick that needs it, the plan adopted at the first tick after it is done (the vehicle holds its
    course, or keeps the plan in progress, meanwhile); a result that arrives after homing ended is dropped."""

    def __init__(self, settings: MissionSettings, obstacles: tuple, planner: Any = None,
                 speed_per_rpm_m_s: float | None = None) -> None:
        self.s = settings
        self.speed_per_rpm_m_s = speed_per_rpm_m_s  # the vehicle's propeller map u = k n; None: no terminal speed-up
        self.obstacles: tuple[Obstacle, ...] = tuple(obstacles)  # geometry.planar's, from the chart or the fence
        self.phase = Phase.WAIT_DOCK
        self.path: np.ndarray | None = None
        self.los_state = LosState()
        self.t_switch: float | None = None
        self.last_plan_t = -math.inf
        self.plan_dock_time = -math.inf
        self.plans = 0
        self.rel_fix = RelativeFixFilter(self._fix_params())
        self._wait_side = 0.0  # waiting for the dock: the side it turns to, away from a charted obstacle (0: none)
        self.current_lp: np.ndarray | None = None  # the estimated current, low-passed (terminal feed-forward)
        self._t_current: float | None = None
        self._fix_settings = settings
        self.homing_goal: np.ndarray | None = None  # the approach point the homing plan goes to
        self.homing_plan_t = -math.inf
        self.planner = planner
        self._homing_job: tuple[Future, np.ndarray] | None = None  # a background plan and its goal
        self._docking_path = False  # the path flown is a docking (vector-field or aligning) path, not homing's
        self._aligning = False  # the docking path flown is an aligning path (_plan_aligning), not the field's
        self._holding = False  # no clear docking path (the last approach, or at the approach point): holding clear
        self.approach = 1  # the approach to the entrance now flown (1 + aborted ones)
        self._backoff_side = 1.0  # +1: turning away to the axis' starboard side, -1: to port
        self._line_check = (-math.inf, True)  # terminal homing's clear line to the dock: (time tested, clear)
        self._terminal_taken = False  # terminal homing has taken over this approach (it keeps it to the entrance)
        self._give_up: str | None = None  # the last approach aborted (no terminal-homing fix): why, for the end
        self._law: tuple[MissionSettings, TerminalLaw] | None = None  # terminal homing's law, for these settings
        self._shaper: SetpointShaper | None = None  # terminal homing's set-point shaping (None: not terminal last tick)

    def terminal_law(self) -> TerminalLaw:
        """Terminal homing's law (guidance.terminal) from the settings in force (a parameter write replaces them)."""
        if self._law is None or self._law[0] is not self.s:
            m = self.s.mission
            self._law = (self.s, TerminalLaw(m.terminal_lookahead_min_m, m.terminal_lookahead_max_m,
                                             m.terminal_lookahead_gain, m.terminal_pursuit_margin_m,
                                             m.terminal_max_intercept_rad, m.terminal_predict_max_s,
                                             m.terminal_max_crab_rad))
        return self._law[1]

    def _fix_params(self) -> RelativeFixParams:
        m = self.s.mission
        return RelativeFixParams(m.terminal_fix_velocity_noise_m_s_sqrt_s, m.terminal_fix_bias_walk_m_s_sqrt_s,
                                 m.terminal_fix_initial_bias_sigma_m_s, m.terminal_fix_gate, m.terminal_fix_max_age_s,
                                 m.terminal_fix_sigma_floor_m, m.terminal_fix_coast_sigma_m)

    def _relative_fix(self, t: float, fixes, v_ground_ne: np.ndarray | None, measured: bool) -> np.ndarray | None:
        """The filtered vehicle-minus-dock position at t from this tick's terminal-homing fixes, dead-reckoned on
        the vehicle's ground velocity (`measured`: the DVL's bottom track, else the navigation filter's)."""
        if self._fix_settings is not self.s:  # new settings (a parameter write)
            self.rel_fix.params, self._fix_settings = self._fix_params(), self.s
        m = self.s.mission
        noise = m.terminal_fix_dvl_velocity_noise_m_s_sqrt_s if measured else m.terminal_fix_velocity_noise_m_s_sqrt_s
        f = self.rel_fix
        for t_fix, rel, cov in fixes:
            f.predict(t_fix, v_ground_ne, noise)
            f.update(t_fix, rel, cov)
        f.predict(t, v_ground_ne, noise)
        return f.position(t)

    def _relative_velocity_bias(self) -> np.ndarray | None:
        """The relative-fix filter's velocity bias while its fixes are fresh: the vehicle's velocity relative to
        the dock less the ground velocity it is dead-reckoned on, so minus the dock's drift (plus that
        velocity's own error)."""
        f = self.rel_fix
        if f.t is None or f.t_fix is None or f.t - f.t_fix > f.params.max_age_s:
            return None
        return f.x[2:4]

    def approach_point(self, dock: DockEstimate) -> np.ndarray:
        ax = np.array([math.cos(dock.heading_rad), math.sin(dock.heading_rad)])
        return np.array(dock.position_ned[:2]) - self.s.mission.approach_distance_m * ax

    def homing_rate_max(self) -> float | None:
        """The heading reference's turn-rate limit of the phases that turn like homing (homing, back-off, waiting
        for the dock); None: control.toml's."""
        rate = self.s.mission.homing_heading_ref_rate_max_rad_s
        return rate if rate > 0.0 else None

    def clear_course(self, pos_ne: np.ndarray, psi: float, extra: tuple = ()) -> float:
        """A heading that keeps clear, for a vehicle with nowhere to go (no dock report yet, a hold for a docking
        path, SURFACE): psi while the course ahead, wait_lookahead_m long, keeps the homing safety radius from
        every charted obstacle (and the `extra` keep-outs); else a turn to the side whose course is the clearer
        (kept until the course ahead is clear). With all of the first reports lost, a vehicle holding its course
        at cruise speed met the obstacle ahead 30 s after the start (sweep seed 15, acoustics #4 and #27,
        all #4)."""
        look = self.s.mission.wait_lookahead_m
        obstacles = (*self.obstacles, *extra)  # extra: keep-outs off the chart (the platform)
        if not obstacles or look <= 0.0:
            return psi
        p = np.asarray(pos_ne, dtype=float)[:2]

        def clearance(course: float) -> float:
            end = p + look * np.array([math.cos(course), math.sin(course)])
            return float(segments_clearance(p[None], end[None], obstacles)[0])

        if clearance(psi) >= self.s.safety_radius_m:
            self._wait_side = 0.0
            return psi
        if self._wait_side == 0.0:
            off = math.radians(30.0)
            self._wait_side = 1.0 if clearance(psi + off) >= clearance(psi - off) else -1.0
        return wrap_pi(psi + self._wait_side * 0.5 * math.pi)

    def _plan_homing(self, t: float, pos: np.ndarray, psi: float, dock: DockEstimate, events: list[str]) -> None:
        """Plan (or replan) homing from the vehicle's pose to the approach point: a first turn it can fly
        (plan_home_from_pose at homing_turn_radius_m). A failed first plan fails the mission; a failed replan
        keeps the plan in progress."""
        goal = self.approach_point(dock)
        lo = np.minimum(pos, goal) - self.s.mission.planning_margin_m
        hi = np.maximum(pos, goal) + self.s.mission.planning_margin_m
        ws = Workspace(lo[0], hi[0], lo[1], hi[1], self.s.homing_resolution_m)
        args = (tuple(pos), psi, tuple(goal), self.obstacles, ws, self.s.safety_radius_m, self.s.potential,
                self.s.mission.homing_turn_radius_m)
        self.plans += 1
        self.homing_plan_t = t
        if self.planner is None:
            self._adopt_homing(plan_home_from_pose(*args), goal, events)
        else:
            self._homing_job = (self.planner.submit(plan_home_from_pose, *args), goal)

    def _collect_homing(self, events: list[str]) -> None:
        """A background homing plan that is done: adopted while homing, else dropped; a planner that raised
        counts as a plan that found no path."""
        job = self._homing_job
        if job is None or not job[0].done():
            return
        self._homing_job = None
        if self.phase is not Phase.HOMING:
            return
        try:
            plan = job[0].result()
        except Exception as exc:  # noqa: BLE001 - the planner's failure must not stop the vehicle's loop
            events.append(f"homing: the planner failed ({type(exc).__name__}: {exc})")
            if self.path is None:
                self.phase = Phase.FAILED
            return
        self._adopt_homing(plan, job[1], events)

    def _adopt_homing(self, plan, goal: np.ndarray, events: list[str]) -> None:
        if not plan.found:
            if self.path is None:
                self.phase = Phase.FAILED
                events.append(f"homing: no path to the approach point ({plan.reason})")
            else:
                events.append(f"homing: no path to the moved approach point, keeping the plan ({plan.reason})")
            return
        if not plan.turn_feasible and self.path is not None:
            # the new plan's first leg needs a turn the vehicle cannot make from its pose without passing inside
            # the safety radius (it is near an obstacle, heading past it on the plan it flies): keep flying that
            # one, which it is on (sweep seed 2 plant #18 switched sides of obstacle 1 27 m from it and touched it)
            events.append("homing: the new plan cannot be turned onto from the pose, keeping the plan")
            return
        self.path = plan.waypoints
        self.homing_goal = goal
        self._docking_path = self._aligning = False
        self.los_state = LosState()
        events.append(f"homing: {len(plan.waypoints)} waypoints, {plan.length_m:.0f} m, clearance "
                      f"{plan.min_clearance_m:.1f} m")

    def _plan_docking(self, t: float, pos: np.ndarray, psi: float, speed: float, dock: DockEstimate,
                      events: list[str]) -> bool:
        """Plan (or replan) the docking path from the vehicle's pose: the vector field's (paper V.C), else, where
        that does not reach the dock or comes within the safety radius of a charted obstacle, an aligning path
        (_plan_aligning), also when a field path is in progress: a fresh aligning path for the dock as it is
        now did better than the last field plan kept (sweep seed 29 #10 docked at +0.9 deg against +8.2, 57 #10
        with no abort against one). Every replan tries the field first, so an aligning path is flown only until
        the field's reaches the dock (near the axis, heading in). False when neither is there (the plan in
        progress, if any, is kept)."""
        self.plans += 1
        self.last_plan_t, self.plan_dock_time = t, dock.time_s
        since = None if self.t_switch is None else t - self.t_switch
        path = generate_docking_path(tuple(pos), psi, dock.nodes_ne, self.s.schedule, dock.dock_index,
                                     dock.heading_rad, max(speed, 0.5), self.s.path_step_s, self.s.turn_radius_m,
                                     self.s.path_max_time_s, self.s.arrive_radius_m, t_since_switch_s=since,
                                     capture_radius_m=self.s.capture_radius_m)
        if not path.reached:
            if not self._aligning:
                events.append("docking: the field path does not reach the dock from here")
            return self._plan_aligning(pos, psi, dock, events)
        pts = decimate(path.points, self.s.waypoint_spacing_m)
        # the vector field knows the nodes, not the chart: a path that passes a charted obstacle closer than
        # the homing safety radius (a loop to turn round, say) is not flown
        if self.obstacles and len(pts) > 1:
            clear = float(segments_clearance(pts[:-1], pts[1:], self.obstacles).min())
            if clear < self.s.safety_radius_m:
                events.append(f"docking: the field path passes {clear:.1f} m from a charted obstacle")
                return self._plan_aligning(pos, psi, dock, events)
        if path.switch_index is not None and self.t_switch is None:
            self.t_switch = t + path.times[path.switch_index]  # when the plan reaches the valley
        if self._aligning:
            events.append("docking: the field path reaches the dock from here")
        self.path = pts
        self._docking_path, self._aligning = True, False
        self.los_state = LosState(y_int=self.los_state.y_int)
        return True

    def _plan_aligning(self, pos: np.ndarray, psi: float, dock: DockEstimate, events: list[str]) -> bool:
        """The docking path where the field's does not reach the dock: the shortest Dubins path at turn_radius_m
        (guidance.dubins) onto the dock's axis align_distance_m out, heading along it, then the axis to the
        docking node; of the six words, the shortest that keeps the safety radius from the chart, and from the
        platform until it is on the axis. False when none does (the plan in progress, if any, is kept).

        Cause: the field's unicycle, turning at most at turn_radius_m, is drawn to the docking node, and the
        capture's line of sight onto the axis shortens its lookahead to the dock; a path that comes into the
        capture circle far off the axis cannot make the turn it asks for, passes the dock and settles on a
        circle round it, never within arrive_radius_m (sweep seed 919 #0: 74 m off the axis 73 m out, heading
        14 deg off it, on a dock yawing +-22 deg; all three approaches, and the run timed out)."""
        s = self.s
        h = dock.heading_rad
        dock_xy = dock.nodes_ne[dock.dock_index]
        dx, dy = float(dock_xy[0]), float(dock_xy[1])
        goal = (dx - s.align_distance_m * math.cos(h), dy - s.align_distance_m * math.sin(h))
        platform = (Circle((dx, dy), s.safety_radius_m),)
        line = np.linspace(goal, (dx, dy), max(2, math.ceil(s.align_distance_m) + 1))  # the axis, 1 m apart
        for cand in dubins_paths((float(pos[0]), float(pos[1])), psi, goal, h, s.turn_radius_m):
            turn, _ = dubins_sample(cand, 1.0)
            if len(turn) > 1 and float(segments_clearance(turn[:-1], turn[1:], platform).min()) < s.safety_radius_m:
                continue
            pts = decimate(np.vstack([turn, line[1:]]), s.waypoint_spacing_m)
            if self.obstacles and float(segments_clearance(pts[:-1], pts[1:], self.obstacles).min()) \
                    < s.safety_radius_m:
                continue
            if not self._aligning:
                events.append(f"docking: an aligning path onto the axis {s.align_distance_m:.0f} m out instead "
                              f"({cand.word}, {cand.length_m + s.align_distance_m:.0f} m)")
            self.path = pts
            self._docking_path = self._aligning = True
            self.los_state = LosState(y_int=self.los_state.y_int)
            return True
        events.append("docking: no aligning path clear of the chart and the platform from here either; keeping "
                      "the last plan")
        return False

    @staticmethod
    def _relative_ne(pos_ne: np.ndarray, psi: float, dock: DockEstimate, rel_dock_ne: np.ndarray | None,
                     nose_offset_m: float) -> tuple[float, float, float, float]:
        """The navigation origin and the nose relative to the dock's origin, NE: (rx, ry, nx, ny); from the
        terminal-homing fix when given."""
        if rel_dock_ne is not None:
            rx, ry = float(rel_dock_ne[0]), float(rel_dock_ne[1])
        else:
            rx, ry = float(pos_ne[0]) - dock.position_ned[0], float(pos_ne[1]) - dock.position_ned[1]
        return rx, ry, rx + nose_offset_m * math.cos(psi), ry + nose_offset_m * math.sin(psi)

    def _relative_nose(self, pos_ne: np.ndarray, psi: float, dock: DockEstimate, rel_dock_ne: np.ndarray | None,
                       nose_offset_m: float) -> tuple[float, float]:
        """The nose in the dock frame of the current axis: (along, across), along < 0 in front of the entrance."""
        _, _, nx, ny = self._relative_ne(pos_ne, psi, dock, rel_dock_ne, nose_offset_m)
        ax, ay = math.cos(dock.heading_rad), math.sin(dock.heading_rad)
        return nx * ax + ny * ay, -nx * ay + ny * ax

    def _abort_reason(self, along: float, across: float, psi: float, dock: DockEstimate,
                      water_speed_m_s: float | None = None) -> str | None:
        """Why this approach should be given up (the nose outside the funnel between abort_check_distance_m and
        abort_commit_distance_m of the entrance plane), or None."""
        m = self.s.mission
        if self.approach >= m.max_approaches or not -m.abort_check_distance_m <= along <= -m.abort_commit_distance_m:
            return None
        if abs(across) > m.abort_lateral_m:
            return f"the nose {across:+.2f} m off the axis {-along:.1f} m out"
        if self._intercept_room_m(across, psi, dock, water_speed_m_s) > -along - m.abort_align_m:
            # even the largest intercept, turned onto from the heading it has, would not have it on the axis
            # abort_align_m before the entrance: it would come in across the axis, turning at the last moment
            # (sweep seed 1 acoustics #12: 39 m off 32 m out after a vector-field path that did not reach the dock,
            # entered at 23 deg and 0.9 m). The room is never less than the reach's |across| / tan(intercept);
            # the reach alone took the turn as made at once: unseen seeds 1259 plant
            # #1 (23.5 m off 40 m out heading 22 deg away from the axis: 48 m of room needed, 35 m left) and 1047
            # plant #37 (22.2 m off 39.8 m out, 9 deg away: 39 m needed) were flown on and entered at -27.6 deg,
            # 1.45 m off and -18 deg, 1.05 m off
            return (f"the nose {across:+.1f} m off the axis {-along:.1f} m out, heading "
                    f"{math.degrees(wrap_pi(psi - dock.heading_rad)):+.0f} deg: more than a "
                    f"{math.degrees(m.terminal_max_intercept_rad):.0f} deg intercept can take")
        err = wrap_pi(psi - dock.heading_rad)
        if abs(err) > m.abort_heading_rad:
            return f"heading {math.degrees(err):+.1f} deg off the axis {-along:.1f} m out"
        return None

    def _blind_reason(self, t: float, along: float) -> str | None:
        """At the commit point (the funnel window's last metre), an approach without a terminal-homing fix
        accepted within abort_fix_age_s (or none in this approach): why it is given up, or None. On the LBL and
        the dock's reports alone the entrance is missed (USBL off: lateral -0.64 m against the 0.5 m window,
        docs/faults.md), and a miss is the hull in the funnel's rim; so it is never flown blind, the last
        approach neither. Gaps of chance (1 Hz fixes within 50 m, up to a third lost or gated) are shorter."""
        m = self.s.mission
        if not -m.abort_commit_distance_m - 1.0 <= along <= -m.abort_commit_distance_m:
            return None
        t_fix = self.rel_fix.t_fix  # the filter starts afresh with each approach (_abort)
        if t_fix is None:
            return "no terminal-homing fix in this approach"
        if t - t_fix > m.abort_fix_age_s:
            return f"no terminal-homing fix for {t - t_fix:.0f} s"
        return None

    def _abort(self, why: str, across: float, events: list[str]) -> None:
        """Give up this approach: turn away from the axis on the side the vehicle is on, then home again (or,
        after the last approach, end the docking: _backoff)."""
        last = self.approach >= self.s.mission.max_approaches
        events.append(f"docking abort (approach {self.approach} of {self.s.mission.max_approaches}): {why} -> back off"
                      + (", then give up" if last else ""))
        if last:
            self._give_up = why
        self.approach += 1
        self._backoff_side = 1.0 if across >= 0.0 else -1.0
        self.phase = Phase.BACKOFF
        self.path = None
        self._docking_path = self._aligning = False
        self._terminal_taken = False
        self.t_switch = None
        self.rel_fix = RelativeFixFilter(self._fix_params())

    def _backoff(self, t: float, pos_ne: np.ndarray, psi: float, dock: DockEstimate, nose_offset_m: float,
                 events: list[str]) -> MissionOutput | None:
        """The back-off of an aborted approach: square to the axis, away on the vehicle's side, at docking speed,
        until backoff_lateral_m off the axis; then (None) homing again from there."""
        m = self.s.mission
        _, across = self._relative_nose(pos_ne, psi, dock, None, nose_offset_m)
        if abs(across) < m.backoff_lateral_m:
            away = dock.heading_rad + self._backoff_side * 0.5 * math.pi
            return MissionOutput(wrap_pi(away), dock.position_ned[2], m.docking_rpm, self.phase, events=events,
                                 heading_rate_max_rad_s=self.homing_rate_max())
        if self._give_up is not None:  # clear of the axis: the docking ends here (the mission fails: SURFACE)
            events.append(f"docking given up after {self.approach - 1} approaches: {self._give_up}")
            self.phase = Phase.FAILED
            return MissionOutput(psi, dock.position_ned[2], m.docking_rpm, self.phase, events=events)
        self.phase = Phase.HOMING
        events.append(f"approach {self.approach}: homing again to the approach point")
        self._plan_homing(t, pos_ne, psi, dock, events)
        return None

    def terminal_heading(self, pos_ne: np.ndarray, psi: float, dock: DockEstimate, rel_dock_ne: np.ndarray | None,
                         current_ne: np.ndarray | None, water_speed_m_s: float | None,
                         nose_offset_m: float) -> tuple[float, float] | None:
        """Terminal homing: (heading set-point, cross-track error of the nose) that bring the vehicle's nose onto
        the live dock axis, or None once the nose is past the entrance plane.

        The nose (nose_offset_m ahead of the navigation origin) is the point the judge of a docking looks at:
        steering the origin onto the axis while crabbing against a cross-flow would put the nose beside it. The
        nose's course relative to the dock frame is a line of sight onto the axis, chi = axis - atan(e / Delta),
        with the lookahead Delta = gain * (distance to go) held within [min, max]: never shorter than the heading
        loop can follow (a lookahead shrinking to a few metres makes the loop oscillate across the axis at the
        end), never so long that the correction comes too late. The heading that gives that course is
        chi - asin(w_perp / U), w the flow that carries the vehicle relative to the dock frame (the current,
        minus the dock's drift (_relative_flow), minus the motion of the turning axis at the vehicle,
        omega x r), U the speed through the water: so the dock's drift and yaw rate and the current are fed
        forward instead of being left to the cross-track error."""
        rx, ry, nx, ny = self._relative_ne(pos_ne, psi, dock, rel_dock_ne, nose_offset_m)
        flow = None if current_ne is None else self._relative_flow(dock, current_ne)
        return terminal_course(self.terminal_law(), nx, ny, rx, ry, dock.heading_rad, dock.heading_rate_rad_s, flow,
                               water_speed_m_s)

    def _shape(self, t: float, psi_d: float, shaper: SetpointShaper | None) -> float:
        """Terminal homing's heading set-point shaped (guidance.terminal.shape_setpoint: its once-a-second steps
        smoothed, its steady turning kept) from the last terminal tick's state; this tick's state kept."""
        m = self.s.mission
        out, self._shaper = shape_setpoint(shaper, t, psi_d, m.terminal_setpoint_tau_s, m.terminal_setpoint_rate_tau_s)
        return out

    def _relative_flow(self, dock: DockEstimate, current_ne: np.ndarray) -> tuple[float, float]:
        """The water's velocity relative to the dock's origin (north, east): the current less the dock's drift.
        The drift is the relative-fix filter's (minus its bias) while its fixes are fresh, weighted by
        terminal_bias_gain against the rate of the dock's reports (1: the filter's alone: the reports' rate,
        from 10 s reports with 0.3 m of noise, is 0.01-0.1 m/s off and steps at each report), else the
        reports'."""
        dn, de = float(dock.velocity_ne[0]), float(dock.velocity_ne[1])
        bias = self._relative_velocity_bias()
        if bias is not None:
            g = self.s.mission.terminal_bias_gain
            dn, de = (1.0 - g) * dn - g * float(bias[0]), (1.0 - g) * de - g * float(bias[1])
        return float(current_ne[0]) - dn, float(current_ne[1]) - de

    def terminal_rpm(self, dock: DockEstimate, current_ne: np.ndarray | None) -> float:
        """The propeller speed of terminal homing: terminal_rpm, raised where the flow across the dock's axis
        needs more crab than terminal_max_crab_deg at that speed (a crab of asin(w / U) needs
        U >= |w| / sin(max crab)), up to terminal_max_rpm. At the docking speed (1.0 m/s) the largest crab
        held 0.087 m/s of cross-flow (0.11 at terminal_rpm's 1.25 m/s); a fixed dock's 0.13-0.16 m/s left the
        vehicle drifting off the axis and crabbing and intercepting 10-12 deg off it at the entrance (sweep
        seeds 91 all #5, 129 fixed_dock #10, all #12). terminal_rpm above docking_rpm: a yawing dock's turning
        axis asks atan(omega r / U) of heading off it, and at 1.0 m/s a dock turning 0.6-0.85 deg/s left the
        heading 10-11 deg off at the entrance (sweep seeds 613 #25, 1151 #3, 223 #28; configs/autopilot.toml).
        Without the vehicle's propeller map (speed_per_rpm_m_s) or a current: terminal_rpm."""
        m = self.s.mission
        k = self.speed_per_rpm_m_s
        if k is None or k <= 0.0 or current_ne is None:
            return m.terminal_rpm
        wn, we = self._relative_flow(dock, current_ne)
        h = dock.heading_rad
        w_across = abs(-wn * math.sin(h) + we * math.cos(h))
        need = w_across / (math.sin(m.terminal_max_crab_rad) * k)
        return min(m.terminal_max_rpm, max(m.terminal_rpm, need))

    def step(self, t: float, pos_ne: np.ndarray, psi: float, speed: float, dock: DockEstimate | None,
             rel_dock_ne: np.ndarray | None = None, *, current_ne: np.ndarray | None = None,
             water_speed_m_s: float | None = None, nose_offset_m: float = 0.0, usbl_fixes=(),
             ground_velocity_ne: np.ndarray | None = None, ground_velocity_measured: bool = False,
             nose_heading_rad: float | None = None) -> MissionOutput:
        """rel_dock_ne: the vehicle relative to the dock from the terminal-homing sensor (fresher and free of
        the dock report's error), used in the terminal phase when given. usbl_fixes: this tick's fixes of that
        sensor as (time, relative NE, 2x2 covariance); with ground_velocity_ne (the vehicle's velocity over
        ground; ground_velocity_measured: the DVL's bottom track, not the navigation filter's) they are
        filtered (RelativeFixFilter) and the filtered position replaces rel_dock_ne while fresh. current_ne
        (the estimated current) and water_speed_m_s (the speed through the water) let terminal homing
        compensate the cross-flow; nose_offset_m: the nose ahead of the navigation origin (the point steered
        into the dock)."""
        s = self.s
        events: list[str] = []
        psi_nose = psi if nose_heading_rad is None else nose_heading_rad
        shaper, self._shaper = self._shaper, None  # kept only by a terminal tick (_shape): a break restarts it
        if current_ne is not None:
            current_ne = self._filter_current(t, current_ne)
        if ground_velocity_ne is not None:
            filtered = self._relative_fix(t, usbl_fixes, ground_velocity_ne, ground_velocity_measured)
            if filtered is not None:
                rel_dock_ne = filtered
        depth_d, rpm = s.mission.cruise_depth_m, s.mission.cruise_rpm
        if self._homing_job is not None:
            self._collect_homing(events)
        if self.phase is Phase.WAIT_DOCK:
            if dock is None:  # no dock report yet (lost ones): slow down and keep clear of the chart
                return MissionOutput(self.clear_course(pos_ne, psi), depth_d, s.mission.docking_rpm, self.phase,
                                     events=events, heading_rate_max_rad_s=self.homing_rate_max())
            self.phase = Phase.HOMING
            events.append("mode HOMING")
            self._plan_homing(t, pos_ne, psi, dock, events)
        if dock is not None and (self.phase is Phase.ARRIVED or (
                self.phase is Phase.DOCKING and math.hypot(float(pos_ne[0]) - dock.position_ned[0], float(pos_ne[1])
                                                           - dock.position_ned[1]) <= s.mission.terminal_distance_m)):
            along, across = self._relative_nose(pos_ne, psi, dock, rel_dock_ne, nose_offset_m)
            blind = self._blind_reason(t, along)
            why = self._abort_reason(along, across, psi, dock, water_speed_m_s) if blind is None else blind
            if why is not None:  # this approach would miss: back off (below), or already clear, home again
                self._abort(why, across, events)
        if self.phase is Phase.BACKOFF and dock is not None:
            back = self._backoff(t, pos_ne, psi, dock, nose_offset_m, events)
            if back is not None:
                return back
        if self.phase is Phase.ARRIVED and dock is not None:  # keep entering along the axis until told to stop
            term = self.terminal_heading(pos_ne, psi_nose, dock, rel_dock_ne, current_ne, water_speed_m_s,
                                         nose_offset_m)
            psi_t = self._shape(t, dock.heading_rad if term is None else term[0], shaper)
            return MissionOutput(psi_t, dock.position_ned[2], self.terminal_rpm(dock, current_ne), self.phase,
                                 events=events, terminal=True)
        if self.phase is Phase.FAILED or self.path is None:
            return MissionOutput(psi, depth_d, rpm, self.phase, events=events)
        if dock is None:  # no estimate of the dock (it is only ever None before the first report): keep clear
            return MissionOutput(self.clear_course(pos_ne, psi), depth_d, s.mission.docking_rpm, self.phase,
                                 events=events, heading_rate_max_rad_s=self.homing_rate_max())
        px, py = float(pos_ne[0]), float(pos_ne[1])
        dist_dock = float(np.hypot(px - dock.position_ned[0], py - dock.position_ned[1]))
        homing_out = None
        if self.phase is Phase.HOMING:
            homing_out, early = self._homing(t, pos_ne, psi, speed, dock, events)
            if early is not None:
                return early
        if self.phase is Phase.DOCKING and not self._docking_path:
            hold = self._hold_without_path(t, pos_ne, psi, speed, dock, events)
            if hold is not None:
                return hold
        elif (self.phase is Phase.DOCKING and dock.time_s > self.plan_dock_time
              and t - self.last_plan_t >= s.mission.replan_period_s):
            self._plan_docking(t, pos_ne, psi, speed, dock, events)  # the nodes moved: replan from here
        if self.phase is Phase.DOCKING:
            depth_d = dock.position_ned[2]
            if dist_dock <= s.mission.slow_down_distance_m:
                rpm = s.mission.docking_rpm
        if homing_out is not None:
            out, self.los_state = los_repeat(s.los, homing_out, self.los_state)
        else:
            out, self.los_state = los_step(s.los, self.path, self.los_state, t, pos_ne)
        psi_d, xte = out.psi_d_rad, out.xte_m
        terminal = (self.phase is Phase.DOCKING and dist_dock <= s.mission.terminal_distance_m
                    and self._line_to_dock_clear(t, pos_ne, dock)
                    and (self._terminal_taken or self._intercept_feasible(pos_ne, psi, dock, rel_dock_ne,
                                                                          nose_offset_m, water_speed_m_s)))
        self._terminal_taken = terminal
        if terminal:
            # terminal homing on the live dock estimate, however the dock has yawed since the last plan
            term = self.terminal_heading(pos_ne, psi_nose, dock, rel_dock_ne, current_ne, water_speed_m_s,
                                         nose_offset_m)
            psi_d, xte = (dock.heading_rad, 0.0) if term is None else term
            psi_d = self._shape(t, psi_d, shaper)
            rpm = max(rpm, self.terminal_rpm(dock, current_ne))
        if out.done and self.phase is Phase.DOCKING:
            self.phase = Phase.ARRIVED
            events.append("docking: end of the path reached")
        rate = self._path_turn_rate(out.leg, speed) if self._docking_path and not terminal else 0.0
        # a docking path flown at cruise speed (outside slow_down_distance_m) turns at homing's rate: at control.toml's
        # 3 deg/s the vehicle could not hold the field's 35 m loops over ground with a 0.3 m/s current behind it
        # (1.8 m/s: 2.9 deg/s), and the lag it built in the turn did not come back (sweep seed 613 nominal #26)
        cruising = self.phase is Phase.DOCKING and not terminal and dist_dock > s.mission.slow_down_distance_m
        return MissionOutput(psi_d, depth_d, rpm, self.phase, xte, dist_dock, events, terminal,
                             self.homing_rate_max() if self.phase is Phase.HOMING or cruising else None, rate)

    def _path_turn_rate(self, leg: int, speed_m_s: float) -> float:
        """The heading rate that following the docking path's curve at the active leg takes: the speed over ground
        times the curvature there (the turn from this leg to the next over this leg's length; the vector field's
        path is a polyline of ~10 m legs, its loops at turn_radius_m). Fed forward to the heading reference: its
        rate is otherwise omega (target - psi_ref), so a steady turn left the reference rate / omega behind the
        line of sight (16 deg at 2.5 deg/s and control.toml's 0.15 rad/s), and the vehicle ran 7-9 m outside the
        field's 35 m loop and touched an obstacle 10.7 m beyond it (sweep seed 613 nominal #26)."""
        c = None if self.path is None else corner(self.path, leg)
        if c is None or c[1] <= 1e-6:
            return 0.0
        return speed_m_s * c[0] / c[1]

    def _line_to_dock_clear(self, t: float, pos_ne: np.ndarray, dock: DockEstimate) -> bool:
        """Terminal homing steers straight for the axis and knows nothing of the chart: it takes over from the
        docking path (checked clear of it, _plan_docking) only while the line from the vehicle to the dock keeps
        the homing safety radius from every charted obstacle."""
        if not self.obstacles:
            return True
        if t - self._line_check[0] < _LINE_CHECK_PERIOD_S:  # the exact test costs a third of a tick
            return self._line_check[1]
        a = np.array([[float(pos_ne[0]), float(pos_ne[1])]])
        b = np.array([[dock.position_ned[0], dock.position_ned[1]]])
        clear = float(segments_clearance(a, b, self.obstacles)[0]) >= self.s.safety_radius_m
        self._line_check = (t, clear)
        return clear

    def _intercept_feasible(self, pos_ne: np.ndarray, psi: float, dock: DockEstimate, rel_dock_ne: np.ndarray | None,
                            nose_offset_m: float, water_speed_m_s: float | None) -> bool:
        """Terminal homing takes over from the docking path only where its largest intercept
        (terminal_max_intercept_deg) brings the nose onto the axis abort_align_m before the entrance (the funnel
        abort's test): sweep seed 57 #10 was 49 m off the axis 27 m out, 59 m from the dock, on a docking path that
        looped round onto the axis; terminal homing took it straight for the axis and it entered at -27 deg.

        A vehicle heading for the axis more steeply than that intercept (beta, from the axis towards it) takes
        over only with room to turn onto the axis: R (1 - cos beta) off it, R = U / r_max the radius at the
        terminal heading reference's rate limit (the line of sight eases the intercept as the axis nears, so the
        turn runs on down to the axis, not to the largest intercept). Taken over with less, the vehicle crossed
        the axis still turning: sweep seed 419 nominal #26, 28 m out, 16.6 m off, heading 94 deg off the axis
        (24.5 m of turn at 1 m/s and 2.5 deg/s; on the inner turn of a docking path that looped round twice),
        overshot 7.8 m the other side and entered at -37 deg, 2.2 m off; seed 57 #10, 28 m out, 23.1 m off,
        91 deg (23.3 m of turn), overshot 6.5 m and entered at +13 deg, 0.54 m off. Both now fly the path on
        and dock. (A vehicle heading away from the axis, crossing it, is taken over within the reach test alone:
        refusing it beyond the largest intercept docked sweep seed 1047 plant #37 but cost the USBL-outage
        fault test its second approach, the field's loop taking the vehicle 47 m off the axis 32 m out.)"""
        along, across = self._relative_nose(pos_ne, psi, dock, rel_dock_ne, nose_offset_m)
        if abs(across) > self._intercept_reach_m(along):
            return False
        m = self.s.mission
        beta = self._towards_axis_rad(across, psi, dock)
        if beta <= m.terminal_max_intercept_rad:
            return True
        radius = self._terminal_turn_radius_m(water_speed_m_s, m.docking_rpm)
        return abs(across) >= radius * (1.0 - math.cos(beta))

    @staticmethod
    def _towards_axis_rad(across: float, psi: float, dock: DockEstimate) -> float:
        """The heading's angle from the dock's axis towards it, for the nose `across` off it (< 0: heading away)."""
        return -math.copysign(1.0, across) * wrap_pi(psi - dock.heading_rad)

    def _terminal_turn_radius_m(self, water_speed_m_s: float | None, rpm: float) -> float:
        """R = U / r_max, the turn at the terminal heading reference's rate limit: U the speed through the water,
        or (none measured) the propeller map's at rpm; 0 without either."""
        m = self.s.mission
        u = water_speed_m_s if water_speed_m_s is not None and water_speed_m_s > 0.1 else rpm * (
            self.speed_per_rpm_m_s or 0.0)
        return u / m.terminal_heading_ref_rate_max_rad_s

    def _intercept_room_m(self, across: float, psi: float, dock: DockEstimate,
                          water_speed_m_s: float | None) -> float:
        """The distance along the axis the nose needs to reach it from |across| off, turning towards it at the
        terminal heading reference's rate limit (an arc of radius R = U / r_max) from its heading beta0 (from the
        axis, towards it: negative heading away) onto the largest intercept beta1 (terminal_max_intercept_deg),
        then straight: the arc gains R (cos beta0 - cos beta1) towards the axis in R (sin beta1 - sin beta0)
        along it (reaching the axis on the arc where cos beta = cos beta0 - |across| / R), the line the rest at
        1 / tan(beta1). A vehicle already steeper than the intercept, or without a speed (no propeller map):
        the line alone, as reach."""
        m = self.s.mission
        b1 = m.terminal_max_intercept_rad
        d = abs(across)
        b0 = self._towards_axis_rad(across, psi, dock)
        r = self._terminal_turn_radius_m(water_speed_m_s, m.terminal_rpm)
        if r <= 0.0 or b0 >= b1:
            return d / math.tan(b1)
        gain = r * (math.cos(b0) - math.cos(b1))
        if gain >= d:  # on the axis before the turn is done
            b = math.acos(max(-1.0, min(1.0, math.cos(b0) - d / r)))
            return r * (math.sin(b) - math.sin(b0))
        return r * (math.sin(b1) - math.sin(b0)) + (d - gain) / math.tan(b1)

    def _intercept_reach_m(self, along: float) -> float:
        """The farthest off the axis the nose can be, `along` from the entrance plane (< 0 in front of it), for the
        largest intercept (terminal_max_intercept_deg) to bring it onto the axis abort_align_m before the
        entrance."""
        m = self.s.mission
        return max(-along - m.abort_align_m, 0.0) * math.tan(m.terminal_max_intercept_rad)

    def _filter_current(self, t: float, current_ne: np.ndarray) -> np.ndarray:
        """A first-order low-pass of the current (the navigation filter's moves with the hull's sideslip in
        turns; the DVL's own carries its water track's noise)."""
        c = np.asarray(current_ne, dtype=float)[:2]
        if self.current_lp is None or self._t_current is None:
            self.current_lp = c.copy()
        else:
            a = min(1.0, max(0.0, t - self._t_current) / self.s.mission.terminal_current_filter_s)
            (c0, c1), (l0, l1) = c.tolist(), self.current_lp.tolist()
            self.current_lp = np.array((l0 + a * (c0 - l0), l1 + a * (c1 - l1)))
        self._t_current = t
        return self.current_lp

    def _homing(self, t: float, pos_ne: np.ndarray, psi: float, speed: float, dock: DockEstimate,
                events: list[str]) -> tuple[Any, MissionOutput | None]:
        """HOMING's step: replanned when the dock's approach point has moved, DOCKING at the approach point or
        the plan's end (home again when no docking path starts there). (The LoS step to repeat below, or None;
        the tick's output when it ends here.)"""
        s = self.s
        px, py = float(pos_ne[0]), float(pos_ne[1])
        goal = self.approach_point(dock)
        shift = s.mission.homing_replan_shift_m
        # the dock has yawed: its approach point moved; replanned while still farther from it than the
        # approach distance (closer, chasing a moving point would make the vehicle loop)
        gx, gy = goal.tolist()
        if (shift > 0.0 and self.homing_goal is not None and self._homing_job is None
                and float(np.hypot(gx - self.homing_goal[0], gy - self.homing_goal[1])) >= shift
                and t - self.homing_plan_t >= s.mission.replan_period_s
                and float(np.hypot(px - gx, py - gy)) > s.mission.approach_distance_m):
            self._plan_homing(t, pos_ne, psi, dock, events)
        near = float(np.hypot(px - gx, py - gy)) <= s.mission.approach_radius_m
        assert self.path is not None  # step() returns before this without a path
        # homing's corners are turned from their wheel-over point at the planner's turning radius (los_step)
        out, self.los_state = los_step(s.los, self.path, self.los_state, t, pos_ne,
                                       turn_radius_m=s.mission.homing_turn_radius_m)
        if near or out.done:
            self.phase = Phase.DOCKING
            events.append("mode DOCKING")
            if (not self._plan_docking(t, pos_ne, psi, speed, dock, events) and not near
                    and self.approach < s.mission.max_approaches):
                # no field path from where homing ended (the approach point moved since the plan): home
                # again to where it is now instead of entering along the axis from far off it. At the
                # approach point itself homing again would end at once: it holds and plans again instead
                # (below), keeping its approaches (sweep seed 29 #10 spent all three in 40 ms there, and on
                # the last one, which is flown whatever it predicts, ran into the platform's side)
                events.append(f"docking abort (approach {self.approach} of {s.mission.max_approaches}): "
                              "no docking path from here -> homing again to the approach point")
                self.approach += 1
                self.phase = Phase.HOMING
                self._plan_homing(t, pos_ne, psi, dock, events)
                return None, MissionOutput(psi, s.mission.cruise_depth_m, s.mission.cruise_rpm, self.phase,
                                           events=events)
            return None, None
        return out, None  # the step below is this one again (los_repeat)

    def _hold_without_path(self, t: float, pos_ne: np.ndarray, psi: float, speed: float, dock: DockEstimate,
                           events: list[str]) -> MissionOutput | None:
        """DOCKING without a docking path clear of the chart from here (the last approach, or at the approach
        point itself): the path in hand is homing's, whose end says nothing about the dock (seed 23 #9 declared
        arrival 100 m out and touched an obstacle on its way in). Hold clear of the chart at docking speed and
        plan again every replan period; None once there is a path."""
        s = self.s
        if t - self.last_plan_t >= s.mission.replan_period_s:
            self._plan_docking(t, pos_ne, psi, speed, dock, events)
        if not self._docking_path:
            if not self._holding:
                events.append("docking: no docking path clear of the chart from here; holding clear of it and "
                              "planning again")
            self._holding = True
            # the platform is not on the chart: a keep-out of the homing safety radius round the dock, so
            # that a hold at the approach point square to the axis (seed 29 #10) never runs into its side
            platform = Circle((float(dock.position_ned[0]), float(dock.position_ned[1])), s.safety_radius_m)
            return MissionOutput(self.clear_course(pos_ne, psi, (platform,)), s.mission.cruise_depth_m,
                                 s.mission.docking_rpm, self.phase, events=events,
                                 heading_rate_max_rad_s=self.homing_rate_max())
        self._holding = False
        return None
