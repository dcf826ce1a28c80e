"""The scenario families of the docking robustness work (configs/scenarios/families.toml: a base scenario and
the sweep ranges of its seeded variations each) and the statistics every report of many runs uses: the
Wilson interval of a success rate and the approaches a run flew."""
from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml

__all__ = ["DEFAULT_FAMILIES", "NO_CROSSING", "Z95", "attempts", "load_families", "spread", "wilson"]

DEFAULT_FAMILIES = CONFIG_DIR / "scenarios" / "families.toml"
# sitl.judge's reasons of a run that never crossed the entrance
NO_CROSSING = ("obstacle", "floor", "platform", "time_limit")
Z95 = 1.959963984540054


def load_families(path: Path = DEFAULT_FAMILIES) -> dict[str, tuple[Path, Path]]:
    """{family: (base scenario, sweep ranges)} from the families file, paths resolved from its folder."""
    root = Table(read_toml(path), path)
    fams = root.table("families")
    out: dict[str, tuple[Path, Path]] = {}
    for name in list(fams.data):
        t = fams.table(name)
        pair = (path.parent / t.string("scenario"), path.parent / t.string("sweep"))
        for p, key in zip(pair, ("scenario", "sweep")):
            if not p.is_file():
                raise ConfigError(path, t.key(key), f"{p} not found")
        out[name] = pair
        t.finish()
    fams.finish()
    root.finish()
    return out


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a success rate k / n (95 % by default)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def spread(values: Iterable[float | None]) -> dict[str, float] | None:
    """Mean, 95th percentile and maximum of the finite values (None and NaN left out); None when there are none."""
    a = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if a.size == 0:
        return None
    return {"mean": float(a.mean()), "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def attempts(res: dict) -> int:
    """Approaches flown: one plus the aborted ones (the autopilot's 'abort' events)."""
    return 1 + sum(1 for _, e in res.get("events", ()) if "abort" in str(e).lower())
