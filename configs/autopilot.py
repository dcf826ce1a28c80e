"""Load and validate configs/autopilot.toml (loop, links, mission, failsafes)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml

DEFAULT_AUTOPILOT = CONFIG_DIR / "autopilot.toml"
ACTIONS = ("surface", "hold", "continue")
SIGNING = ("required", "optional")
MAX_STREAM_HZ = 50.0  # the fastest telemetry stream, from the config or a ground station's request


@dataclass(frozen=True)
class MissionConfig:
    cruise_rpm: float
    docking_rpm: float
    slow_down_distance_m: float
    approach_distance_m: float
    approach_radius_m: float
    cruise_depth_m: float
    planning_margin_m: float
    replan_period_s: float
    terminal_distance_m: float
    terminal_lookahead_min_m: float
    terminal_lookahead_max_m: float
    terminal_lookahead_gain: float
    terminal_max_intercept_rad: float
    terminal_predict_max_s: float
    terminal_current_filter_s: float
    terminal_heading_ref_omega_rad_s: float
    terminal_heading_ref_rate_max_rad_s: float
    terminal_setpoint_tau_s: float
    terminal_setpoint_rate_tau_s: float
    terminal_fix_velocity_noise_m_s_sqrt_s: float
    terminal_fix_dvl_velocity_noise_m_s_sqrt_s: float
    terminal_fix_bias_walk_m_s_sqrt_s: float
    terminal_fix_initial_bias_sigma_m_s: float
    terminal_fix_gate: float
    terminal_fix_max_age_s: float
    terminal_fix_sigma_floor_m: float
    terminal_fix_coast_sigma_m: float
    terminal_bias_gain: float
    terminal_max_crab_rad: float
    terminal_max_rpm: float
    terminal_rpm: float
    homing_turn_radius_m: float = 25.0
    homing_heading_ref_rate_max_rad_s: float = 0.0  # 0: control.toml's heading rate limit
    homing_replan_shift_m: float = 0.0  # 0: never replan homing
    loiter_radius_m: float = 40.0  # HOLD's circle, and a loiter item's without a radius
    clear_recheck_s: float = 1.0  # HOLD's circle and keep-clear heading, SURFACE's course: searched this often
    max_approaches: int = 1  # approaches to the entrance before the last one is flown whatever it predicts
    abort_check_distance_m: float = 0.0  # the nose this close to the entrance plane: the funnel is checked ...
    abort_commit_distance_m: float = 0.0  # ... until this close (then committed)
    abort_lateral_m: float = math.inf  # the nose this far off the axis (m) in that stretch: abort
    abort_heading_rad: float = math.inf  # or the heading this far off the axis
    # or the nose farther off the axis than the largest terminal intercept can bring onto it this far before the
    # entrance (inf: off)
    abort_align_m: float = math.inf
    abort_fix_age_s: float = 10.0  # at the commit point, no terminal-homing fix for this long: abort
    backoff_lateral_m: float = 30.0  # an aborted approach turns away until this far off the axis, then homes again
    terminal_pursuit_margin_m: float = math.inf  # the lookahead is at most the distance to go plus this (inf: off)
    wait_lookahead_m: float = 0.0  # waiting for the dock: the course this far ahead must clear the chart (0: off)


@dataclass(frozen=True)
class FailsafeConfig:
    nav_silence_s: float
    nav_sigma_m: float
    fin_status_timeout_s: float
    fin_mismatch_rad: float
    fin_mismatch_s: float
    max_depth_m: float
    depth_stuck_samples: int
    prop_loss_ratio: float
    prop_loss_s: float
    brake_rpm: float
    surface_rpm: float
    surfaced_depth_m: float
    surfaced_hysteresis_m: float
    action_nav: str
    action_fin: str
    action_depth: str
    action_prop: str
    gcs_timeout_s: float
    action_gcs: str
    pilot_timeout_s: float = 1.0
    action_fence: str = "surface"
    steer_check_s: float = 0.0  # 0: the rudder's effect is not checked
    steer_min_turn_rad: float = 0.0
    steer_min_speed_m_s: float = 0.7
    heading_step_rad: float = 0.0  # 0: the step checks are off
    depth_step_m: float = 0.0
    step_confirm: int = 5


@dataclass(frozen=True)
class GuidedConfig:
    gain_1_s: float
    decel_m_s2: float
    max_speed_m_s: float
    min_speed_m_s: float
    speed_tc_s: float
    astern_rpm: float
    extend_m: float
    extend_rad: float
    back_rad: float
    accept_radius_m: float
    hold_radius_m: float
    depth_band_m: float
    stop_speed_m_s: float
    hold_speed_m_s: float
    station_current_m_s: float
    station_gain_1_s: float
    station_max_ground_m_s: float
    station_max_off_rad: float
    station_arrive_off_rad: float
    station_accept_m: float
    station_approach_m: float
    station_stage_m: float
    station_cone_rad: float
    station_brake_margin_m_s: float
    station_fall_brake_margin_m_s: float
    water_track_tc_s: float
    water_track_max_age_s: float


STREAMS = ("extended_status", "position", "extra1", "extra2", "rc_channels", "raw_controller")


@dataclass(frozen=True)
class GcsConfig:
    urls: tuple[str, ...]
    system_id: int
    origin_lat_deg: float
    origin_lon_deg: float
    mission_capacity: int
    mission_max_range_m: float
    signing_key_file: Path | None
    signing: str  # SIGNING: what happens to unsigned state-changing messages when there is a key
    stream_hz: dict[str, float]  # STREAMS -> rate (0 = off)


@dataclass(frozen=True)
class AutopilotConfig:
    path: str
    vehicle_file: Path
    chart_file: Path
    rate_hz: float
    lockstep: bool
    sim_url: str
    can_profile: str
    surface_pressure_hpa: float
    water_density_kg_m3: float
    mission: MissionConfig
    failsafe: FailsafeConfig
    gcs: GcsConfig
    guided: GuidedConfig


def _boolean(t: Table, name: str) -> bool:
    v = t.raw(name)
    if not isinstance(v, bool):
        raise ConfigError(t.path, t.key(name), f"expected true or false, got {v!r}")
    return v


def _file(root: Table, name: str) -> Path:
    rel = root.string(name)
    p = (CONFIG_DIR / rel).resolve()
    if not p.is_file():
        raise ConfigError(root.path, name, f"{rel} does not exist under {CONFIG_DIR}")
    return p


def _gcs(t: Table) -> GcsConfig:
    urls = t.raw("urls")
    if not isinstance(urls, list) or not all(isinstance(u, str) and u for u in urls):
        raise ConfigError(t.path, t.key("urls"), f"expected a list of connection strings, got {urls!r}")
    sid = t.integer("system_id", 1, 255)
    key = t.string("signing_key_file")
    st = t.table("streams")
    streams = {name: st.number(f"{name}_hz", 0.0, MAX_STREAM_HZ) for name in STREAMS}
    st.finish()
    cfg = GcsConfig(urls=tuple(urls), system_id=sid, origin_lat_deg=t.number("origin_lat_deg", -89.0, 89.0),
                    origin_lon_deg=t.number("origin_lon_deg", -180.0, 180.0),
                    mission_capacity=t.integer("mission_capacity", 1, 10000),
                    mission_max_range_m=t.number("mission_max_range_m", 10.0, 1e6),
                    signing_key_file=(Path(key).expanduser() if key else None),
                    signing=t.string("signing", SIGNING), stream_hz=streams)
    t.finish()
    return cfg


def _mission(ms: Table, path: Path) -> MissionConfig:
    """[mission]: speeds, the approach, terminal homing, aborts and retries."""
    mission = MissionConfig(
        cruise_rpm=ms.number("cruise_rpm", 100.0, 1500.0),
        docking_rpm=ms.number("docking_rpm", 100.0, 1500.0),
        slow_down_distance_m=ms.number("slow_down_distance_m", 5.0, 1000.0),
        approach_distance_m=ms.number("approach_distance_m", 10.0, 5000.0),
        approach_radius_m=ms.number("approach_radius_m", 1.0, 500.0),
        cruise_depth_m=ms.number("cruise_depth_m", 0.0, 500.0),
        planning_margin_m=ms.number("planning_margin_m", 0.0, 5000.0),
        replan_period_s=ms.number("replan_period_s", 0.1, 3600.0),
        terminal_distance_m=ms.number("terminal_distance_m", 1.0, 1000.0),
        terminal_lookahead_min_m=ms.number("terminal_lookahead_min_m", 1.0, 500.0),
        terminal_lookahead_max_m=ms.number("terminal_lookahead_max_m", 1.0, 500.0),
        terminal_lookahead_gain=ms.number("terminal_lookahead_gain", 0.0, 10.0),
        terminal_max_intercept_rad=math.radians(ms.number("terminal_max_intercept_deg", 1.0, 89.0)),
        terminal_predict_max_s=ms.number("terminal_predict_max_s", 0.0, 600.0),
        terminal_current_filter_s=ms.number("terminal_current_filter_s", 0.01, 3600.0),
        terminal_heading_ref_omega_rad_s=ms.number("terminal_heading_ref_omega_rad_s", 0.01, 5.0),
        terminal_heading_ref_rate_max_rad_s=math.radians(ms.number("terminal_heading_ref_rate_max_deg_s", 0.1, 90.0)),
        terminal_setpoint_tau_s=ms.number("terminal_setpoint_tau_s", 0.0, 5.0),
        terminal_setpoint_rate_tau_s=ms.number("terminal_setpoint_rate_tau_s", 0.0, 30.0),
        terminal_fix_velocity_noise_m_s_sqrt_s=ms.number("terminal_fix_velocity_noise_m_s_sqrt_s", 0.0, 10.0),
        terminal_fix_dvl_velocity_noise_m_s_sqrt_s=ms.number("terminal_fix_dvl_velocity_noise_m_s_sqrt_s", 0.0, 10.0),
        terminal_fix_bias_walk_m_s_sqrt_s=ms.number("terminal_fix_bias_walk_m_s_sqrt_s", 0.0, 10.0),
        terminal_fix_initial_bias_sigma_m_s=ms.number("terminal_fix_initial_bias_sigma_m_s", 0.0, 10.0),
        terminal_fix_gate=ms.number("terminal_fix_gate", 0.1, 1e4),
        terminal_fix_max_age_s=ms.number("terminal_fix_max_age_s", 0.1, 600.0),
        terminal_fix_sigma_floor_m=ms.number("terminal_fix_sigma_floor_m", 0.0, 100.0),
        terminal_fix_coast_sigma_m=ms.number("terminal_fix_coast_sigma_m", 0.0, 10.0),
        terminal_bias_gain=ms.number("terminal_bias_gain", 0.0, 2.0),
        terminal_max_crab_rad=math.radians(ms.number("terminal_max_crab_deg", 0.0, 60.0)),
        terminal_max_rpm=ms.number("terminal_max_rpm", 100.0, 1500.0),
        terminal_rpm=ms.number("terminal_rpm", 100.0, 1500.0),
        homing_turn_radius_m=ms.number("homing_turn_radius_m", 1.0, 500.0),
        homing_heading_ref_rate_max_rad_s=math.radians(ms.number("homing_heading_ref_rate_max_deg_s", 0.0, 90.0)),
        homing_replan_shift_m=ms.number("homing_replan_shift_m", 0.0, 1000.0),
        loiter_radius_m=ms.number("loiter_radius_m", 10.0, 1000.0),
        clear_recheck_s=ms.number("clear_recheck_s", 0.0, 60.0, 1.0),
        max_approaches=ms.integer("max_approaches", 1, 20),
        abort_check_distance_m=ms.number("abort_check_distance_m", 0.0, 200.0),
        abort_commit_distance_m=ms.number("abort_commit_distance_m", 0.0, 200.0),
        abort_lateral_m=ms.number("abort_lateral_m", 0.01, 100.0),
        abort_heading_rad=math.radians(ms.number("abort_heading_deg", 0.1, 180.0)),
        abort_align_m=ms.number("abort_align_m", 0.0, 100.0) if ms.has("abort_align_m") else math.inf,
        abort_fix_age_s=ms.number("abort_fix_age_s", 1.0, 600.0),
        backoff_lateral_m=ms.number("backoff_lateral_m", 5.0, 500.0),
        terminal_pursuit_margin_m=(ms.number("terminal_pursuit_margin_m", 0.0, 500.0)
                                   if ms.has("terminal_pursuit_margin_m") else math.inf),
        wait_lookahead_m=ms.number("wait_lookahead_m", 0.0, 500.0, 0.0),
    )
    if mission.abort_commit_distance_m > mission.abort_check_distance_m:
        raise ConfigError(path, "mission.abort_commit_distance_m", "must be <= abort_check_distance_m")
    if mission.terminal_lookahead_max_m < mission.terminal_lookahead_min_m:
        raise ConfigError(path, "mission.terminal_lookahead_max_m", "must be >= terminal_lookahead_min_m")
    return mission


def _failsafe(fs: Table) -> FailsafeConfig:
    """[failsafe]: the triggers and their actions."""
    return FailsafeConfig(
        nav_silence_s=fs.number("nav_silence_s", 1.0, 3600.0),
        nav_sigma_m=fs.number("nav_sigma_m", 0.1, 10000.0),
        fin_status_timeout_s=fs.number("fin_status_timeout_s", 0.02, 60.0),
        fin_mismatch_rad=math.radians(fs.number("fin_mismatch_deg", 0.1, 45.0)),
        fin_mismatch_s=fs.number("fin_mismatch_s", 0.02, 60.0),
        max_depth_m=fs.number("max_depth_m", 1.0, 6000.0),
        depth_stuck_samples=fs.integer("depth_stuck_samples", 2, 10000),
        prop_loss_ratio=fs.number("prop_loss_ratio", 0.0, 1.0),
        prop_loss_s=fs.number("prop_loss_s", 1.0, 3600.0),
        brake_rpm=fs.number("brake_rpm", 0.0, 1500.0),
        surface_rpm=fs.number("surface_rpm", 0.0, 1500.0),
        surfaced_depth_m=fs.number("surfaced_depth_m", 0.0, 10.0),
        surfaced_hysteresis_m=fs.number("surfaced_hysteresis_m", 0.1, 50.0),
        action_nav=fs.string("action_nav", ACTIONS),
        action_fin=fs.string("action_fin", ACTIONS),
        action_depth=fs.string("action_depth", ACTIONS),
        action_prop=fs.string("action_prop", ACTIONS),
        gcs_timeout_s=fs.number("gcs_timeout_s", 1.0, 3600.0),
        action_gcs=fs.string("action_gcs", ACTIONS),
        pilot_timeout_s=fs.number("pilot_timeout_s", 0.1, 60.0),
        action_fence=fs.string("action_fence", ACTIONS),
        steer_check_s=fs.number("steer_check_s", 0.0, 600.0),
        steer_min_turn_rad=math.radians(fs.number("steer_min_turn_deg", 0.0, 180.0)),
        steer_min_speed_m_s=fs.number("steer_min_speed_m_s", 0.1, 5.0),
        heading_step_rad=math.radians(fs.number("heading_step_deg", 0.0, 180.0)),
        depth_step_m=fs.number("depth_step_m", 0.0, 100.0),
        step_confirm=fs.integer("step_confirm", 1, 1000),
    )


def _guided(gd: Table, path: Path) -> GuidedConfig:
    """[guided]: GUIDED's go-to and hold."""
    guided = GuidedConfig(gain_1_s=gd.number("gain_1_s", 0.001, 1.0),
                          decel_m_s2=gd.number("decel_m_s2", 0.001, 1.0),
                          max_speed_m_s=gd.number("max_speed_m_s", 0.1, 3.0),
                          min_speed_m_s=gd.number("min_speed_m_s", 0.0, 1.0),
                          speed_tc_s=gd.number("speed_tc_s", 0.5, 600.0),
                          astern_rpm=gd.number("astern_rpm", 0.0, 1500.0),
                          extend_m=gd.number("extend_m", 0.0, 500.0),
                          extend_rad=math.radians(gd.number("extend_deg", 10.0, 180.0)),
                          back_rad=math.radians(gd.number("back_deg", 0.0, 90.0)),
                          accept_radius_m=gd.number("accept_radius_m", 0.5, 100.0),
                          hold_radius_m=gd.number("hold_radius_m", 0.5, 500.0),
                          depth_band_m=gd.number("depth_band_m", 0.1, 50.0),
                          stop_speed_m_s=gd.number("stop_speed_m_s", 0.0, 1.0),
                          hold_speed_m_s=gd.number("hold_speed_m_s", 0.01, 3.0),
                          station_current_m_s=gd.number("station_current_m_s", 0.0, 2.0),
                          station_gain_1_s=gd.number("station_gain_1_s", 0.0, 1.0),
                          station_max_ground_m_s=gd.number("station_max_ground_m_s", 0.01, 1.0),
                          station_max_off_rad=math.radians(gd.number("station_max_off_deg", 0.0, 90.0)),
                          station_arrive_off_rad=math.radians(gd.number("station_arrive_off_deg", 0.0, 180.0)),
                          station_accept_m=gd.number("station_accept_m", 0.5, 100.0),
                          station_approach_m=gd.number("station_approach_m", 0.0, 500.0),
                          station_stage_m=gd.number("station_stage_m", 0.0, 500.0),
                          station_cone_rad=math.radians(gd.number("station_cone_deg", 0.0, 89.0)),
                          station_brake_margin_m_s=gd.number("station_brake_margin_m_s", 0.0, 3.0),
                          station_fall_brake_margin_m_s=gd.number("station_fall_brake_margin_m_s", 0.0, 3.0),
                          water_track_tc_s=gd.number("water_track_tc_s", 0.0, 600.0),
                          water_track_max_age_s=gd.number("water_track_max_age_s", 0.1, 60.0))
    if guided.hold_radius_m < max(guided.accept_radius_m, guided.station_accept_m):
        raise ConfigError(path, "guided.hold_radius_m", "must be >= accept_radius_m and station_accept_m")
    if guided.min_speed_m_s >= guided.max_speed_m_s:
        raise ConfigError(path, "guided.min_speed_m_s", "must be below max_speed_m_s")
    return guided


def load_autopilot(path: Path | str = DEFAULT_AUTOPILOT, data: dict[str, Any] | None = None) -> AutopilotConfig:
    """Read and validate the autopilot file; a missing, misspelt or out-of-range key raises ConfigError naming
    the key and the file."""
    path = Path(path)
    root = Table(read_toml(path) if data is None else data, path)
    lp, ln, sn, ms, fs = (root.table(k) for k in ("loop", "links", "sensors", "mission", "failsafe"))
    mission = _mission(ms, path)
    failsafe = _failsafe(fs)
    gd = root.table("guided")
    guided = _guided(gd, path)
    gcs = _gcs(root.table("gcs"))
    cfg = AutopilotConfig(
        path=str(path),
        vehicle_file=_file(root, "vehicle"),
        chart_file=_file(root, "chart"),
        rate_hz=lp.number("rate_hz", 10.0, 200.0),
        lockstep=_boolean(lp, "lockstep"),
        sim_url=ln.string("sim_url"),
        can_profile=ln.string("can_profile"),
        surface_pressure_hpa=sn.number("surface_pressure_hpa", 800.0, 1200.0),
        water_density_kg_m3=sn.number("water_density_kg_m3", 990.0, 1050.0),
        mission=mission,
        failsafe=failsafe,
        gcs=gcs,
        guided=guided,
    )
    for t in (lp, ln, sn, ms, fs, gd, root):
        t.finish()
    if mission.docking_rpm > mission.cruise_rpm:
        raise ConfigError(path, "mission.docking_rpm", "the docking speed must not exceed the cruise speed")
    if mission.terminal_max_rpm < mission.docking_rpm:
        raise ConfigError(path, "mission.terminal_max_rpm", "must be >= docking_rpm")
    if not mission.docking_rpm <= mission.terminal_rpm <= mission.terminal_max_rpm:
        raise ConfigError(path, "mission.terminal_rpm", "must be within [docking_rpm, terminal_max_rpm]")
    return cfg
