"""One tick of the autopilot, in the house plan's fixed order, without I/O: inputs (a Snapshot of sensor
messages and the fin status) -> navigation update -> mode and failsafe logic -> guidance -> heading and depth
control -> the fin and propeller command. The process main does the I/O around it."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import NamedTuple

import numpy as np

from autopilot.control.slow_depth import SlowDepth, vertical_speed
from autopilot.guided_route import GuidedRoute, RouteSettings
from autopilot.homing_docking import DockEstimate as MissionDock
from autopilot.homing_docking import Mission, MissionSettings, Phase
from autopilot.inputs import Attitude, Snapshot
from autopilot.nav.dock_estimator import DockEstimator, DockParams, usbl_relative
from autopilot.nav.ekf import EkfParams, LblEkf, body_to_ned, rpm_for_water_speed, water_speed_from_rpm
from autopilot.nav.motion_filter import MotionFilter, MotionFilterParams, euler_yaw_rate
from autopilot.nav.step_check import StepCheck
from autopilot.nav.water_track import WaterTrackCurrent
from autopilot.pilot import PilotInput, PilotMap, pilot_command
from autopilot.steering import Steering, SteeringOutput
from autopilot.supervision import STEERLESS, Failsafes, FinSupervisor, SensorSupervisor
from autopilot.uploaded_mission import Sequencer
from configs.autopilot import AutopilotConfig
from configs.control import ControlConfig
from configs.vehicle import VehicleConfig
from geometry.planar import Circle
from guidance.fence import Fence, breach
from guidance.goto import (
    GotoSettings,
    StationSettings,
    approach_aim,
    clear_approach,
    clear_turn,
    goto,
    rpm_for_speed,
    speed_profile,
    station_keep,
    upstream_off_rad,
)
from guidance.hold import HoldCircle, hold_circle, keep_clear_heading, keep_course, loiter_circle
from guidance.los import orbit_heading, orbit_lookahead

_USBL_MAX_AGE_S = 2.5  # a terminal-homing fix older than this is not used for terminal guidance
_DVL_MAX_AGE_S = 1.0  # a bottom-track sample (5 Hz) older than this is not the vehicle's velocity any more
_STEP_MAX_GAP_S = 1.0  # the step checks restart after a gap this long between samples (or a DVL sample this old)


class Mode(str, Enum):
    MANUAL = "MANUAL"  # the pilot's MANUAL_CONTROL (autopilot.pilot); without it fins neutral, propeller stopped
    HOLD = "HOLD"  # heading and depth hold
    AUTO = "AUTO"  # runs the mission: HOMING then DOCKING
    GUIDED = "GUIDED"  # go to a point at a depth and hold there (guidance.goto)
    HOMING = "HOMING"
    DOCKING = "DOCKING"
    SURFACE = "SURFACE"  # abort: rise with the stern plane, slow propeller


@dataclass
class TickOutput:
    command: tuple[float, float, float, float, float]  # rudder, stern, bow port, bow stbd (rad), rpm
    mode: Mode
    events: list[str] = field(default_factory=list)
    nav_ne: tuple[float, float] = (math.nan, math.nan)
    psi_d_rad: float = math.nan
    depth_d_m: float = math.nan


def _actions(f) -> dict[str, str]:
    """Failsafe name -> configured action (configs.autopilot.FailsafeConfig)."""
    return {"nav": f.action_nav, "fin": f.action_fin, "depth": f.action_depth, "depth_sensor": f.action_depth,
            "propulsion": f.action_prop}


Command = tuple[float, float, float, float, float]  # rudder, stern plane, bow planes (rad), propeller (rpm)


class _Nav(NamedTuple):
    """A tick's navigation: the speed through the water, the step, and the filter's failsafe inputs."""

    u_w: float
    dt: float
    ok: bool
    since_range_s: float
    sigma_m: float


class _Setpoints(NamedTuple):
    psi_d: float
    depth_d: float
    rpm: float
    planes: bool = True  # False: not the depth law's (GUIDED's hold, below its authority): autopilot.control.slow_depth
    psi_d_rate: float = 0.0  # the set-point's own rate (rad/s), fed forward to the heading reference


class Autopilot:
    def __init__(self, cfg: AutopilotConfig, vehicle: VehicleConfig, control: ControlConfig, mission: MissionSettings,
                 obstacles: tuple, ekf_params: EkfParams, dock_params: DockParams, *, law: str | None = None,
                 motion: MotionFilterParams | None = None) -> None:
        self.cfg = cfg
        self.vehicle = vehicle
        self.steering = Steering(vehicle, control, law)
        # the stern plane below its control reversal speed, where the depth law of eq. 12 leaves it (GUIDED's hold)
        self.slow_depth = SlowDepth(vehicle, control.slow_depth)
        self.mission = Mission(mission, obstacles,
                               speed_per_rpm_m_s=water_speed_from_rpm(1.0, vehicle.prop_advance_k_m))
        self.fence = Fence(self.mission.obstacles)  # the chart until a fence is uploaded (set_fence)
        self._fence_checked_s = -math.inf
        self.sequencer = Sequencer(mission.los, mission.los.acceptance_radius_m, cfg.mission.loiter_radius_m)
        self.ekf = LblEkf(ekf_params)
        self.dock = DockEstimator(dock_params)
        # what the laws are given of the motion (configs/navigation.toml [motion]); None: the raw samples
        self.motion = MotionFilter(motion) if motion is not None else None
        f = cfg.failsafe
        self.fins = FinSupervisor(f.fin_status_timeout_s, f.fin_mismatch_rad, f.fin_mismatch_s,
                                  steer_check_s=f.steer_check_s, steer_min_turn_rad=f.steer_min_turn_rad,
                                  steer_min_speed_m_s=f.steer_min_speed_m_s,
                                  rudder_sign=math.copysign(1.0, vehicle.hydro["Ndr"].value),
                                  fin_max_rad=vehicle.fin_max_rad)
        self.failsafes = Failsafes(f.nav_silence_s, f.nav_sigma_m, f.max_depth_m, _actions(f))
        self.sensors = SensorSupervisor(f.depth_stuck_samples, f.prop_loss_ratio, f.prop_loss_s)
        self._dz_since_change = 0.0  # DVL-integrated depth change since the pressure reading last moved
        self._dr_depth: float | None = None  # the dead-reckoned depth once the depth sensor is stuck
        # a heading or depth reading that steps where the gyro or the DVL's heave says nothing moved: re-referenced
        self.heading_check = StepCheck(f.heading_step_rad, f.step_confirm, _STEP_MAX_GAP_S, angle=True)
        self.depth_check = StepCheck(f.depth_step_m, f.step_confirm, _STEP_MAX_GAP_S)
        self._att_checked: Attitude | None = None  # the last attitude and depth out of the step checks
        self._depth_checked: float | None = None
        self.params = None  # the parameter store, when the daemon has one (autopilot.gcs.params.ParamStore)
        self.armed = False
        self.mode = Mode.MANUAL
        self.surfaced = False  # SURFACE has reached the surface (propeller stopped)
        self.started_s: float | None = None
        self.last_command = (0.0, 0.0, 0.0, 0.0, 0.0)
        self.hold_psi: float | None = None
        self.hold_depth: float | None = None
        self.hold_circle: HoldCircle | None = None  # HOLD with a position: the circle it flies, once clear
        # HOLD with no circle clear yet, SURFACE: when the chart was last searched and the heading it gave
        # (searched again every MIS_CLEAR_S, not every tick: _circle, _surface_course)
        self._clear_search: tuple[float, float] | None = None
        # MANUAL: the pilot's latest sticks, None when there are none or they are older than FS_PILOT_TIMEOUT (the
        # ground-station server keeps this on the wall clock, where the pilot lives)
        self.pilot: PilotInput | None = None
        self.pilot_map = PilotMap.from_vehicle(vehicle)
        # GUIDED: the point to go to and hold (north m, east m, depth m); None: hold where GUIDED was entered
        self.guided_target: tuple[float, float, float] | None = None
        self._guided_arrived = False
        self._guided_weathervane = False  # the last GUIDED tick held into the current (station_keep)
        self._guided_on_line = False  # in a current: on the approach line up-current onto the point (approach_aim)
        self._guided_depth_reached = False  # within a quarter of GUID_DEPTH_BAND since the target was set
        self._guided_circling = False  # the depth was lost again: circling instead of holding (_guided)
        self._guided_about: np.ndarray | None = None  # the centre of that circle when it is about the point
        self._guided_route = GuidedRoute()  # the transit's way round the chart, when its line is not clear
        self._guided_line: np.ndarray | None = None  # the approach line's direction out from the point (clear_approach)
        self.water_track = WaterTrackCurrent(cfg.guided.water_track_tc_s, cfg.guided.water_track_max_age_s)
        self.last_dvl_body: np.ndarray | None = None  # the latest valid DVL (bottom-track) sample, and its time
        self._dvl_t = -math.inf
        self.u_water: float | None = None  # speed through the water, m/s
        self.usbl_rel: tuple[float, np.ndarray] | None = None  # (time, vehicle minus dock origin, NE)
        # position fixes (the start's prior) received before the filter could take them (no speed yet)
        self.pending_fixes: list[tuple[float, float, float, float]] = []
        self.stage_ns = [0, 0, 0]  # bookkeeping of the last tick: navigation, guidance (with modes), control
        self.t_prev: float | None = None
        # the latest inputs and outputs, for the ground station's telemetry (read-only outside the tick)
        self.last_t: float | None = None
        self.last_att: Attitude | None = None
        self.last_depth_m: float | None = None
        self.last_steering: SteeringOutput | None = None  # of the last controlled tick
        self.last_psi_d_rad = math.nan
        self.last_depth_d_m = math.nan
        # surge model for the speed through the water: (m - X_udot) u_dot = r2 cd0 (|k n| k n - |u| u)
        self._m11 = vehicle.mass_matrix()[0, 0]
        self._surge_drag = vehicle.r(2) * vehicle.prop_cd0
        self._hpa_per_m = cfg.water_density_kg_m3 * vehicle.g_m_s2 / 100.0

    def set_planner(self, planner) -> None:
        """Plan homing on this executor (submit(fn, *args) -> Future) instead of inside the tick; None: inside
        the tick (lockstep: deterministic). See Mission."""
        self.mission.planner = planner

    # -- commands from the operator (CLI now, the ground station later) --------------------------------------
    def arm(self, armed: bool = True) -> str:
        self.armed = armed
        return "armed" if armed else "disarmed"

    def set_mode(self, mode: Mode) -> str:
        if Mode(mode) is Mode.AUTO and self.mode is not Mode.AUTO:
            self.sequencer.resume()
        self.mode = Mode(mode)
        self.hold_psi = self.hold_depth = self.hold_circle = None
        self._clear_search = None
        self.surfaced = False
        if self.mode is not Mode.GUIDED:
            self.guided_target = None
        return f"mode {self.mode.value}"

    def set_fence(self, fence: Fence) -> str:
        """A new geofence (an upload): its exclusion zones are the chart the homing planner plans around from
        its next plan on; the breach check uses the whole fence."""
        self.fence = fence
        self.mission.obstacles = tuple(fence.exclusions)
        self._guided_route = GuidedRoute()  # planned again round the new chart
        self._guided_line = None
        return f"fence: {len(fence.exclusions)} exclusion zones, {len(fence.inclusions)} inclusion zones"

    def _check_fence(self, t: float, pos: np.ndarray | None, events: list[str]) -> None:
        """The fence failsafe, once a second of the tick's time: a breach trips it (FS_FENCE_ACTION), being back
        inside clears it."""
        if pos is None or t - self._fence_checked_s < 1.0 or not (self.fence.exclusions or self.fence.inclusions):
            return
        self._fence_checked_s = t
        why = breach(pos, self.fence)
        if why is not None and "fence" not in self.failsafes.active:
            reason = f"fence breached: {why}"
            self.failsafes.active["fence"] = reason
            events.extend(self.failsafe_action("fence", self.cfg.failsafe.action_fence, reason))
        elif why is None and "fence" in self.failsafes.active:
            del self.failsafes.active["fence"]
            events.append("fence: back inside")

    def guided_point_refusal(self, north_m: float, east_m: float) -> str | None:
        """Why GUIDED cannot be sent to this point, or None: closer to a charted obstacle (or a fence exclusion),
        or to the platform's keep-out (the dock estimate, _platform_keepout), than the homing safety radius. The
        hold drifts and swings by metres, so there it would touch (sent to a point inside obstacle 0, the vehicle
        met it); the way there goes round the chart and the platform (autopilot.guided_route)."""
        p = np.array([float(north_m), float(east_m)])
        safety = self.mission.s.safety_radius_m
        platform = self._platform_keepout(self.last_t) if self.last_t is not None else ()
        for ob, what in (*((ob, "a charted obstacle") for ob in self.mission.obstacles),
                         *((ob, "the platform's keep-out") for ob in platform)):
            d = ob.distance(p)
            if d < safety:
                where = f"inside {what}" if d <= 0.0 else f"{d:.1f} m from {what}"
                return f"the point is {where} (within the homing safety radius, {safety:.0f} m)"
        return None

    def set_guided_target(self, north_m: float, east_m: float, depth_m: float) -> str:
        """GUIDED's point (DO_REPOSITION, SET_POSITION_TARGET_*): the vehicle goes there and holds."""
        self.guided_target = (float(north_m), float(east_m), float(depth_m))
        self._guided_arrived = False
        self._guided_on_line = False
        self._guided_depth_reached = self._guided_circling = False
        self._guided_about = None
        self._guided_route = GuidedRoute()
        self._guided_line = None
        return f"guided: to N {north_m:.1f} E {east_m:.1f} at {depth_m:.1f} m"

    def _depth_estimate(self, t: float, depth_m: float, snap: Snapshot, att: Attitude) -> float:
        """The depth the tick uses: the pressure sensor's, or, once it is known to be stuck (the depth_sensor
        failsafe), dead reckoning from the DVL's vertical velocity over ground (the current has no vertical
        part) since its reading last changed. The vertical velocity of the latest valid DVL sample is held
        between samples."""
        if snap.pressure_new and snap.pressure_hpa is not None and self.sensors.on_pressure(snap.pressure_hpa):
            self._dz_since_change = 0.0  # a reading that moved: the sensor is alive
        if self.t_prev is not None and self.last_dvl_body is not None:  # t_prev: this call's previous tick
            w_down = float(body_to_ned(self.last_dvl_body, att.roll_rad, att.pitch_rad, att.yaw_rad)[2])
            step = w_down * max(0.0, t - self.t_prev)
            self._dz_since_change += step
            if self._dr_depth is not None:
                self._dr_depth += step
        if "depth_sensor" not in self.failsafes.active:
            return depth_m
        if self._dr_depth is None:  # the stuck value is the depth when it froze
            self._dr_depth = depth_m + self._dz_since_change
        return self._dr_depth

    def _crash_stop(self, u_water_m_s: float, events: list[str]) -> tuple[float, float, float, float, float]:
        """SURFACE after a fault that takes the steering: fins neutral and the propeller full astern
        (FS_BRAKE_RPM) until the speed through the water is below 0.2 m/s, then stopped: a jammed rudder
        would otherwise carry the coasting vehicle round a circle for tens of metres (1.4 -> 0.8 m/s in 22 s
        unpowered). The vehicle then rises on its reserve of buoyancy, if it has one."""
        if not self.surfaced:
            rpm = -self.cfg.failsafe.brake_rpm if u_water_m_s > 0.2 else 0.0
            if rpm == 0.0:
                self.surfaced = True
                events.append(f"stopped without steering at {u_water_m_s:.2f} m/s: propeller stopped")
            return (0.0, 0.0, 0.0, 0.0, rpm)
        return self._neutral()

    def _surfaced(self, depth_m: float, events: list[str]) -> bool:
        """SURFACE's end: True once the depth is within surfaced_depth_m, until the vehicle sinks
        surfaced_hysteresis_m below it (a heavy or neutral hull), when it rises again."""
        fs = self.cfg.failsafe
        if not self.surfaced and depth_m <= fs.surfaced_depth_m:
            self.surfaced = True
            events.append(f"surfaced at {depth_m:.2f} m: propeller stopped")
        elif self.surfaced and depth_m > fs.surfaced_depth_m + fs.surfaced_hysteresis_m:
            self.surfaced = False
            events.append(f"sinking at {depth_m:.2f} m: rising again")
        return self.surfaced

    def reconfigure_control(self, control: ControlConfig) -> str:
        """New control gains or law (a parameter write): the laws are rebuilt from the next tick on; their
        integrators start again from zero and the reference models continue."""
        old = self.steering
        self.steering = Steering(self.vehicle, control, None)
        self.steering.ref_h, self.steering.ref_d, self.steering.t_prev = old.ref_h, old.ref_d, old.t_prev
        self.slow_depth = SlowDepth(self.vehicle, control.slow_depth)
        return f"control: {self.steering.law_name} with new gains"

    def reconfigure(self, cfg: AutopilotConfig, mission: MissionSettings) -> list[str]:
        """New mission, guidance or failsafe settings (a parameter write), in effect from the next tick; the plan
        in progress is kept (the planners use the new settings at their next plan)."""
        self.cfg = cfg
        self.mission.s = mission
        self.sequencer.los, self.sequencer.default_accept_m = mission.los, mission.los.acceptance_radius_m
        self.sequencer.default_loiter_radius_m = cfg.mission.loiter_radius_m
        f = cfg.failsafe
        self.fins.status_timeout_s, self.fins.mismatch_rad, self.fins.mismatch_s = (
            f.fin_status_timeout_s, f.fin_mismatch_rad, f.fin_mismatch_s)
        self.fins.steer_check_s, self.fins.steer_min_turn_rad, self.fins.steer_min_speed_m_s = (
            f.steer_check_s, f.steer_min_turn_rad, f.steer_min_speed_m_s)
        wt, g = self.water_track, cfg.guided
        wt.tc_s, wt.max_age_s = g.water_track_tc_s, g.water_track_max_age_s
        fs = self.failsafes
        fs.nav_silence_s, fs.nav_sigma_m, fs.max_depth_m = f.nav_silence_s, f.nav_sigma_m, f.max_depth_m
        fs.actions.update(_actions(f))
        ss = self.sensors
        ss.stuck_samples, ss.prop_ratio, ss.prop_s = f.depth_stuck_samples, f.prop_loss_ratio, f.prop_loss_s
        self.heading_check.gate, self.depth_check.gate = f.heading_step_rad, f.depth_step_m
        self.heading_check.confirm = self.depth_check.confirm = f.step_confirm
        return []

    def tick_failed(self, t: float, exc: BaseException, first: bool) -> TickOutput:
        """The output of a tick that raised (a defect, not an input: inputs are validated where they enter): fins
        neutral and the propeller stopped (the fin node's own safe state), and, at the first of a run of such
        ticks, the "tick" failsafe: SURFACE, whose simpler path may work where the failing one did not."""
        self.last_t = t
        events: list[str] = []
        if first:
            reason = f"tick error: {type(exc).__name__}: {exc}"
            self.failsafes.active.setdefault("tick", reason)
            events = self.failsafe_action("tick", "surface", reason)
        return self._out(self._neutral(), events)

    def failsafe_action(self, name: str, action: str, reason: str) -> list[str]:
        """Carry out a failsafe's configured action (surface | hold | continue); the events it caused."""
        events = [f"FAILSAFE {name}: {reason} -> {action}"]
        if action == "surface" and self.mode is not Mode.SURFACE:
            events.append(self.set_mode(Mode.SURFACE))
        elif action == "hold" and self.mode not in (Mode.SURFACE, Mode.HOLD):
            events.append(self.set_mode(Mode.HOLD))
        return events

    # -- one tick ------------------------------------------------------------------------------------------------
    def tick(self, t: float, snap: Snapshot) -> TickOutput:
        """One tick in the house plan's order: navigation, failsafes and mode, guidance, control."""
        clock = time.perf_counter_ns
        c0 = clock()
        self.stage_ns = [0, 0, 0]
        events: list[str] = []
        if self.started_s is None:
            self.started_s = t
        sensed = self._sense(t, snap, events)
        if sensed is None:  # no AHRS or depth yet: nothing can be steered
            return self._out(self._neutral(), events)
        att, depth = sensed
        nav = self._navigate(t, snap, att, depth)
        if nav is None:  # no speed through the water yet
            return self._out(self._neutral() if not self.armed else self.last_command, events)
        c1 = clock()
        self.stage_ns[0] = c1 - c0
        if self.armed:  # the last tick's rudder, and how the heading answered it
            self.fins.on_steering(t, self.last_command[0], att.yaw_rad, self.water_track.speed(t, nav.u_w),
                                  water_speed_from_rpm(self.last_command[4], self.vehicle.prop_advance_k_m))
        early = self._supervise(t, nav, depth, events)
        if early is not None:
            return self._out(early, events)
        guided = self._guidance(t, snap, att, depth, nav, events)
        if not isinstance(guided, _Setpoints):  # a command without the control laws (neutral, stop, drift)
            return self._out(guided, events)
        c2 = clock()
        self.stage_ns[1] = c2 - c1
        cmd = self._control(t, snap, att, depth, nav.u_w, guided)
        self.stage_ns[2] = clock() - c2
        o = self._out(cmd, events)
        o.psi_d_rad, o.depth_d_m = guided.psi_d, guided.depth_d
        pos = self.ekf.position if nav.ok else None
        o.nav_ne = tuple(pos) if pos is not None else o.nav_ne
        return o

    def _sense(self, t: float, snap: Snapshot, events: list[str]) -> tuple[Attitude, float] | None:
        """The tick's attitude and depth (None until both are known), the position fixes queued for the filter."""
        if snap.position_fixes:
            self.pending_fixes.extend(snap.position_fixes)
        att = snap.attitude
        depth = (None if snap.pressure_hpa is None
                 else (snap.pressure_hpa - self.cfg.surface_pressure_hpa) / self._hpa_per_m)
        att, depth = self._step_checked(t, snap, att, depth, events)
        self.last_t = t
        if att is not None:
            self.last_att = att
        if depth is not None and att is not None:
            depth = self._depth_estimate(t, depth, snap, att)
        if depth is not None:
            self.last_depth_m = depth
        if att is None or depth is None:
            return None
        return att, depth

    def _step_checked(self, t: float, snap: Snapshot, att: Attitude | None, depth: float | None,
                      events: list[str]) -> tuple[Attitude | None, float | None]:
        """The heading and depth re-referenced across a step their rate sensors did not see (nav.step_check):
        the heading against the gyro's Euler rate (Fossen 2011, eq. 2.29), the depth against the DVL's velocity
        down (the current has no vertical part). New samples go through the checks; a carried-over one gets
        the output of its sample."""
        if att is not None:
            if snap.attitude_new or self._att_checked is None:
                yaw_rate = euler_yaw_rate(att.roll_rad, att.pitch_rad, att.q_rad_s, att.r_rad_s)
                yaw, step = self.heading_check.update(t, att.yaw_rad, yaw_rate)
                if step is not None:
                    events.append(f"AHRS heading stepped {math.degrees(step):+.1f} deg against the gyro: "
                                  f"re-referenced (offset {math.degrees(self.heading_check.offset):+.1f} deg)")
                self._att_checked = replace(att, yaw_rad=yaw) if yaw != att.yaw_rad else att
            att = self._att_checked
        if depth is not None:
            if snap.pressure_new or self._depth_checked is None:
                # this tick's DVL sample, else the latest (_navigate keeps it after the checks)
                dvl, t_dvl = (snap.dvl_body, t) if snap.dvl_body is not None else (self.last_dvl_body, self._dvl_t)
                rate = None
                if dvl is not None and t - t_dvl <= _STEP_MAX_GAP_S and att is not None:
                    rate = float(body_to_ned(dvl, att.roll_rad, att.pitch_rad, att.yaw_rad)[2])
                checked, step = self.depth_check.update(t, depth, rate)
                if step is not None:
                    events.append(f"depth reading stepped {step:+.2f} m against the DVL's heave: "
                                  f"re-referenced (offset {self.depth_check.offset:+.2f} m)")
                self._depth_checked = checked
            depth = self._depth_checked
        return att, depth

    def _navigate(self, t: float, snap: Snapshot, att: Attitude, depth: float) -> _Nav | None:
        """Navigation: the speed through the water from the propeller map through the surge dynamics (the DVL
        measures over ground and goes to the filter as its own measurement, which separates the current), the
        filter's prediction and updates, the dock estimate. None while there is no speed yet."""
        dt = 0.0 if self.t_prev is None else max(0.0, t - self.t_prev)
        self.t_prev = t
        u_map = water_speed_from_rpm(self.last_command[4], self.vehicle.prop_advance_k_m)
        if snap.dvl_body is not None:
            self.last_dvl_body, self._dvl_t = np.array(snap.dvl_body), t
        if self.u_water is None:  # start from the first speed log sample (the vehicle may already be moving)
            if self.last_dvl_body is None:
                return None
            self.u_water = float(self.last_dvl_body[0])
        else:  # (m - X_udot) u_dot = r2 cd0 (|k n| k n - |u| u)
            u = self.u_water
            self.u_water = u + dt * self._surge_drag * (abs(u_map) * u_map - abs(u) * u) / self._m11
        u_w = self.u_water
        self.ekf.predict(t, att.yaw_rad, u_w)
        if snap.dvl_body is not None:
            self.ekf.update_dvl(body_to_ned(snap.dvl_body, att.roll_rad, att.pitch_rad, att.yaw_rad))
            if snap.dvl_water_body is not None:  # the DVL's own current (GUIDED's)
                self.water_track.update(t, snap.dvl_body, snap.dvl_water_body, att.roll_rad, att.pitch_rad,
                                        att.yaw_rad)
        for ft, fn, fe, fs in self.pending_fixes:  # a prior: initialises the filter (or is gated against it)
            self.ekf.update_position((fn, fe), ((fs * fs, 0.0), (0.0, fs * fs)), time_s=ft)
        self.pending_fixes.clear()
        for rg in snap.ranges:
            self.ekf.update_range(rg.range_m, rg.sigma_m, rg.beacon_ned, depth, rg.ping_time_s, rg.rx_time_s,
                                  beacon_id=rg.beacon_id)
        self._update_dock(snap)
        nav_ok, since_range_s, nav_sigma_m = self.ekf.failsafe_inputs(t)
        return _Nav(u_w, dt, nav_ok, since_range_s, nav_sigma_m)

    def _update_dock(self, snap: Snapshot) -> None:
        """The dock estimate from the dock's reports and the terminal-homing (USBL) fixes; a fix also updates
        the vehicle's own position once the filter runs."""
        for rep in snap.dock_reports:
            self.dock.update_report(rep.time_s, rep.position_ned, rep.heading_rad,
                                    position_sigma_m=rep.position_sigma_m, heading_sigma_rad=rep.heading_sigma_rad,
                                    nodes=dict(rep.nodes), docking_node_id=rep.docking_node_id)
        for us in snap.usbl:
            if us.sigma_dock_heading_rad > 0.0:  # the dock's compass with the fix
                self.dock.update_heading(us.time_s, us.dock_heading_rad, us.sigma_dock_heading_rad)
            fix = self.dock.vehicle_from_usbl(us.time_s, us.range_m, us.bearing_rad, us.elevation_rad,
                                              us.sigma_range_m, us.sigma_bearing_rad, us.sigma_elevation_rad)
            if fix is not None:
                self.usbl_rel = (fix.time_s, fix.relative_ned[:2].copy())
                if self.ekf.initialised:
                    self.ekf.update_position(fix.position_ned[:2], fix.covariance[:2, :2])

    def _supervise(self, t: float, nav: _Nav, depth: float, events: list[str]) -> Command | None:
        """Failsafes, the fence and the modes without guidance: the command when the tick ends here (disarmed:
        neutral; MANUAL: the pilot's sticks, neutral without them), else None."""
        started = self.started_s if self.started_s is not None else t  # set by tick before this
        fin_fault = self.fins.check(t, started) if self.armed else None
        for name, action, reason in self.failsafes.evaluate(
                nav_initialised=nav.ok, since_range_s=nav.since_range_s, nav_sigma_m=nav.sigma_m, depth_m=depth,
                fin_fault=fin_fault, depth_fault=self.sensors.depth_fault, prop_fault=self.sensors.prop_fault):
            events.extend(self.failsafe_action(name, action, reason))
        if self.armed:
            self._check_fence(t, self.ekf.position if nav.ok else None, events)
        if not self.armed:
            return self._neutral()
        if self.mode is Mode.MANUAL:
            return self._neutral() if self.pilot is None else pilot_command(self.pilot, self.pilot_map)
        return None

    def _guidance(self, t: float, snap: Snapshot, att: Attitude, depth: float, nav: _Nav,
                  events: list[str]) -> _Setpoints | Command:
        """The mode's set-points (heading, depth, propeller speed), or the command itself for a mode that does
        not steer this tick (at the surface, braking or drifting in GUIDED, a crash stop)."""
        u_w = nav.u_w
        pos = self.ekf.position if nav.ok else None
        rpm = self.cfg.mission.cruise_rpm
        self.steering.heading_ref_omega = self.steering.heading_ref_rate_max = None  # terminal homing sets them
        if self.mode is Mode.SURFACE:
            if any(n in self.failsafes.active for n in STEERLESS):  # cannot steer: stop, rise on buoyancy
                return self._crash_stop(u_w, events)
            if self._surfaced(depth, events):  # at the surface: propeller stopped, fins neutral
                return self._neutral()
            psi_d, depth_d, rpm = self._hold(att.yaw_rad, 0.0)[0], 0.0, self.cfg.failsafe.surface_rpm
            if pos is not None:  # rising, it keeps its course clear of the chart and the platform
                psi_d = self._surface_course(t, pos, att.yaw_rad, psi_d)
        elif self.mode is Mode.HOLD and pos is not None:
            psi_d, depth_d = self._circle(t, pos, att.yaw_rad, depth, events)
        elif self.mode is Mode.HOLD or pos is None:
            hold_depth = depth if self.mode is Mode.HOLD else self.cfg.mission.cruise_depth_m
            psi_d, depth_d = self._hold(att.yaw_rad, hold_depth)
        elif self.mode is Mode.GUIDED:
            guided = self._guided(t, pos, att.yaw_rad, depth, u_w, nav.dt, events)
            if not isinstance(guided, tuple):  # holding: braking (fins neutral), then a drift
                return self._neutral() if guided is None else (0.0, 0.0, 0.0, 0.0, guided)
            psi_d, depth_d, rpm = guided
            # the planes not the depth law's in the weathervane hold and below the laws' design floor
            # (control.toml min_speed_m_s): at 0.2-0.3 m/s through the water it switched them end to end, faster
            # than the servos follow (the fin mismatch failsafe tripped), as below the plane's control reversal
            # speed (0.40 m/s) it must: there the slow depth law has them (autopilot.control.slow_depth)
            if self._guided_weathervane or self.water_track.speed(t, u_w) < self.steering.control.min_speed_m_s:
                return _Setpoints(psi_d, depth_d, rpm, planes=False)
        elif self.mode is Mode.AUTO and (wpc := self.sequencer.step(t, pos, self.mission.phase)) is not None:
            psi_d, depth_d = wpc.psi_d_rad, wpc.depth_d_m  # an uploaded mission's waypoint (or loiter)
            if wpc.speed_m_s is not None:  # after a DO_CHANGE_SPEED: the straight-run map u = k n
                rpm = min(self.vehicle.prop_max_rpm,
                          rpm_for_water_speed(wpc.speed_m_s, self.vehicle.prop_advance_k_m))
        elif self.mode is Mode.AUTO and self.sequencer.finished:  # the uploaded mission ended without docking
            events.append("mission complete")
            events.append(self.set_mode(Mode.HOLD))
            self.sequencer.finished = False
            psi_d, depth_d = self._hold(att.yaw_rad, depth)
        else:
            return self._homing_docking(t, snap, att, pos, nav, events)
        return _Setpoints(psi_d, depth_d, rpm)

    def _current(self, t: float, filter_ok: bool) -> np.ndarray | None:
        """The current (north, east): the DVL's own (bottom less water track, nav.water_track) while it has
        both tracks, else the navigation filter's when `filter_ok`, else None."""
        current = self.water_track.current(t)
        if current is None and filter_ok:
            current = self.ekf.current
        return current

    def _homing_docking(self, t: float, snap: Snapshot, att: Attitude, pos: np.ndarray, nav: _Nav,
                        events: list[str]) -> _Setpoints:
        """AUTO, HOMING and DOCKING: the homing-and-docking mission's step on the dock estimate and this tick's
        terminal-homing fixes; its phase becomes the mode."""
        u_w = nav.u_w
        ground = self.ekf.ground_velocity if nav.ok else np.array([u_w * math.cos(att.yaw_rad),
                                                                   u_w * math.sin(att.yaw_rad)])
        speed = float(np.hypot(*ground))
        # terminal homing dead-reckons the vehicle relative to the dock on the DVL's bottom track while it is
        # fresh: it has the hull's sideslip, 0.1-0.2 m/s in a weave, that the filter's velocity (the propeller
        # map along the heading plus the current) lacks
        dvl = self.last_dvl_body if t - self._dvl_t <= _DVL_MAX_AGE_S else None
        v_ground = ground if dvl is None else body_to_ned(dvl, att.roll_rad, att.pitch_rad, att.yaw_rad)[:2]
        dp = self.dock.pose(t)
        mdock = rel = None
        if dp is not None:
            if dp.nodes_ne is not None:  # the docking node last, as the weight sets expect
                mdock = MissionDock(dp.position_ned, dp.heading_rad, dp.nodes_ne, len(dp.nodes_ne) - 1,
                                    dp.time_valid_s, dp.rate_ne, dp.heading_rate_rad_s)
            if self.usbl_rel is not None and t - self.usbl_rel[0] <= _USBL_MAX_AGE_S:
                # the latest terminal-homing fix, carried forward with the velocity relative to the dock
                rel = self.usbl_rel[1] + (v_ground - np.array(dp.rate_ne)) * (t - self.usbl_rel[0])
        # the current terminal homing crabs against, and the speed through the water: the DVL's own while it has
        # both tracks, else the filter's and the propeller map's
        current = self._current(t, nav.ok)
        water_speed = self.water_track.speed(t, u_w)
        fixes = []  # this tick's terminal-homing fixes, relative to the dock, for the mission's filter
        for us in snap.usbl:
            fr = usbl_relative(us.range_m, us.bearing_rad, us.elevation_rad, us.sigma_range_m,
                               us.sigma_bearing_rad, us.sigma_elevation_rad)
            if fr is not None:
                fixes.append((us.time_s, fr[0][:2], fr[1][:2, :2]))
        # the heading the laws see (gyro-fused), for the nose terminal homing steers: the AHRS's own samples
        # carry 0.5 deg of noise, 2.3 cm at the nose 2.65 m ahead
        fused = None if self.motion is None else self.motion.heading_at(t, att.roll_rad, att.q_rad_s, att.r_rad_s)
        out = self.mission.step(t, pos, att.yaw_rad, speed, mdock, rel, current_ne=current,
                                water_speed_m_s=water_speed, nose_offset_m=0.5 * self.vehicle.length_m,
                                nose_heading_rad=fused,
                                usbl_fixes=fixes, ground_velocity_ne=v_ground if dp is not None else None,
                                ground_velocity_measured=dvl is not None)
        events.extend(out.events)
        self.sequencer.step(t, pos, out.phase)  # marks an uploaded homing / docking item reached
        if out.terminal:  # terminal homing runs the heading loop faster
            self.steering.heading_ref_omega = self.cfg.mission.terminal_heading_ref_omega_rad_s
            self.steering.heading_ref_rate_max = self.cfg.mission.terminal_heading_ref_rate_max_rad_s
        elif out.heading_rate_max_rad_s is not None:  # a phase that turns faster (homing: MissionConfig)
            self.steering.heading_ref_rate_max = out.heading_rate_max_rad_s
        if out.phase is Phase.FAILED:
            events.append("mission failed -> SURFACE")
            events.append(self.set_mode(Mode.SURFACE))
        phase_mode = {Phase.HOMING: Mode.HOMING, Phase.DOCKING: Mode.DOCKING}.get(out.phase)
        if phase_mode is not None and self.mode is not phase_mode and self.mode in (Mode.AUTO, Mode.HOMING,
                                                                                      Mode.DOCKING):
            self.mode = phase_mode
        return _Setpoints(out.psi_d_rad, out.depth_d_m, out.rpm, psi_d_rate=out.psi_d_rate_rad_s)

    def _control(self, t: float, snap: Snapshot, att: Attitude, depth: float, u_w: float,
                 sp: _Setpoints) -> Command:
        """Control: the heading and depth laws on the velocities relative to the water (the design models')."""
        if self.last_dvl_body is not None:
            cu, cv = self._current_body_ne(att.yaw_rad)
            d0, d1, d2 = self.last_dvl_body.tolist()
            u_r, v_r, w_r = d0 - cu, d1 - cv, d2 - 0.0  # the current has no vertical part
        else:
            u_r, v_r, w_r = u_w, 0.0, 0.0
        u_r = max(u_r, 0.0)
        if snap.dvl_body is not None and self.armed:
            # measured, not the filter's (whose current would absorb a loss): through the water by the DVL's water
            # track where it has one (over ground, a head current at low speed looks like a lost propeller:
            # 0.12 m/s against the model's 0.45 in a GUIDED hold into 0.2 m/s), else over ground
            self.sensors.on_speed(t, self.water_track.speed(t, float(snap.dvl_body[0])), u_w)
        psi, theta, z, q, r = att.yaw_rad, att.pitch_rad, depth, att.q_rad_s, att.r_rad_s
        if self.motion is not None:
            est = self.motion.update(t, att.roll_rad, theta, psi, q, r, z, u_r, v_r, w_r)
            psi, theta, z, v_r, w_r, q, r = est
        st = self.steering.step(t, sp.psi_d, sp.depth_d, psi=psi, r=r, theta=theta, q=q, depth=z, v_r=v_r,
                                w_r=w_r, u_r=u_r, psi_d_rate=sp.psi_d_rate)
        self.last_steering = st
        self.last_psi_d_rad, self.last_depth_d_m = sp.psi_d, sp.depth_d
        if not sp.planes:  # the depth law starts afresh when the planes are its again
            self.steering.ds = self.steering.depth.initial_state()
            slow = self.slow_depth.step(t, sp.depth_d, z, vertical_speed(u_r, w_r, theta), u_r)
            return (st.rudder_rad, slow.stern_rad, 0.0, 0.0, sp.rpm)
        self.slow_depth.reset()
        return (st.rudder_rad, st.stern_rad, 0.0, 0.0, sp.rpm)

    def _guided(self, t: float, pos: np.ndarray, psi: float, depth: float, u_w: float, dt: float,
                events: list[str]) -> tuple[float, float, float] | float | None:
        """GUIDED: heading, depth and propeller speed towards the target (guidance.goto), or a propeller speed
        alone with the fins neutral: holding there (within GUID_ACCEPT_R, until GUID_HOLD_R), or with the point
        just astern (within GUID_BACK_DEG of dead astern and GUID_EXTEND_M), the vehicle moves along its hull
        only, ahead or astern, at the braking-limited speed for the point's distance along the hull (at most
        GUID_HOLD_SPEED), so it brakes to a stop abeam of the point (quadratic drag alone would carry a 0.3 m/s
        hull some 180 m, and a 0.02 m/s drift never dies) and backs onto a point it overshot; None once it is
        stopped there (below GUID_STOP_SPEED over ground, by the filter: a drift). Entered without a target, the
        vehicle holds the point and depth where it was. In a current (at least GUID_STN_CURR estimated), the
        hold is a weathervane instead (guidance.goto.station_keep), taken only heading within GUID_STN_ARR of
        into the current. Once the depth, reached, is lost again by GUID_DEPTH_BAND, the point is given up for
        it: HOLD's circle at the target depth at cruise speed (below), until a new target. The transit goes round
        the chart where the line to the point, or the turn onto it, is not clear (autopilot.guided_route)."""
        if self.guided_target is None:
            self.set_guided_target(float(pos[0]), float(pos[1]), float(depth))
        g = self.cfg.guided
        settings = GotoSettings(g.gain_1_s, g.decel_m_s2, g.max_speed_m_s, g.min_speed_m_s, g.extend_m,
                                g.extend_rad)
        assert self.guided_target is not None  # set just above when it was not
        n, e, depth_d = self.guided_target
        dist = math.hypot(n - pos[0], e - pos[1])
        depth_off = depth - depth_d
        if abs(depth_off) <= 0.25 * g.depth_band_m:  # reached well inside the band, not at its edge on the way
            self._guided_depth_reached = True
        elif self._guided_depth_reached and abs(depth_off) > g.depth_band_m and not self._guided_circling:
            # a hull held by its fins cannot stop and keep its depth: below ~0.5 m/s through the water neither
            # the planes (lift ~u^2: some 6 N at 0.2 m/s) nor the hull's pitch can hold a buoyancy error, which is
            # +-0.5 % of the weight (+-270 N) at sea; stopped in the sweep's plant family, it sank to 16 m and
            # to the floor or floated up. So once the depth is lost, the point is given up for the depth: a
            # circle (MIS_LOITER_R) about the point where its disc is clear of the chart, else HOLD's (through
            # where it is, clear of the chart), at the target depth at cruise speed
            self._guided_give_up(psi, depth_d, f"{depth_off:+.1f} m off the depth, which the hull cannot hold "
                                 "stopped", events, about=np.array([n, e]))
        if self._guided_circling:
            psi_c, _ = self._circle(t, pos, psi, depth_d, events, about=self._guided_about)
            return psi_c, depth_d, self.cfg.mission.cruise_rpm
        current = self._current(t, self.ekf.initialised)
        in_current = current is not None and math.hypot(current[0], current[1]) >= g.station_current_m_s
        into = current is None or not in_current or upstream_off_rad(psi, current) <= g.station_arrive_off_rad
        accept_m = g.station_accept_m if in_current else g.accept_radius_m
        if not self._guided_arrived and dist <= accept_m and into:
            self._guided_arrived = True
            self._guided_on_line = False
            events.append(f"guided: arrived ({dist:.1f} m), holding" + (" into the current" if in_current else ""))
        elif self._guided_arrived and dist > g.hold_radius_m:
            self._guided_arrived = False
            events.append(f"guided: {dist:.1f} m off the point, going back")
        surge = (self._m11, self._surge_drag, self.vehicle.prop_advance_k_m)
        # speed over ground along the hull, from the filter (the DVL's samples carry 0.01 m/s of noise each)
        vg = self.ekf.ground_velocity if self.ekf.initialised else np.array([u_w * math.cos(psi),
                                                                             u_w * math.sin(psi)])
        self._guided_weathervane = self._guided_arrived and current is not None and in_current
        if self._guided_weathervane and current is not None:
            psi_d, rpm = self._weathervane(t, np.array([n, e]), pos, current, u_w, surge, dt)
            return psi_d, depth_d, rpm
        u_ground = float(vg[0] * math.cos(psi) + vg[1] * math.sin(psi))
        ahead = (n - pos[0]) * math.cos(psi) + (e - pos[1]) * math.sin(psi)  # the point's distance along the hull
        if self._guided_arrived or (not in_current and dist < g.extend_m and ahead < -dist * math.cos(g.back_rad)):
            # holding, or the point just astern: along the hull only, fins neutral (below steerage way the fins
            # have nothing to act with; a turn back would take ~200 s). Not in a current: backing onto a point
            # passed heading down-current would end heading the wrong way for the hold; the transit goes round
            u_d = math.copysign(min(g.hold_speed_m_s, speed_profile(abs(ahead), settings)), ahead)
            if abs(u_d) < g.stop_speed_m_s and abs(u_ground) <= g.stop_speed_m_s:
                return None
            return rpm_for_speed(u_d, u_ground, surge, g.speed_tc_s, -g.astern_rpm, g.astern_rpm)
        psi_prev = self.last_psi_d_rad if math.isfinite(self.last_psi_d_rad) else psi
        aim = np.array([n, e])
        safety = self.mission.s.safety_radius_m
        # the chart and the platform (a keep-out round the dock estimate, as for clear_turn and HOLD's circle)
        obstacles = (*self.mission.obstacles, *self._platform_keepout(t))
        line = None if not in_current or current is None else clear_approach(
            aim, current, g.station_stage_m, min(g.station_cone_rad, g.station_arrive_off_rad),
            obstacles, safety, keep=self._guided_line)
        self._guided_line = line
        if line is not None and current is not None:  # ending up-current onto the point, for the weathervane hold
            # along the line clear of the chart (clear_approach: the current's direction, or turned off it)
            c_norm = math.hypot(current[0], current[1])
            along = current if np.allclose(line, current / c_norm) else line * c_norm
            aim, on_line = approach_aim(pos, aim, along, g.station_approach_m, g.station_stage_m,
                                        g.station_cone_rad, self._guided_on_line)
            if on_line != self._guided_on_line:
                events.append("guided: on the approach up-current" if on_line else
                              f"guided: to the staging point {g.station_stage_m:.0f} m down-current")
            self._guided_on_line = on_line
            if on_line:  # a carrot on a line, not a fixed point: no turning-circle rule (approach_aim)
                settings = replace(settings, extend_m=0.0)
        else:
            self._guided_on_line = False
        # round the chart when the line to where it steers is not clear: on the approach line (clear of it out to
        # the staging point, clear_approach), the carrot is joined from anywhere in the cone, so a route goes to
        # the staging point
        stage = None if line is None or not self._guided_on_line else np.array([n, e]) + g.station_stage_m * line
        routed = self._guided_route.step(t, pos, psi, aim, obstacles, self._route_settings(),
                                         self.mission.planner, events, stage)
        if routed.kind == "failed":
            self._guided_give_up(psi, depth_d, f"no way round the chart to the point ({routed.reason})", events)
            psi_c, _ = self._circle(t, pos, psi, depth_d, events)  # HOLD's, through where it is: no way to the point
            return psi_c, depth_d, self.cfg.mission.cruise_rpm
        if routed.kind != "direct":  # along the route, or clear of the chart (being planned, or none yet)
            self.steering.heading_ref_rate_max = self.mission.homing_rate_max()  # turned as homing turns
            if routed.kind == "route":
                psi_r = routed.psi_d_rad
                assert self._guided_route.path is not None  # being followed
                end = self._guided_route.path[-1]
                to_go = routed.to_go_m + math.hypot(n - end[0], e - end[1])
            else:
                psi_r, to_go = routed.psi_d_rad, dist
            # braked for the way left along the route, not the straight distance, and never astern: astern
            # thrust takes the rudder's authority, and braked for 23 m on a 49 m route between obstacles 0 and
            # 3, the hull turned too slowly and the current set it onto obstacle 0 (sweep 2#2, point (90, 100))
            return psi_r, depth_d, self._guided_rpm(speed_profile(to_go, settings), u_w, surge, dt, astern=False)
        cmd = goto(pos, aim, psi, current, psi_prev, settings)
        psi_d = self._guided_clear(t, pos, psi, cmd.psi_d_rad) if cmd.speed_m_s > 0.0 else cmd.psi_d_rad
        return psi_d, depth_d, self._guided_rpm(cmd.speed_m_s, u_w, surge, dt)

    def _guided_give_up(self, psi: float, depth_d: float, why: str, events: list[str],
                        about: np.ndarray | None = None) -> None:
        """GUIDED gives the point up for a circle at the target depth (_circle), until a new target: about
        `about` (the point, when it cannot hold its depth there) where that is clear, else HOLD's."""
        self._guided_circling = True
        self._guided_about = about
        self._guided_arrived = self._guided_weathervane = False
        self.hold_psi, self.hold_depth, self.hold_circle = psi, depth_d, None
        self._clear_search = None
        events.append(f"guided: {why}: circling")

    def _route_settings(self) -> RouteSettings:
        """The homing planner's settings in force, for GUIDED's route round the chart (autopilot.guided_route)."""
        s = self.mission.s
        return RouteSettings(s.safety_radius_m, s.homing_resolution_m, s.mission.planning_margin_m,
                             s.mission.homing_turn_radius_m, s.potential, s.los, s.mission.replan_period_s,
                             s.mission.wait_lookahead_m, s.mission.clear_recheck_s)

    def _guided_clear(self, t: float, pos: np.ndarray, psi: float, psi_d: float) -> float:
        """GUIDED's transit steers for the point where autopilot.guided_route finds the line and the turn onto it
        clear of the chart (else it goes round); a turn of more than 90 deg onto it goes the way whose turning
        disc (MIS_HOME_TURN_R) keeps clear of the chart and the platform (guidance.goto.clear_turn). Sent at the
        start to a point behind it, a vehicle at cruise speed turned the short way into the obstacle beside it
        (sweep variations 2#3 and 1319#1, 20-40 s in; plant 2#3). (Also keeping every course clear, as SURFACE
        and HOLD then did with Mission.clear_course, was tried: a course to a point 12 m from obstacle 0 passed it at
        the safety radius, the heading asked toggled across it, and the rudder's effect check took full rudder
        against the turn still under way for a lost rudder.)"""
        return clear_turn(pos, psi, psi_d, self.cfg.mission.homing_turn_radius_m,
                          (*self.mission.obstacles, *self._platform_keepout(t)), self.mission.s.safety_radius_m)

    def _platform_keepout(self, t: float) -> tuple[Circle, ...]:
        """The platform as a keep-out of the homing safety radius round the dock estimate (none without one)."""
        dp = self.dock.pose(t)
        if dp is None:
            return ()
        return (Circle((float(dp.position_ned[0]), float(dp.position_ned[1])), self.mission.s.safety_radius_m),)

    def _weathervane(self, t: float, target: np.ndarray, pos: np.ndarray, current: np.ndarray, u_w: float,
                     surge: tuple[float, float, float], dt: float) -> tuple[float, float]:
        """GUIDED's hold in a current (guidance.goto.station_keep): the heading and the propeller speed, the surge
        model solved on the speed through the water the DVL's water track measures (else the model's): it
        brakes a vehicle that arrives fast (coasting, the 5.4 t hull overshot the point by 10 m at 0.3 m/s),
        and ahead it settles at the straight-run speed of the demand (astern only to brake: GUID_STN_BRAKE).
        The stern plane is the slow depth law's (_guidance, autopilot.control.slow_depth)."""
        g = self.cfg.guided
        station = StationSettings(g.station_gain_1_s, g.station_max_ground_m_s, g.station_max_off_rad, g.min_speed_m_s,
                                  g.max_speed_m_s)
        cmd = station_keep(pos, target, current, station)
        u = self.water_track.speed(t, u_w)
        # astern only to brake an arrival faster than the demand by more than GUID_STN_BRAKE: astern thrust
        # takes the rudder's authority, and braking at every small excess lost the heading in the hold
        margin = g.station_brake_margin_m_s
        if cmd.speed_m_s < math.hypot(current[0], current[1]):  # ahead of the point, falling back: GUID_STN_FALLBRK
            margin = g.station_fall_brake_margin_m_s
        brake = u > cmd.speed_m_s + margin
        return cmd.psi_d_rad, self._guided_rpm(cmd.speed_m_s, u, surge, dt, astern=brake)

    def _guided_rpm(self, speed_d_m_s: float, u_w: float, surge: tuple[float, float, float], dt: float,
                    astern: bool = True) -> float:
        """The propeller speed for GUIDED's speed through the water: the surge model solved (guidance.goto), no
        faster than the propeller can follow, so that the surge model (fed the command) stays with it; not astern
        unless `astern`."""
        g = self.cfg.guided
        rpm = rpm_for_speed(speed_d_m_s, u_w, surge, g.speed_tc_s, -g.astern_rpm if astern else 0.0,
                            self.cfg.mission.cruise_rpm)
        step = self.vehicle.prop_rate_rpm_s * dt
        return min(self.last_command[4] + step, max(self.last_command[4] - step, rpm))

    def _current_body_ne(self, yaw: float) -> tuple[float, float]:
        """The estimated current's horizontal body components (surge, sway; zero until the filter is
        initialised)."""
        if not self.ekf.initialised:
            return 0.0, 0.0
        cn, ce = self.ekf.x[2:4].tolist()
        cy, sy = math.cos(yaw), math.sin(yaw)
        return cy * cn + sy * ce, -sy * cn + cy * ce

    def _hold(self, psi: float, depth: float) -> tuple[float, float]:
        if self.hold_psi is None or self.hold_depth is None:  # both or neither: they are set together
            self.hold_psi, self.hold_depth = psi, depth
        return self.hold_psi, self.hold_depth

    def _circle(self, t: float, pos: np.ndarray, psi: float, depth: float, events: list[str],
                about: np.ndarray | None = None) -> tuple[float, float]:
        """HOLD with a position: circle at the depth where the hold began, MIS_LOITER_R in radius, about `about`
        when it is given and that disc is clear (guidance.hold.loiter_circle: GUIDED's point), else through the
        vehicle's position and along its heading, on the side the chart leaves clearer (guidance.hold); while
        neither side is clear, the least turn from the heading it has whose sweep and course keep clear of the
        chart (guidance.hold.keep_clear_heading) until one is. A hull steered by its fins cannot stop and keep its
        depth; HOLD's straight course ran a mission that ended in HOLD into obstacle 0 50 s later
        (tests/test_gcs_raw.py). The platform, when there is a dock estimate, is a keep-out of the homing safety
        radius, as for a docking hold (Mission._hold_without_path)."""
        if self.hold_psi is None or self.hold_depth is None:
            self.hold_psi, self.hold_depth = psi, depth
        # turned as homing turns (MIS_HOME_RATE): at control.toml's 3 deg/s a hold taken 34 m from obstacle 0,
        # heading for it, turned away 2.4 m from it (tests/test_hold.py)
        self.steering.heading_ref_rate_max = self.mission.homing_rate_max()
        if self.hold_circle is None and (found := self._clear_found(t)) is not None:
            return found, self.hold_depth  # searched less than MIS_CLEAR_S ago: the heading it gave
        if self.hold_circle is None:
            safety = self.mission.s.safety_radius_m
            platform = self._platform_keepout(t)
            radius = self.cfg.mission.loiter_radius_m
            # the disc clear by the homing safety radius and the ring's tracking error (a 40 m loiter ring was
            # flown 32-48 m out in the 0.2 m/s current: the lookahead's quarter of the radius)
            chart, need = (*self.mission.obstacles, *platform), safety + 0.25 * radius
            self.hold_circle = None if about is None else loiter_circle(about, pos, psi, radius, chart, need)
            where = "" if self.hold_circle is None else " about the point"
            if self.hold_circle is None:
                self.hold_circle = hold_circle(pos, psi, radius, chart, need)
            if self.hold_circle is None:  # from the heading it has, the turn whose sweep and course keep clear
                psi_c = keep_clear_heading(pos, psi, chart, self.cfg.mission.homing_turn_radius_m,
                                           self.cfg.mission.wait_lookahead_m, safety)
                self._clear_search = (t, psi_c)
                return psi_c, self.hold_depth
            events.append(f"hold: circling {radius:.0f} m to {'starboard' if self.hold_circle.clockwise else 'port'}"
                          f"{where}")
        c = self.hold_circle
        look = orbit_lookahead(self.sequencer.los.lookahead_m, c.radius_m)
        return orbit_heading(pos, c.center_ne, c.radius_m, look, c.clockwise), self.hold_depth

    def _surface_course(self, t: float, pos: np.ndarray, psi: float, course: float) -> float:
        """SURFACE's course while it rises: the one it was entered on while the turn onto it and the course ahead
        (autopilot.toml wait_lookahead_m) keep the homing safety radius from the chart and the platform, else the
        least turn from the heading it has that does, held from then on (guidance.hold.keep_course), turned as
        homing turns. Checked every MIS_CLEAR_S (_clear_found), the course held in between."""
        self.steering.heading_ref_rate_max = self.mission.homing_rate_max()
        if (found := self._clear_found(t)) is not None:
            return found
        m = self.cfg.mission
        self.hold_psi = keep_course(pos, psi, course, (*self.mission.obstacles, *self._platform_keepout(t)),
                                    m.homing_turn_radius_m, m.wait_lookahead_m, self.mission.s.safety_radius_m)
        self._clear_search = (t, self.hold_psi)
        return self.hold_psi

    def _clear_found(self, t: float) -> float | None:
        """The heading the last search of the chart gave (HOLD's keep-clear heading while no circle is clear,
        SURFACE's course) while it is less than MIS_CLEAR_S old, else None: search again. A search checks up to
        25 turns against the chart (guidance.hold.keep_clear_heading, 9 ms on a slow host); asked every tick, it
        made the real-time loop 22 ticks late after arming in HOLD 17 m from the default start, where no circle is
        clear (tests/test_gcs_mavproxy.py)."""
        s = self._clear_search
        if s is None or not 0.0 <= t - s[0] < self.cfg.mission.clear_recheck_s:
            return None
        return s[1]

    def _neutral(self) -> tuple[float, float, float, float, float]:
        return (0.0, 0.0, 0.0, 0.0, 0.0)

    def _out(self, cmd: tuple[float, float, float, float, float], events: list[str]) -> TickOutput:
        self.last_command = cmd
        return TickOutput(cmd, self.mode, events)

    def on_fin_status(self, t: float, measured: tuple[float, float, float, float], faults: int) -> None:
        self.fins.on_status(t, measured, self.last_command[:4], faults)
