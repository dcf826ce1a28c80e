"""Load and validate configs/control.toml: the selected control law and the gains of every law."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml

DEFAULT_CONTROL = CONFIG_DIR / "control.toml"
LAWS = ("smc_sign", "smc_sat", "smc_tanh", "hosmc", "sdre_hosmc")


@dataclass(frozen=True)
class SubsystemGains:
    poles: tuple[float, ...]
    smc_k_rad: float
    ref_omega: float
    ref_rate_max: float
    smc_phi: float
    st_k1: float
    st_k2: float
    sdre_q: tuple[float, ...]
    sdre_r: float
    sdre_k1: float
    sdre_k2: float


@dataclass(frozen=True)
class SlowDepthConfig:
    """[slow_depth]: the stern plane below its control reversal speed (autopilot.control.slow_depth)."""

    bandwidth_rad_s: float
    damping: float
    rate_filter_s: float
    rate_limit_rad_s: float
    authority_share: float


@dataclass(frozen=True)
class ControlConfig:
    path: str
    law: str
    min_speed_m_s: float
    speed_bin_m_s: float
    heading: SubsystemGains
    depth: SubsystemGains
    slow_depth: SlowDepthConfig


def _gains(t: Table, n: int, rate_key: str) -> SubsystemGains:
    poles = tuple(t.vector("poles", n, -20.0, 0.0))
    if sum(1 for p in poles if p == 0.0) != 1:
        raise ConfigError(t.path, t.key("poles"), "exactly one pole must be 0 (the sliding direction)")
    if len(set(poles)) != n:
        raise ConfigError(t.path, t.key("poles"), "poles must be distinct (single-input pole placement)")
    g = SubsystemGains(
        poles=poles,
        smc_k_rad=math.radians(t.number("smc_k_deg", 0.0, 45.0)),
        ref_omega=t.number("ref_omega_rad_s", 0.001, 10.0),
        ref_rate_max=t.number(rate_key, 1e-3, 100.0) * (math.pi / 180.0 if rate_key.endswith("deg_s") else 1.0),
        smc_phi=t.number("smc_phi", 1e-6, 100.0),
        st_k1=t.number("st_k1", 0.0, 10.0),
        st_k2=t.number("st_k2", 0.0, 10.0),
        sdre_q=tuple(t.vector("sdre_q", n + 1, 1e-9, 1e9)),  # positive definite, as the solver requires
        sdre_r=t.number("sdre_r", 1e-9, 1e9),
        sdre_k1=t.number("sdre_k1", 0.0, 10.0),
        sdre_k2=t.number("sdre_k2", 0.0, 10.0),
    )
    t.finish()
    return g


def _slow_depth(t: Table) -> SlowDepthConfig:
    c = SlowDepthConfig(
        bandwidth_rad_s=t.number("bandwidth_rad_s", 1e-4, 1.0),
        damping=t.number("damping", 0.1, 5.0),
        rate_filter_s=t.number("rate_filter_s", 0.1, 120.0),
        rate_limit_rad_s=math.radians(t.number("rate_limit_deg_s", 0.01, 30.0)),
        authority_share=t.number("authority_share", 0.05, 0.95),
    )
    t.finish()
    return c


def load_control(path: Path | str = DEFAULT_CONTROL, data: dict[str, Any] | None = None) -> ControlConfig:
    """Read and validate the control file; problems raise ConfigError naming the key and the file."""
    path = Path(path)
    root = Table(read_toml(path) if data is None else data, path)
    sched = root.table("schedule")
    cfg = ControlConfig(
        path=str(path),
        law=root.string("law", LAWS),
        min_speed_m_s=sched.number("min_speed_m_s", 0.05, 5.0),
        speed_bin_m_s=sched.number("speed_bin_m_s", 1e-4, 1.0),
        heading=_gains(root.table("heading"), 3, "ref_rate_max_deg_s"),
        depth=_gains(root.table("depth"), 4, "ref_rate_max_m_s"),
        slow_depth=_slow_depth(root.table("slow_depth")),
    )
    sched.finish()
    root.finish()
    return cfg
