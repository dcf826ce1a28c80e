"""The ground station's view of the configuration: every tunable as a named, typed MAVLink parameter.

Each parameter is a key of one of the config files (the single source of truth of its value and of its
bounds): the table below only names it. Names are at most 16 characters (PARAM_VALUE's param_id). A number
becomes a REAL32 parameter, a choice among strings an INT32 index into its choices
(listed in `CHOICES`), and a list one parameter per element (suffix 1, 2, ...). The bounds are the loaders':
a write is validated by re-reading the changed document with the file's own loader."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from configs.autopilot import ACTIONS, SIGNING
from configs.control import LAWS
from configs.los import SWITCHING

SOURCES = ("autopilot", "control", "los", "docking", "homing")

# (name or name prefix for a list, source file, dotted key)
_TABLE: tuple[tuple[str, str, str], ...] = (
    ("CTL_LAW", "control", "law"),
    ("CTL_MIN_SPEED", "control", "schedule.min_speed_m_s"),
    ("CTL_SPEED_BIN", "control", "schedule.speed_bin_m_s"),
    ("CTL_SLOWZ_BW", "control", "slow_depth.bandwidth_rad_s"),
    ("CTL_SLOWZ_ZETA", "control", "slow_depth.damping"),
    ("CTL_SLOWZ_RATE", "control", "slow_depth.rate_limit_deg_s"),
    *((f"{p}_{n}", "control", f"{s}.{k}") for p, s, rate in (("HDG", "heading", "ref_rate_max_deg_s"),
                                                              ("DEP", "depth", "ref_rate_max_m_s"))
      for n, k in (("POLE", "poles"), ("SMC_K_DEG", "smc_k_deg"), ("SMC_PHI", "smc_phi"),
                   ("REF_OMEGA", "ref_omega_rad_s"), ("REF_RATE", rate), ("ST_K1", "st_k1"), ("ST_K2", "st_k2"),
                   ("SDRE_Q", "sdre_q"), ("SDRE_R", "sdre_r"), ("SDRE_K1", "sdre_k1"), ("SDRE_K2", "sdre_k2"))),
    ("LOS_LOOKAHEAD", "los", "lookahead_m"),
    ("LOS_ACCEPT_R", "los", "acceptance_radius_m"),
    ("LOS_SWITCHING", "los", "switching"),
    ("LOS_KI", "los", "integral_gain"),
    ("LOS_KI_LIMIT", "los", "integral_limit_m"),
    ("DCK_W1_", "docking", "weights.first"),
    ("DCK_W2_", "docking", "weights.second"),
    ("DCK_VALLEY_R", "docking", "switch.valley_radius_m"),
    ("DCK_BLEND_S", "docking", "switch.blend_time_s"),
    ("DCK_TURN_R", "docking", "path.turn_radius_m"),
    ("DCK_STEP_S", "docking", "path.step_s"),
    ("DCK_ARRIVE_R", "docking", "path.arrive_radius_m"),
    ("DCK_MAX_T", "docking", "path.max_time_s"),
    ("DCK_CAPTURE_R", "docking", "path.capture_radius_m"),
    ("DCK_WP_SPACING", "docking", "path.waypoint_spacing_m"),
    ("DCK_ALIGN_D", "docking", "path.align_distance_m"),
    ("HOM_RES", "homing", "resolution_m"),
    ("HOM_SAFETY_R", "homing", "safety_radius_m"),
    ("HOM_K_ATT", "homing", "k_att"),
    ("HOM_K_REP", "homing", "k_rep"),
    ("HOM_INFLUENCE", "homing", "influence_m"),
    ("HOM_REP_W", "homing", "repulsive_weight"),
    ("MIS_CRUISE_RPM", "autopilot", "mission.cruise_rpm"),
    ("MIS_DOCK_RPM", "autopilot", "mission.docking_rpm"),
    ("MIS_SLOW_DIST", "autopilot", "mission.slow_down_distance_m"),
    ("MIS_APPR_DIST", "autopilot", "mission.approach_distance_m"),
    ("MIS_APPR_R", "autopilot", "mission.approach_radius_m"),
    ("MIS_CRUISE_DEPTH", "autopilot", "mission.cruise_depth_m"),
    ("MIS_PLAN_MARGIN", "autopilot", "mission.planning_margin_m"),
    ("MIS_REPLAN_S", "autopilot", "mission.replan_period_s"),
    ("MIS_TERM_DIST", "autopilot", "mission.terminal_distance_m"),
    ("MIS_HOME_TURN_R", "autopilot", "mission.homing_turn_radius_m"),
    ("MIS_HOME_RATE", "autopilot", "mission.homing_heading_ref_rate_max_deg_s"),
    ("MIS_HOME_SHIFT", "autopilot", "mission.homing_replan_shift_m"),
    ("MIS_LOITER_R", "autopilot", "mission.loiter_radius_m"),
    ("MIS_CLEAR_S", "autopilot", "mission.clear_recheck_s"),
    ("MIS_APPROACHES", "autopilot", "mission.max_approaches"),
    ("MIS_ABORT_DIST", "autopilot", "mission.abort_check_distance_m"),
    ("MIS_COMMIT_DIST", "autopilot", "mission.abort_commit_distance_m"),
    ("MIS_ABORT_LAT", "autopilot", "mission.abort_lateral_m"),
    ("MIS_ABORT_HDG", "autopilot", "mission.abort_heading_deg"),
    ("MIS_ABORT_ALIGN", "autopilot", "mission.abort_align_m"),
    ("MIS_BACKOFF_LAT", "autopilot", "mission.backoff_lateral_m"),
    ("MIS_ABORT_FIX_S", "autopilot", "mission.abort_fix_age_s"),
    ("TRM_LA_MIN", "autopilot", "mission.terminal_lookahead_min_m"),
    ("TRM_LA_MAX", "autopilot", "mission.terminal_lookahead_max_m"),
    ("TRM_LA_GAIN", "autopilot", "mission.terminal_lookahead_gain"),
    ("TRM_MAX_ICPT_DEG", "autopilot", "mission.terminal_max_intercept_deg"),
    ("TRM_PURSUIT_M", "autopilot", "mission.terminal_pursuit_margin_m"),
    ("TRM_PREDICT_S", "autopilot", "mission.terminal_predict_max_s"),
    ("TRM_CURRENT_TC_S", "autopilot", "mission.terminal_current_filter_s"),
    ("TRM_HDG_OMEGA", "autopilot", "mission.terminal_heading_ref_omega_rad_s"),
    ("TRM_HDG_RATE", "autopilot", "mission.terminal_heading_ref_rate_max_deg_s"),
    ("TRM_SP_TAU", "autopilot", "mission.terminal_setpoint_tau_s"),
    ("TRM_SP_RATE_TAU", "autopilot", "mission.terminal_setpoint_rate_tau_s"),
    ("TRM_FIX_VEL_NS", "autopilot", "mission.terminal_fix_velocity_noise_m_s_sqrt_s"),
    ("TRM_FIX_DVL_NS", "autopilot", "mission.terminal_fix_dvl_velocity_noise_m_s_sqrt_s"),
    ("TRM_FIX_BIAS_RW", "autopilot", "mission.terminal_fix_bias_walk_m_s_sqrt_s"),
    ("TRM_FIX_BIAS0", "autopilot", "mission.terminal_fix_initial_bias_sigma_m_s"),
    ("TRM_FIX_GATE", "autopilot", "mission.terminal_fix_gate"),
    ("TRM_FIX_MAX_AGE", "autopilot", "mission.terminal_fix_max_age_s"),
    ("TRM_FIX_SIG_MIN", "autopilot", "mission.terminal_fix_sigma_floor_m"),
    ("TRM_FIX_COAST", "autopilot", "mission.terminal_fix_coast_sigma_m"),
    ("TRM_BIAS_GAIN", "autopilot", "mission.terminal_bias_gain"),
    ("TRM_MAX_CRAB_DEG", "autopilot", "mission.terminal_max_crab_deg"),
    ("TRM_MAX_RPM", "autopilot", "mission.terminal_max_rpm"),
    ("TRM_RPM", "autopilot", "mission.terminal_rpm"),
    ("FS_NAV_SILENCE", "autopilot", "failsafe.nav_silence_s"),
    ("FS_NAV_SIGMA", "autopilot", "failsafe.nav_sigma_m"),
    ("FS_FIN_TIMEOUT", "autopilot", "failsafe.fin_status_timeout_s"),
    ("FS_FIN_MISM_DEG", "autopilot", "failsafe.fin_mismatch_deg"),
    ("FS_FIN_MISM_S", "autopilot", "failsafe.fin_mismatch_s"),
    ("FS_STEER_S", "autopilot", "failsafe.steer_check_s"),
    ("FS_STEER_DEG", "autopilot", "failsafe.steer_min_turn_deg"),
    ("FS_STEER_SPEED", "autopilot", "failsafe.steer_min_speed_m_s"),
    ("FS_MAX_DEPTH", "autopilot", "failsafe.max_depth_m"),
    ("FS_DEPTH_STUCK", "autopilot", "failsafe.depth_stuck_samples"),
    ("FS_HDG_STEP_DEG", "autopilot", "failsafe.heading_step_deg"),
    ("FS_DEPTH_STEP", "autopilot", "failsafe.depth_step_m"),
    ("FS_STEP_CONFIRM", "autopilot", "failsafe.step_confirm"),
    ("FS_PROP_RATIO", "autopilot", "failsafe.prop_loss_ratio"),
    ("FS_PROP_S", "autopilot", "failsafe.prop_loss_s"),
    ("FS_BRAKE_RPM", "autopilot", "failsafe.brake_rpm"),
    ("FS_SURFACE_RPM", "autopilot", "failsafe.surface_rpm"),
    ("FS_SURF_DEPTH", "autopilot", "failsafe.surfaced_depth_m"),
    ("FS_SURF_HYST", "autopilot", "failsafe.surfaced_hysteresis_m"),
    ("FS_GCS_TIMEOUT", "autopilot", "failsafe.gcs_timeout_s"),
    ("FS_NAV_ACTION", "autopilot", "failsafe.action_nav"),
    ("FS_FIN_ACTION", "autopilot", "failsafe.action_fin"),
    ("FS_DEPTH_ACTION", "autopilot", "failsafe.action_depth"),
    ("FS_PROP_ACTION", "autopilot", "failsafe.action_prop"),
    ("FS_GCS_ACTION", "autopilot", "failsafe.action_gcs"),
    ("FS_PILOT_TIMEOUT", "autopilot", "failsafe.pilot_timeout_s"),
    ("FS_FENCE_ACTION", "autopilot", "failsafe.action_fence"),
    ("GUID_GAIN", "autopilot", "guided.gain_1_s"),
    ("GUID_DECEL", "autopilot", "guided.decel_m_s2"),
    ("GUID_MAX_SPEED", "autopilot", "guided.max_speed_m_s"),
    ("GUID_MIN_SPEED", "autopilot", "guided.min_speed_m_s"),
    ("GUID_SPEED_TC", "autopilot", "guided.speed_tc_s"),
    ("GUID_ASTERN_RPM", "autopilot", "guided.astern_rpm"),
    ("GUID_EXTEND_M", "autopilot", "guided.extend_m"),
    ("GUID_EXTEND_DEG", "autopilot", "guided.extend_deg"),
    ("GUID_BACK_DEG", "autopilot", "guided.back_deg"),
    ("GUID_ACCEPT_R", "autopilot", "guided.accept_radius_m"),
    ("GUID_HOLD_R", "autopilot", "guided.hold_radius_m"),
    ("GUID_DEPTH_BAND", "autopilot", "guided.depth_band_m"),
    ("GUID_STOP_SPEED", "autopilot", "guided.stop_speed_m_s"),
    ("GUID_HOLD_SPEED", "autopilot", "guided.hold_speed_m_s"),
    ("GUID_STN_CURR", "autopilot", "guided.station_current_m_s"),
    ("GUID_STN_GAIN", "autopilot", "guided.station_gain_1_s"),
    ("GUID_STN_VMAX", "autopilot", "guided.station_max_ground_m_s"),
    ("GUID_STN_OFF", "autopilot", "guided.station_max_off_deg"),
    ("GUID_STN_ARR", "autopilot", "guided.station_arrive_off_deg"),
    ("GUID_STN_ACC", "autopilot", "guided.station_accept_m"),
    ("GUID_STN_APPR", "autopilot", "guided.station_approach_m"),
    ("GUID_STN_STAGE", "autopilot", "guided.station_stage_m"),
    ("GUID_STN_CONE", "autopilot", "guided.station_cone_deg"),
    ("GUID_STN_BRAKE", "autopilot", "guided.station_brake_margin_m_s"),
    ("GUID_STN_FALLBRK", "autopilot", "guided.station_fall_brake_margin_m_s"),
    ("GUID_WT_TC", "autopilot", "guided.water_track_tc_s"),
    ("GUID_WT_AGE", "autopilot", "guided.water_track_max_age_s"),
    ("GCS_SIGNING", "autopilot", "gcs.signing"),
    ("LOOP_RATE_HZ", "autopilot", "loop.rate_hz"),
    ("SR_EXT_STAT", "autopilot", "gcs.streams.extended_status_hz"),
    ("SR_POSITION", "autopilot", "gcs.streams.position_hz"),
    ("SR_EXTRA1", "autopilot", "gcs.streams.extra1_hz"),
    ("SR_EXTRA2", "autopilot", "gcs.streams.extra2_hz"),
    ("SR_RC_CHAN", "autopilot", "gcs.streams.rc_channels_hz"),
    ("SR_RAW_CTRL", "autopilot", "gcs.streams.raw_controller_hz"),
)

CHOICES: dict[tuple[str, str], tuple[str, ...]] = {
    ("control", "law"): LAWS,
    ("los", "switching"): SWITCHING,
    **{("autopilot", f"failsafe.action_{k}"): ACTIONS for k in ("nav", "fin", "depth", "prop", "gcs", "fence")},
    ("autopilot", "gcs.signing"): SIGNING,
}

# changes of these take effect at the next start, not at the next tick (the daemon says so when one is set)
REBOOT_REQUIRED = frozenset({"LOOP_RATE_HZ"})

REAL, CHOICE = "real", "choice"


@dataclass(frozen=True)
class ParamSpec:
    name: str
    source: str  # one of SOURCES
    key: str  # dotted key in the source document
    index: int | None  # element of a list, or None
    kind: str  # REAL | CHOICE
    choices: tuple[str, ...] = ()


def _lookup(doc: dict[str, Any], key: str) -> Any:
    node: Any = doc
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(key)
        node = node[part]
    return node


def build_specs(docs: dict[str, dict[str, Any]]) -> tuple[ParamSpec, ...]:
    """The parameter list for these parsed documents (lists expand to their current length). A key the table
    names but the document lacks raises KeyError: the table and the config files must agree."""
    specs: list[ParamSpec] = []
    for name, source, key in _TABLE:
        value = _lookup(docs[source], key)
        choices = CHOICES.get((source, key), ())
        if isinstance(value, list):
            for i in range(len(value)):
                n = f"{name}{i + 1}"
                specs.append(ParamSpec(n, source, key, i, REAL))
        elif choices:
            specs.append(ParamSpec(name, source, key, None, CHOICE, choices))
        elif isinstance(value, bool):
            raise TypeError(f"{source}:{key}: booleans are not exposed as parameters")
        else:
            specs.append(ParamSpec(name, source, key, None, REAL))
    for s in specs:
        if len(s.name) > 16:
            raise ValueError(f"parameter name {s.name!r} is longer than 16 characters")
    if len({s.name for s in specs}) != len(specs):
        raise ValueError("duplicate parameter names")
    return tuple(specs)
