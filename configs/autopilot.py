"""Load and validate configs/autopilot.toml (loop, links, mission, failsafes)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml

DEFAULT_AUTOPILOT = CONFIG_DIR / "autopilot.toml"
ACTIONS = ("surface", "hold", "continue")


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


@dataclass(frozen=True)
class FailsafeConfig:
    nav_silence_s: float
    nav_sigma_m: float
    fin_status_timeout_s: float
    fin_mismatch_rad: float
    fin_mismatch_s: float
    max_depth_m: float
    surface_rpm: float
    action_nav: str
    action_fin: str
    action_depth: str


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


def load_autopilot(path: Path | str = DEFAULT_AUTOPILOT) -> AutopilotConfig:
    import math

    path = Path(path)
    root = Table(read_toml(path), path)
    lp, ln, sn, ms, fs = (root.table(k) for k in ("loop", "links", "sensors", "mission", "failsafe"))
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
    )
    failsafe = FailsafeConfig(
        nav_silence_s=fs.number("nav_silence_s", 1.0, 3600.0),
        nav_sigma_m=fs.number("nav_sigma_m", 0.1, 10000.0),
        fin_status_timeout_s=fs.number("fin_status_timeout_s", 0.02, 60.0),
        fin_mismatch_rad=math.radians(fs.number("fin_mismatch_deg", 0.1, 45.0)),
        fin_mismatch_s=fs.number("fin_mismatch_s", 0.02, 60.0),
        max_depth_m=fs.number("max_depth_m", 1.0, 6000.0),
        surface_rpm=fs.number("surface_rpm", 0.0, 1500.0),
        action_nav=fs.string("action_nav", ACTIONS),
        action_fin=fs.string("action_fin", ACTIONS),
        action_depth=fs.string("action_depth", ACTIONS),
    )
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
    )
    for t in (lp, ln, sn, ms, fs, root):
        t.finish()
    if mission.docking_rpm > mission.cruise_rpm:
        raise ConfigError(path, "mission.docking_rpm", "the docking speed must not exceed the cruise speed")
    return cfg
