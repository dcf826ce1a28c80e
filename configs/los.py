"""Load and validate configs/los.toml. Returns plain keyword arguments for guidance.los.LosParams
(configs does not import guidance: `LosParams(**load_los())`)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from configs.schema import CONFIG_DIR, Table, read_toml

DEFAULT_LOS = CONFIG_DIR / "los.toml"
SWITCHING = ("circle", "along_track")


def load_los(path: Path | str = DEFAULT_LOS, data: dict[str, Any] | None = None) -> dict[str, float | str]:
    """Read the LoS settings; a missing, misspelt or out-of-range entry raises ConfigError naming it."""
    path = Path(path)
    t = Table(read_toml(path) if data is None else data, path)
    params: dict[str, float | str] = {
        "lookahead_m": t.number("lookahead_m", 1.0, 1000.0),
        "acceptance_radius_m": t.number("acceptance_radius_m", 0.5, 500.0),
        "switching": t.string("switching", SWITCHING),
        "integral_gain": t.number("integral_gain", 0.0, 10.0),
        "integral_limit_m": t.number("integral_limit_m", 0.0, 1000.0),
    }
    t.finish()
    return params
