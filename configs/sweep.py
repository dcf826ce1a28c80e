"""Load and validate configs/scenarios/sweep.toml: the ranges of the seeded scenario sweep (harness.variations),
in SI units and radians."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml_extending

DEFAULT_SWEEP = CONFIG_DIR / "scenarios" / "sweep.toml"


@dataclass(frozen=True)
class PlantRanges:
    """[plant]: the simulated vehicle's deviations (configs.scenario.PlantConfig), each drawn uniformly and
    independently: one factor per derivative group, the surge drag factor, the net buoyancy as a share of
    the weight (positive = heavy) and an offset of each fin within +- fin_offset_rad."""

    group_scale: tuple[float, float] = (1.0, 1.0)
    surge_drag_scale: tuple[float, float] = (1.0, 1.0)
    net_buoyancy_frac: tuple[float, float] = (0.0, 0.0)
    fin_offset_rad: float = 0.0


@dataclass(frozen=True)
class AcousticRanges:
    """[acoustics]: terminal-sensor and acoustic faults, each uniform in its interval: USBL dropouts,
    outliers and latency, lost dock reports, and the share of LBL outliers that are surface / floor
    reflections (sitl.lbl)."""

    usbl_dropout_rate: tuple[float, float] = (0.0, 0.0)
    usbl_outlier_rate: tuple[float, float] = (0.0, 0.0)
    usbl_latency_s: tuple[float, float] = (0.0, 0.0)
    report_loss_rate: tuple[float, float] = (0.0, 0.0)
    lbl_multipath_share: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class SweepRanges:
    start_radius_m: float
    start_heading_rad: float  # +- about the base heading
    start_min_clearance_m: float
    start_turn_margin_m: float  # a hard turn from the start (one side or the other) keeps this clear; inf: no rule
    start_reaction_s: float  # flown straight before that turn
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
    # across the dock's axis (m/s, magnitude, either side); None: the direction range above applies
    current_cross_m_s: tuple[float, float] | None = None
    plant: PlantRanges | None = None
    acoustics: AcousticRanges | None = None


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


def _optional(root: Table, name: str, build: Any) -> Any:
    if not root.has(name):
        return None
    t = root.table(name)
    out = build(t)
    t.finish()
    return out


def _plant(t: Table) -> PlantRanges:
    return PlantRanges(
        group_scale=_interval(t, "derivative_scale", 0.1, 10.0),
        surge_drag_scale=_interval(t, "surge_drag_scale", 0.1, 10.0),
        net_buoyancy_frac=_interval(t, "net_buoyancy_frac", -0.1, 0.1),
        fin_offset_rad=math.radians(t.number("fin_offset_deg", 0.0, 10.0)),
    )


def _acoustics(t: Table) -> AcousticRanges:
    return AcousticRanges(
        usbl_dropout_rate=_interval(t, "usbl_dropout_rate", 0.0, 1.0),
        usbl_outlier_rate=_interval(t, "usbl_outlier_rate", 0.0, 1.0),
        usbl_latency_s=_interval(t, "usbl_latency_s", 0.0, 10.0),
        report_loss_rate=_interval(t, "report_loss_rate", 0.0, 1.0),
        lbl_multipath_share=_interval(t, "lbl_multipath_share", 0.0, 1.0),
    )


def load_sweep(path: Path | str = DEFAULT_SWEEP) -> SweepRanges:
    """Read the sweep ranges; a missing, misspelt or out-of-range entry raises ConfigError naming the file and
    the key."""
    path = Path(path)
    root = Table(read_toml_extending(path), path)
    st, cu, lb, dk, va = (root.table(k) for k in ("start", "current", "lbl", "dock", "validity"))
    cfg = SweepRanges(
        start_radius_m=st.number("radius_m", 0.0, 1000.0),
        start_heading_rad=math.radians(st.number("heading_deg", 0.0, 180.0)),
        start_min_clearance_m=st.number("min_clearance_m", 0.0, 1000.0),
        start_turn_margin_m=st.number("turn_margin_m", 0.0, 1000.0, default=math.inf),
        start_reaction_s=st.number("reaction_s", 0.0, 60.0, default=0.0),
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
        current_cross_m_s=_interval(cu, "cross_m_s", 0.0, 5.0) if cu.has("cross_m_s") else None,
        plant=_optional(root, "plant", _plant),
        acoustics=_optional(root, "acoustics", _acoustics),
    )
    if cfg.current_cross_m_s is not None and cfg.current_cross_m_s[1] > cfg.current_speed_m_s[0]:
        raise ConfigError(path, cu.key("cross_m_s"), "the cross component cannot exceed the lowest current speed")
    for t in (st, cu, lb, dk, va, root):
        t.finish()
    return cfg


def parse_vary(text: str) -> tuple[int, int]:
    """(sweep seed, variation index) from "SEED,INDEX" (auv-launch and auv-sitl --vary); ValueError if not."""
    try:
        a, b = text.split(",")
        seed, index = int(a), int(b)
    except ValueError:
        raise ValueError(f"--vary expects SEED,INDEX (two integers), got {text!r}") from None
    if seed < 0 or index < 0:
        raise ValueError("--vary SEED,INDEX must be non-negative")
    return seed, index
