"""Load and validate configs/scenarios/sweep.toml: the ranges of the seeded scenario sweep (sitl.variations),
in SI units and radians."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml

DEFAULT_SWEEP = CONFIG_DIR / "scenarios" / "sweep.toml"


@dataclass(frozen=True)
class SweepRanges:
    start_radius_m: float
    start_heading_rad: float  # +- about the base heading
    start_min_clearance_m: float
    current_speed_m_s: tuple[float, float]
    current_direction_rad: float  # +- about the base direction
    dock_weathervanes: bool
    lbl_range_sigma_m: tuple[float, float]
    lbl_outlier_rate: tuple[float, float]
    lbl_dropout_rate: tuple[float, float]
    dock_drift_scale: tuple[float, float]
    dock_yaw_scale: tuple[float, float]
    dock_wander_time_scale: tuple[float, float]
    approach_length_m: float
    approach_clearance_m: float
    max_draws: int
    path: str = ""


def _interval(t: Table, name: str, lo: float, hi: float) -> tuple[float, float]:
    a, b = t.vector(name, 2, lo, hi)
    if a > b:
        raise ConfigError(t.path, t.key(name), f"expected [low, high] with low <= high, got [{a}, {b}]")
    return a, b


def _boolean(t: Table, name: str) -> bool:
    v = t.raw(name)
    if not isinstance(v, bool):
        raise ConfigError(t.path, t.key(name), f"expected true or false, got {v!r}")
    return v


def load_sweep(path: Path | str = DEFAULT_SWEEP) -> SweepRanges:
    """Read the sweep ranges; a missing, misspelt or out-of-range entry raises ConfigError naming the file and
    the key."""
    path = Path(path)
    root = Table(read_toml(path), path)
    st, cu, lb, dk, va = (root.table(k) for k in ("start", "current", "lbl", "dock", "validity"))
    cfg = SweepRanges(
        start_radius_m=st.number("radius_m", 0.0, 1000.0),
        start_heading_rad=math.radians(st.number("heading_deg", 0.0, 180.0)),
        start_min_clearance_m=st.number("min_clearance_m", 0.0, 1000.0),
        current_speed_m_s=_interval(cu, "speed_m_s", 0.0, 5.0),
        current_direction_rad=math.radians(cu.number("direction_deg", 0.0, 180.0)),
        dock_weathervanes=_boolean(cu, "dock_weathervanes"),
        lbl_range_sigma_m=_interval(lb, "range_sigma_m", 0.0, 100.0),
        lbl_outlier_rate=_interval(lb, "outlier_rate", 0.0, 1.0),
        lbl_dropout_rate=_interval(lb, "dropout_rate", 0.0, 1.0),
        dock_drift_scale=_interval(dk, "drift_scale", 0.0, 10.0),
        dock_yaw_scale=_interval(dk, "yaw_scale", 0.0, 10.0),
        dock_wander_time_scale=_interval(dk, "wander_time_scale", 0.01, 100.0),
        approach_length_m=va.number("approach_length_m", 0.0, 10000.0),
        approach_clearance_m=va.number("approach_clearance_m", 0.0, 1000.0),
        max_draws=va.integer("max_draws", 1, 1_000_000),
        path=str(path),
    )
    for t in (st, cu, lb, dk, va, root):
        t.finish()
    return cfg
