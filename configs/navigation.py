"""Load and validate configs/navigation.toml. Returns plain values: `ekf` and `dock` are keyword arguments for
autopilot.nav.EkfParams and autopilot.nav.DockParams (configs does not import autopilot:
`EkfParams(**cfg.ekf)`, `DockParams(**cfg.dock)`); angles are converted from degrees to radians here."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml

DEFAULT_NAVIGATION = CONFIG_DIR / "navigation.toml"
DOCK_MODES = ("latest", "filter")


@dataclass(frozen=True)
class NavigationConfig:
    path: str
    ekf: dict[str, float | int] = field(repr=False)
    dock: dict[str, float | str] = field(repr=False)
    motion: dict[str, float] = field(repr=False, default_factory=dict)  # autopilot.nav.MotionFilterParams

    @property
    def max_silence_s(self) -> float:
        return float(self.ekf["max_silence_s"])

    @property
    def max_sigma_m(self) -> float:
        return float(self.ekf["max_sigma_m"])


def load_navigation(path: Path | str = DEFAULT_NAVIGATION) -> NavigationConfig:
    """Read the navigation settings; a missing, misspelt or out-of-range entry raises ConfigError naming the
    file and the key."""
    path = Path(path)
    root = Table(read_toml(path), path)
    ekf: dict[str, float | int] = {}

    proc = root.table("process")
    ekf["position_noise_m2_s"] = proc.number("position_noise_m2_s", 0.0, 100.0)
    ekf["current_walk_m_s_sqrt_s"] = proc.number("current_walk_m_s_sqrt_s", 0.0, 1.0)
    ekf["initial_current_sigma_m_s"] = proc.number("initial_current_sigma_m_s", 0.0, 5.0)
    proc.finish()

    lbl = root.table("lbl")
    ekf["sound_speed_m_s"] = lbl.number("sound_speed_m_s", 1400.0, 1600.0)
    ekf["sound_speed_rel_sigma"] = lbl.number("sound_speed_rel_sigma", 0.0, 0.05)
    ekf["beacon_position_sigma_m"] = lbl.number("beacon_position_sigma_m", 0.0, 100.0)
    ekf["range_sigma_floor_m"] = lbl.number("range_sigma_floor_m", 1e-3, 100.0)
    ekf["range_gate"] = lbl.number("range_gate", 0.1, 1e4)
    ekf["max_range_m"] = lbl.number("max_range_m", 1.0, 1e5)
    ekf["max_range_age_s"] = lbl.number("max_age_s", 0.1, 600.0)
    lbl.finish()

    dvl = root.table("dvl")
    ekf["dvl_sigma_m_s"] = dvl.number("sigma_m_s", 1e-4, 10.0)
    ekf["water_velocity_sigma_m_s"] = dvl.number("water_velocity_sigma_m_s", 0.0, 10.0)
    ekf["dvl_gate"] = dvl.number("gate", 0.1, 1e4)
    ekf["dvl_reset_count"] = dvl.integer("reset_after", 0, 100000)
    dvl.finish()

    fix = root.table("position_fix")
    ekf["position_gate"] = fix.number("gate", 0.1, 1e4)
    fix.finish()

    init = root.table("init")
    ekf["init_window_s"] = init.number("window_s", 0.1, 120.0)
    ekf["init_w_max"] = init.number("w_max", 1.0, 100.0)
    ekf["init_max_outliers"] = init.integer("max_outliers", 0, 5)
    ekf["init_max_sigma_m"] = init.number("max_sigma_m", 0.01, 1e4)
    ekf["reinit_window_s"] = init.number("reinit_window_s", 1.0, 600.0)
    ekf["reinit_min_rejected"] = init.integer("reinit_min_rejected", 1, 10000)
    ekf["reinit_max_outliers"] = init.integer("reinit_max_outliers", 0, 10)
    ekf["reinit_gate"] = init.number("reinit_gate", 0.1, 1e4)
    init.finish()

    health = root.table("health")
    ekf["health_window_s"] = health.number("window_s", 0.1, 3600.0)
    ekf["max_silence_s"] = health.number("max_silence_s", 0.1, 3600.0)
    ekf["max_sigma_m"] = health.number("max_sigma_m", 0.01, 1e4)
    health.finish()

    m = root.table("motion")
    motion = {k: m.number(k, 0.0, 100.0) for k in ("heading_gain_1_s", "pitch_gain_1_s", "depth_gain_1_s",
                                                     "velocity_tau_s", "rate_tau_s")}
    motion["max_step_s"] = m.number("max_step_s", 0.01, 10.0)
    m.finish()

    d = root.table("dock")
    deg = math.pi / 180.0
    dock: dict[str, float | str] = {
        "mode": d.string("mode", DOCK_MODES),
        "position_accel_m_s2_sqrt_s": d.number("position_accel_m_s2_sqrt_s", 0.0, 10.0),
        "heading_accel_rad_s2_sqrt_s": d.number("heading_accel_deg_s2_sqrt_s", 0.0, 100.0) * deg,
        "heading_rate_tau_s": d.number("heading_rate_tau_s", 0.0, 3600.0),
        "heading_still_accel_rad_s2_sqrt_s": d.number("heading_still_accel_deg_s2_sqrt_s", 0.0, 100.0) * deg,
        "heading_switch_prob": d.number("heading_switch_prob", 1e-6, 0.5),
        "initial_position_rate_sigma_m_s": d.number("initial_position_rate_sigma_m_s", 0.0, 10.0),
        "initial_heading_rate_sigma_rad_s": d.number("initial_heading_rate_sigma_deg_s", 0.0, 100.0) * deg,
        "position_rate_m_s": d.number("position_rate_m_s", 0.0, 10.0),
        "heading_rate_rad_s": d.number("heading_rate_deg_s", 0.0, 100.0) * deg,
        "max_report_age_s": d.number("max_report_age_s", 1.0, 3600.0),
        "depth_sigma_m": d.number("depth_sigma_m", 0.0, 100.0),
        "default_position_sigma_m": d.number("default_position_sigma_m", 1e-3, 100.0),
        "default_heading_sigma_rad": d.number("default_heading_sigma_deg", 1e-3, 180.0) * deg,
    }
    d.finish()
    root.finish()
    if ekf["init_max_sigma_m"] > ekf["max_sigma_m"]:
        raise ConfigError(path, "init.max_sigma_m",
                          f"{ekf['init_max_sigma_m']} exceeds health.max_sigma_m = {ekf['max_sigma_m']}: a fresh fix "
                          "would already count as lost")
    return NavigationConfig(str(path), ekf, dock, motion)
