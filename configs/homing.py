"""Load and validate configs/homing.toml: the tunables of the grid potential-field homing planner."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml

DEFAULT_HOMING = CONFIG_DIR / "homing.toml"


@dataclass(frozen=True)
class HomingConfig:
    """Planner tunables (m, dimensionless gains); see configs/homing.toml for their meaning."""

    path: str
    resolution_m: float
    safety_radius_m: float
    k_att: float
    k_rep: float
    influence_m: float
    repulsive_weight: float

    def potential_kwargs(self) -> dict[str, float]:
        """Keyword arguments of guidance.homing.PotentialParams (configs does not import guidance)."""
        return {"k_att": self.k_att, "k_rep": self.k_rep, "influence_m": self.influence_m,
                "repulsive_weight": self.repulsive_weight}


def load_homing(path: Path | str = DEFAULT_HOMING, data: dict[str, Any] | None = None) -> HomingConfig:
    """Read and validate the homing file; problems raise ConfigError naming the key and the file."""
    path = Path(path)
    root = Table(read_toml(path) if data is None else data, path)
    cfg = HomingConfig(
        path=str(path),
        resolution_m=root.number("resolution_m", 0.05, 100.0),
        safety_radius_m=root.number("safety_radius_m", 0.0, 1000.0),
        k_att=root.number("k_att", 0.0, 1e6),
        k_rep=root.number("k_rep", 0.0, 1e9),
        influence_m=root.number("influence_m", 1e-3, 1e4),
        repulsive_weight=root.number("repulsive_weight", 0.0, 100.0),
    )
    root.finish()
    if cfg.influence_m <= cfg.resolution_m:
        raise ConfigError(path, "influence_m", f"{cfg.influence_m} must exceed resolution_m ({cfg.resolution_m})")
    return cfg
