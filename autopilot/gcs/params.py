"""The parameter store behind the MAVLink parameter protocol: the values of `configs.parameters`' table, writes
validated by the config files' own loaders, accepted writes persisted atomically as overrides of the config
files and reloaded at start."""
from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from configs.param_metadata import Loader  # (path, parsed document) -> config object; raises ConfigError
from configs.parameters import CHOICE, REBOOT_REQUIRED, SOURCES, ParamSpec, build_specs
from configs.schema import ConfigError, read_toml
from drivers.atomic_file import remove_stale_temporaries, write_atomic

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9



@dataclass(frozen=True)
class SetResult:
    ok: bool
    message: str  # why a write was refused, or what an accepted one changed
    source: str | None = None  # the config file whose object changed (accepted writes)


def _set_in(doc: dict, key: str, index: int | None, value: Any) -> None:
    parts = key.split(".")
    node = doc
    for part in parts[:-1]:
        node = node[part]
    if index is None:
        node[parts[-1]] = value
    else:
        node[parts[-1]][index] = value


def _get_in(doc: dict, key: str, index: int | None) -> Any:
    node = doc
    for part in key.split("."):
        node = node[part]
    return node if index is None else node[index]


class ParamStore:
    """Values and types of every parameter; `set` validates, applies and persists one write."""

    def __init__(self, paths: dict[str, Path], loaders: dict[str, Loader], store_path: Path | None,
                 docs: dict[str, dict] | None = None) -> None:
        self.paths = {s: Path(paths[s]) for s in SOURCES}
        self.loaders = loaders
        self.store_path = Path(store_path) if store_path is not None else None
        self.docs = docs if docs is not None else {s: read_toml(self.paths[s]) for s in SOURCES}
        self.specs: tuple[ParamSpec, ...] = build_specs(self.docs)
        self.by_name = {s.name: s for s in self.specs}
        self.index = {s.name: i for i, s in enumerate(self.specs)}
        self.objects = {s: loaders[s](self.paths[s], self.docs[s]) for s in SOURCES}
        self.overrides: dict[str, float] = {}
        self.load_messages: list[str] = []

    # -- reading ---------------------------------------------------------------------------------------------
    def value(self, name: str) -> float:
        spec = self.by_name[name]
        v = _get_in(self.docs[spec.source], spec.key, spec.index)
        if spec.kind == CHOICE:
            return float(spec.choices.index(v))
        return float(v)

    @staticmethod
    def mav_type(spec: ParamSpec) -> int:
        """REAL32 for every parameter, choices included (their index as a float): integer parameters travel in
        a float field whose encoding (C cast for ArduPilot and MAVProxy, bytewise for PX4 and MAVSDK) ground
        stations disagree on; a float is read the same by all of them."""
        return MAV_PARAM_TYPE_REAL32

    # -- writing ---------------------------------------------------------------------------------------------
    def check(self, name: str, value: float, param_type: int | None = None) -> tuple[ParamSpec | None, Any, str]:
        """(spec, document value, '') for an acceptable write, else (spec or None, None, reason)."""
        spec = self.by_name.get(name)
        if spec is None:
            return None, None, f"unknown parameter {name!r}"
        want = self.mav_type(spec)
        if param_type is not None and param_type != want:
            return spec, None, f"{name}: wrong type {param_type} (expected {want})"
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            return spec, None, f"{name}: not a finite number"
        if spec.kind == CHOICE:
            if value != int(value) or not 0 <= int(value) < len(spec.choices):
                return spec, None, f"{name}: {value:g} is not one of 0..{len(spec.choices) - 1} " \
                                   f"({', '.join(spec.choices)})"
            return spec, spec.choices[int(value)], ""
        current = _get_in(self.docs[spec.source], spec.key, spec.index)
        if isinstance(current, int) and not isinstance(current, bool):  # a count: a whole number stays an int
            if value != int(value):
                return spec, None, f"{name}: {value:g} is not a whole number"
            return spec, int(value), ""
        return spec, float(value), ""

    def set(self, name: str, value: float, param_type: int | None = None, *, persist: bool = True) -> SetResult:
        """Validate a write with the file's own loader; on success apply it and persist every override (the
        store file is replaced atomically, so a kill during the write loses nothing)."""
        spec, doc_value, reason = self.check(name, value, param_type)
        if spec is None or reason:
            return SetResult(False, reason)
        doc = copy.deepcopy(self.docs[spec.source])
        _set_in(doc, spec.key, spec.index, doc_value)
        try:
            obj = self.loaders[spec.source](self.paths[spec.source], doc)
        except (ConfigError, ValueError) as exc:
            problem = exc.problem if isinstance(exc, ConfigError) else str(exc)
            return SetResult(False, f"{name}: {problem}")
        previous = dict(self.overrides)
        self.overrides[name] = float(value)
        if persist and self.store_path is not None:
            try:
                self._save()
            except OSError as exc:
                self.overrides = previous
                return SetResult(False, f"{name}: cannot write {self.store_path}: {exc}")
        self.docs[spec.source] = doc
        self.objects[spec.source] = obj
        note = " (takes effect at the next start)" if name in REBOOT_REQUIRED else ""
        return SetResult(True, f"{name} = {value:g}{note}", spec.source)

    def _save(self) -> None:
        assert self.store_path is not None  # only called when there is a store
        body = {"format": "auv-autopilot parameters", "version": 1, "parameters": self.overrides}
        write_atomic(self.store_path, (json.dumps(body, indent=1, sort_keys=True) + "\n").encode())

    def load_store(self) -> list[str]:
        """Apply the store file's overrides (at start). A missing file is an empty store; an unreadable one or an
        entry that no longer validates is reported (the returned messages) and skipped, never fatal. Temporary
        files of writes interrupted by a kill (their target is intact) are removed."""
        msgs: list[str] = []
        if self.store_path is None:
            return msgs
        remove_stale_temporaries(self.store_path)
        if not self.store_path.exists():
            return msgs
        try:
            body = json.loads(self.store_path.read_text())
            entries = body["parameters"]
            if not isinstance(entries, dict):
                raise ValueError("'parameters' is not a table")
        except (OSError, ValueError, KeyError, TypeError) as exc:
            msgs.append(f"parameter store {self.store_path} unreadable, ignored: {exc}")
            self.load_messages = msgs
            return msgs
        for name, value in entries.items():
            r = self.set(str(name), value, persist=False) if isinstance(value, (int, float)) else \
                SetResult(False, f"{name}: not a number")
            if not r.ok:
                msgs.append(f"parameter store: {r.message}: skipped")
        self.load_messages = msgs
        return msgs
