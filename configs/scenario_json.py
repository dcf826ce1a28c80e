"""An effective scenario (a loaded file after its variation and overrides) written to JSON and read back
exactly, so that the launcher can hand the simulator the very scenario it computed (the variations live in the
harness, which the simulator does not import): `write_scenario_json(scenario, path)`, and `auv-sitl
--scenario RUN/scenario.json` reads it with `load_scenario_json`. Every dataclass of configs.scenario is an
object tagged with its class (and those of configs.vehicle, which a scenario embeds), tuples are lists, dicts
are tagged objects, floats keep every bit (Python's JSON floats are repr's)."""
from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

from configs import scenario as _sc
from configs import vehicle as _vh
from configs.schema import ConfigError

__all__ = ["load_scenario_json", "scenario_from_jsonable", "scenario_to_jsonable", "write_scenario_json"]

FORMAT = "auv-scenario/1"
_CLASSES = {name: obj for mod in (_sc, _vh) for name, obj in vars(mod).items()
            if isinstance(obj, type) and dataclasses.is_dataclass(obj)}


def _to(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__class__": type(obj).__name__, **{f.name: _to(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, (tuple, list)):
        return [_to(x) for x in obj]
    if isinstance(obj, dict) and all(isinstance(k, str) for k in obj):
        return {"__dict__": {k: _to(v) for k, v in obj.items()}}
    if isinstance(obj, (bool, int, float, str)) or obj is None:
        return obj
    raise TypeError(f"cannot write {type(obj).__name__} in a scenario")


def _from(obj: Any, path: Path | str, key: str) -> Any:
    if isinstance(obj, dict) and set(obj) == {"__dict__"} and isinstance(obj["__dict__"], dict):
        return {k: _from(v, path, f"{key}.{k}") for k, v in obj["__dict__"].items()}
    if isinstance(obj, dict):
        name = obj.get("__class__")
        cls = _CLASSES.get(name) if isinstance(name, str) else None
        if cls is None:
            raise ConfigError(path, key, f"unknown scenario class {name!r}")
        kw = {k: _from(v, path, f"{key}.{k}") for k, v in obj.items() if k != "__class__"}
        try:
            return cls(**kw)
        except TypeError as exc:
            raise ConfigError(path, key, str(exc)) from None
    if isinstance(obj, list):
        return tuple(_from(x, path, f"{key}[{i}]") for i, x in enumerate(obj))
    return obj


def scenario_to_jsonable(scenario: _sc.Scenario) -> dict[str, Any]:
    return {"format": FORMAT, "scenario": _to(scenario)}


def scenario_from_jsonable(doc: Any, path: Path | str = "<json>") -> _sc.Scenario:
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ConfigError(path, "format", f"not a {FORMAT} file")
    sc = _from(doc.get("scenario"), path, "scenario")
    if not isinstance(sc, _sc.Scenario):
        raise ConfigError(path, "scenario", "expected a Scenario")
    return sc


def write_scenario_json(scenario: _sc.Scenario, path: Path | str) -> Path:
    """Write atomically (temporary file, then rename); the path."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(scenario_to_jsonable(scenario), indent=1, allow_nan=True))
    os.replace(tmp, path)
    return path


def load_scenario_json(path: Path | str) -> _sc.Scenario:
    path = Path(path)
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(path, "<file>", f"cannot read: {exc}") from None
    return scenario_from_jsonable(doc, path)
