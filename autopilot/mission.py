"""The homing-and-docking mission (paper section V) as a pure state machine: given the navigation solution and
the dock estimate at time t, it plans, replans and follows, and returns the heading, depth and propeller
set-points. Phases: WAIT_DOCK (no dock report yet: hold course) -> HOMING (grid potential-field plan to the
approach point in front of the dock, around the charted obstacles, then LoS) -> DOCKING (switched-weight
vector field over the dock's nodes, replanned as they move, LoS; final approach slowed to docking speed, depth
to the dock's) -> ARRIVED (the plan's end plane crossed)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from configs.autopilot import MissionConfig
from guidance.homing import Circle, Polygon, PotentialParams, Workspace, plan_home
from guidance.los import LosParams, LosState, los_step
from guidance.vector_field import WeightSchedule, decimate, generate_docking_path


_TERMINAL_MAX_RAD = math.radians(30.0)  # terminal homing: largest intercept angle onto the dock axis


class Phase(str, Enum):
    WAIT_DOCK = "wait_dock"
    HOMING = "homing"
    DOCKING = "docking"
    ARRIVED = "arrived"
    FAILED = "failed"


@dataclass(frozen=True)
class DockEstimate:
    position_ned: tuple[float, float, float]
    heading_rad: float  # the dock axis: the heading of a vehicle entering it
    nodes_ne: np.ndarray  # (n, 2) node positions, the docking node at dock_index
    dock_index: int
    time_s: float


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


class Mission:
    """One mission run; `step` is called every tick with the navigation solution."""

    def __init__(self, settings: MissionSettings, obstacles: tuple) -> None:
        self.s = settings
        self.obstacles = tuple(
            Circle(o.center, o.radius_m) if hasattr(o, "radius_m") else Polygon(tuple(o.vertices)) for o in obstacles)
        self.phase = Phase.WAIT_DOCK
        self.path: np.ndarray | None = None
        self.los_state = LosState()
        self.t_switch: float | None = None
        self.last_plan_t = -math.inf
        self.plan_dock_time = -math.inf
        self.plans = 0

    def approach_point(self, dock: DockEstimate) -> np.ndarray:
        ax = np.array([math.cos(dock.heading_rad), math.sin(dock.heading_rad)])
        return np.array(dock.position_ned[:2]) - self.s.mission.approach_distance_m * ax

    def _plan_homing(self, pos: np.ndarray, dock: DockEstimate, events: list[str]) -> None:
        goal = self.approach_point(dock)
        lo = np.minimum(pos, goal) - self.s.mission.planning_margin_m
        hi = np.maximum(pos, goal) + self.s.mission.planning_margin_m
        ws = Workspace(lo[0], hi[0], lo[1], hi[1], self.s.homing_resolution_m)
        plan = plan_home(tuple(pos), tuple(goal), self.obstacles, ws, self.s.safety_radius_m, self.s.potential)
        self.plans += 1
        if not plan.found:
            self.phase = Phase.FAILED
            events.append(f"homing: no path to the approach point ({plan.reason})")
            return
        self.path = plan.waypoints
        self.los_state = LosState()
        events.append(f"homing: {len(plan.waypoints)} waypoints, {plan.length_m:.0f} m, clearance "
                      f"{plan.min_clearance_m:.1f} m")

    def _plan_docking(self, t: float, pos: np.ndarray, psi: float, speed: float, dock: DockEstimate,
                      events: list[str]) -> None:
        since = None if self.t_switch is None else t - self.t_switch
        path = generate_docking_path(tuple(pos), psi, dock.nodes_ne, self.s.schedule, dock.dock_index,
                                     dock.heading_rad, max(speed, 0.5), self.s.path_step_s, self.s.turn_radius_m,
                                     self.s.path_max_time_s, self.s.arrive_radius_m, t_since_switch_s=since,
                                     capture_radius_m=self.s.capture_radius_m)
        self.plans += 1
        self.last_plan_t, self.plan_dock_time = t, dock.time_s
        if not path.reached:
            events.append("docking: the field path does not reach the dock from here; keeping the last plan")
            return
        if path.switch_index is not None and self.t_switch is None:
            self.t_switch = t + path.times[path.switch_index]  # when the plan reaches the valley
        self.path = decimate(path.points, self.s.waypoint_spacing_m)
        self.los_state = LosState(y_int=self.los_state.y_int)

    def step(self, t: float, pos_ne: np.ndarray, psi: float, speed: float, dock: DockEstimate | None,
             rel_dock_ne: np.ndarray | None = None) -> MissionOutput:
        """rel_dock_ne: the vehicle relative to the dock from the terminal-homing sensor (fresher and free of
        the dock report's error), used in the terminal phase when given."""
        s = self.s
        events: list[str] = []
        depth_d, rpm = s.mission.cruise_depth_m, s.mission.cruise_rpm
        if self.phase is Phase.WAIT_DOCK:
            if dock is None:
                return MissionOutput(psi, depth_d, rpm, self.phase, events=events)
            self.phase = Phase.HOMING
            events.append("mode HOMING")
            self._plan_homing(pos_ne, dock, events)
        if self.phase is Phase.ARRIVED and dock is not None:  # keep entering along the axis until told to stop
            return MissionOutput(dock.heading_rad, dock.position_ned[2], s.mission.docking_rpm, self.phase,
                                 events=events)
        if self.phase is Phase.FAILED or self.path is None:
            return MissionOutput(psi, depth_d, rpm, self.phase, events=events)
        dist_dock = float(np.hypot(*(pos_ne - np.array(dock.position_ned[:2])))) if dock is not None else math.nan
        if self.phase is Phase.HOMING:
            goal = self.approach_point(dock)
            near = float(np.hypot(*(pos_ne - goal))) <= s.mission.approach_radius_m
            out, self.los_state = los_step(s.los, self.path, self.los_state, t, pos_ne)
            if near or out.done:
                self.phase = Phase.DOCKING
                events.append("mode DOCKING")
                self._plan_docking(t, pos_ne, psi, speed, dock, events)
        if self.phase is Phase.DOCKING:
            if dock.time_s > self.plan_dock_time and t - self.last_plan_t >= s.mission.replan_period_s:
                self._plan_docking(t, pos_ne, psi, speed, dock, events)  # the nodes moved: replan from here
            depth_d = dock.position_ned[2]
            if dist_dock <= s.mission.slow_down_distance_m:
                rpm = s.mission.docking_rpm
        out, self.los_state = los_step(s.los, self.path, self.los_state, t, pos_ne)
        psi_d, xte = out.psi_d_rad, out.xte_m
        if self.phase is Phase.DOCKING and dist_dock <= s.mission.terminal_distance_m:
            # terminal homing on the live dock estimate: line of sight onto the dock axis with a lookahead of
            # half the distance still to go, so the cross-track error and the heading error shrink together
            # however the dock has yawed since the last plan
            ax, ay = math.cos(dock.heading_rad), math.sin(dock.heading_rad)
            if rel_dock_ne is not None:
                rx, ry = float(rel_dock_ne[0]), float(rel_dock_ne[1])
            else:
                rx, ry = pos_ne[0] - dock.position_ned[0], pos_ne[1] - dock.position_ned[1]
            along, xte = rx * ax + ry * ay, -rx * ay + ry * ax
            if along < 0.0:
                corr = math.atan(xte / max(-0.5 * along, 3.0))
                psi_d = dock.heading_rad - max(-_TERMINAL_MAX_RAD, min(_TERMINAL_MAX_RAD, corr))
        if out.done and self.phase is Phase.DOCKING:
            self.phase = Phase.ARRIVED
            events.append("docking: end of the path reached")
        return MissionOutput(psi_d, depth_d, rpm, self.phase, xte, dist_dock, events)
