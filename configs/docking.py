"""Load and validate configs/docking.toml: the switched weight sets and the docking path generator's settings."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml

DEFAULT_DOCKING = CONFIG_DIR / "docking.toml"
MIN_NODES, MAX_NODES = 3, 16  # at least three nodes give a valley (paper V.C.1)
WEIGHT_MIN, WEIGHT_MAX = 1e-3, 100.0


@dataclass(frozen=True)
class DockingConfig:
    path: str
    first_weights: tuple[float, ...]
    second_weights: tuple[float, ...]
    valley_radius_m: float
    blend_time_s: float
    turn_radius_m: float
    step_s: float
    arrive_radius_m: float
    max_time_s: float
    waypoint_spacing_m: float
    capture_radius_m: float
    align_distance_m: float

    def schedule_args(self) -> dict[str, Any]:
        """Keyword arguments of guidance.vector_field.WeightSchedule: `WeightSchedule(**cfg.schedule_args())`.

        (configs may import only numpy, so the schedule object itself is built by the caller.)"""
        return {
            "first": self.first_weights,
            "second": self.second_weights,
            "valley_radius_m": self.valley_radius_m,
            "blend_time_s": self.blend_time_s,
        }


def _weights(t: Table, name: str, n: int | None = None) -> tuple[float, ...]:
    """A list of positive weights; n None: any length in MIN_NODES..MAX_NODES, else exactly n."""
    raw = t.data.get(name)
    if n is None:
        if isinstance(raw, list) and not MIN_NODES <= len(raw) <= MAX_NODES:
            raise ConfigError(t.path, t.key(name), f"expected {MIN_NODES}..{MAX_NODES} weights, got {len(raw)}")
        n = len(raw) if isinstance(raw, list) else MIN_NODES
    return tuple(t.vector(name, n, WEIGHT_MIN, WEIGHT_MAX))


def load_docking(path: Path | str = DEFAULT_DOCKING, data: dict[str, Any] | None = None) -> DockingConfig:
    """Read and validate a docking file; every problem raises ConfigError naming the key and the file."""
    path = Path(path)
    root = Table(read_toml(path) if data is None else data, path)
    w = root.table("weights")
    first = _weights(w, "first")
    second = _weights(w, "second", len(first))  # same length as the first set, else an error on 'second'
    sw = root.table("switch")
    pt = root.table("path")
    cfg = DockingConfig(
        path=str(path),
        first_weights=first,
        second_weights=second,
        valley_radius_m=sw.number("valley_radius_m", 0.5, 1000.0),
        blend_time_s=sw.number("blend_time_s", 0.1, 3600.0),
        turn_radius_m=pt.number("turn_radius_m", 1.0, 500.0),
        step_s=pt.number("step_s", 0.01, 10.0),
        arrive_radius_m=pt.number("arrive_radius_m", 0.05, 50.0),
        max_time_s=pt.number("max_time_s", 1.0, 86400.0),
        waypoint_spacing_m=pt.number("waypoint_spacing_m", 0.5, 500.0),
        capture_radius_m=pt.number("capture_radius_m", 0.0, 5000.0),
        align_distance_m=pt.number("align_distance_m", 1.0, 5000.0),
    )
    if cfg.arrive_radius_m >= cfg.valley_radius_m:
        raise ConfigError(path, sw.key("valley_radius_m"), "must be larger than path.arrive_radius_m")
    for t in (w, sw, pt, root):
        t.finish()
    return cfg
