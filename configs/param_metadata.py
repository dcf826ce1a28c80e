"""Parameter metadata generated from the config files, the one source of truth: for every parameter of
configs.parameters its range (the bounds its loader checks, recorded while the loader runs), its default (the
file's value), its units (from the key's unit suffix) and its description (the key's comment in the file).

Two formats, for the stations that read them:
- the MAVLink component-metadata parameter schema (JSON, version 1: `name`, `type`, `shortDesc`, `longDesc`,
  `units`, `min`, `max`, `default`, `values`, `rebootRequired`), which QGroundControl and MAVSDK read;
- ArduPilot's apm.pdef.xml, which MAVProxy reads (`param set_xml_filepath FILE`, then `param help NAME`).

Pure apart from reading the config files through their loaders."""
from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from configs import schema
from configs.parameters import CHOICE, REBOOT_REQUIRED, SOURCES, ParamSpec

# key suffix -> units (MAVLink's unit names), longest first
_UNITS: tuple[tuple[str, str], ...] = (
    ("_m_s_sqrt_s", "m/s/sqrt(s)"), ("_rad_s", "rad/s"), ("_deg_s", "deg/s"), ("_m_s2", "m/s/s"), ("_m_s", "m/s"),
    ("_1_s", "1/s"), ("_hpa", "hPa"), ("_rpm", "rpm"), ("_deg", "deg"), ("_rad", "rad"), ("_hz", "Hz"),
    ("_m", "m"), ("_s", "s"))


def units_of(key: str) -> str:
    leaf = key.rsplit(".", 1)[-1]
    if leaf.endswith("rpm"):
        return "rpm"
    return next((u for suffix, u in _UNITS if leaf.endswith(suffix)), "")


def comments(path: Path) -> dict[str, str]:
    """dotted key -> the comment on its line and the comment lines that continue it (indented '#' lines)."""
    out: dict[str, str] = {}
    table = ""
    last: str | None = None
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        m = re.match(r"^\[([^\[\]]+)\]", stripped)
        if m:
            table, last = m.group(1).strip(), None
            continue
        m = re.match(r"^([A-Za-z0-9_]+)\s*=\s*[^#]*?(?:#\s*(.*))?$", line)
        if m:
            last = f"{table}.{m.group(1)}" if table else m.group(1)
            out[last] = (m.group(2) or "").strip()
            continue
        if last is not None and stripped.startswith("#") and line[:1].isspace():
            out[last] = (out[last] + " " + stripped.lstrip("#").strip()).strip()
        else:
            last = None
    return out


Loader = Callable[[Path, dict[str, Any]], Any]  # a config file's loader: (path, parsed document) -> config


def recorded_bounds(paths: dict[str, Path], loaders: dict[str, Loader],
                    docs: dict[str, dict[str, Any]]) -> dict[tuple[str, str], tuple[float, float]]:
    """(source, dotted key) -> (lo, hi) of every number and integer the loaders check."""
    seen: dict[tuple[str, str], tuple[float, float]] = {}
    by_path = {str(Path(paths[s])): s for s in SOURCES}
    with schema.recording() as rec:
        for s in SOURCES:
            loaders[s](paths[s], docs[s])
    for path, key, lo, hi in rec:
        src = by_path.get(str(Path(path)))
        if src is not None:
            seen[(src, key)] = (lo, hi)
    return seen


def _short(text: str, n: int = 80) -> str:
    """The start of a description, cut at a word within n characters."""
    if len(text) <= n:
        return text
    cut = text[:n].rsplit(" ", 1)[0]
    return cut.rstrip(",;:(") + " ..."


def _value(doc: dict[str, Any], spec: ParamSpec) -> Any:
    node: Any = doc
    for part in spec.key.split("."):
        node = node[part]
    return node if spec.index is None else node[spec.index]


def build(specs: tuple[ParamSpec, ...], paths: dict[str, Path], loaders: dict[str, Loader],
          docs: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The metadata of every parameter (module docstring), in the parameter table's order."""
    bounds = recorded_bounds(paths, loaders, docs)
    notes = {s: comments(paths[s]) for s in SOURCES}
    out = []
    for spec in specs:
        where = f"{spec.source}.toml {spec.key}" + ("" if spec.index is None else f"[{spec.index}]")
        desc = notes[spec.source].get(spec.key, "")
        entry: dict[str, Any] = {"name": spec.name, "shortDesc": _short(desc) or where,
                                 "longDesc": f"{desc} ({where})" if desc else where,
                                 "rebootRequired": spec.name in REBOOT_REQUIRED,
                                 "category": "Standard", "group": spec.name.split("_", 1)[0]}
        default = _value(docs[spec.source], spec)
        if spec.kind == CHOICE:
            entry.update(type="Float", default=float(spec.choices.index(default)), min=0.0,
                         max=float(len(spec.choices) - 1),
                         values=[{"value": float(i), "description": c} for i, c in enumerate(spec.choices)])
        else:
            lo, hi = bounds.get((spec.source, spec.key), (-math.inf, math.inf))
            entry.update(type="Float", default=float(default), units=units_of(spec.key))
            if math.isfinite(lo):
                entry["min"] = float(lo)
            if math.isfinite(hi):
                entry["max"] = float(hi)
        out.append(entry)
    return out


def to_json(meta: list[dict[str, Any]]) -> str:
    return json.dumps({"version": 1, "scope": "Firmware", "parameters": meta}, indent=1) + "\n"


COMP_METADATA_TYPE_PARAMETER = 1  # MAVLink's COMP_METADATA_TYPE
GENERAL_FILE = "component_general.json"  # COMPONENT_METADATA's file, in the FTP folder beside the parameters'
PARAMETER_FILE = "param_metadata.json"


def metadata_uri(name: str) -> str:
    """A metadata file's MAVLink FTP URI on the autopilot (component 1), as COMPONENT_METADATA and the general
    file name it: the FTP server's folder is the log folder, where both files are written."""
    return f"mftp://[;comp=1]/{name}"


def mavlink_crc32(data: bytes, crc: int = 0) -> int:
    """MAVLink's CRC32 of the component metadata files: the reflected IEEE polynomial from 0, without zlib's
    inversions before and after (PX4's generator of component_general.json computes it so):
    raw(data, c) = ~zlib.crc32(data, ~c)."""
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


def component_general(parameters_json: bytes, parameters_uri: str) -> str:
    """The general metadata file (COMP_METADATA_TYPE_GENERAL) that COMPONENT_METADATA points at: the
    parameter metadata's URI and CRC32."""
    types = [{"type": COMP_METADATA_TYPE_PARAMETER, "uri": parameters_uri, "fileCrc": mavlink_crc32(parameters_json)}]
    return json.dumps({"version": 1, "metadataTypes": types}, indent=1, sort_keys=True) + "\n"


def to_apm_pdef_xml(meta: list[dict[str, Any]], vehicle: str = "AUV") -> str:
    """ArduPilot's parameter documentation format, as MAVProxy's `param help` reads it."""
    root = ET.Element("paramfile")
    group = ET.SubElement(ET.SubElement(root, "vehicles"), "parameters", name=vehicle)
    libs = ET.SubElement(ET.SubElement(root, "libraries"), "parameters", name="AUV_")

    def add(parent: ET.Element, m: dict[str, Any], name: str) -> None:
        p = ET.SubElement(parent, "param", humanName=m["shortDesc"], name=name, documentation=m["longDesc"],
                          user="Standard")
        if "min" in m and "max" in m and "values" not in m:
            ET.SubElement(p, "field", name="Range").text = f"{m['min']:g} {m['max']:g}"
        if m.get("units"):
            ET.SubElement(p, "field", name="Units").text = m["units"]
        if m.get("rebootRequired"):
            ET.SubElement(p, "field", name="RebootRequired").text = "True"
        if "values" in m:
            vals = ET.SubElement(p, "values")
            for v in m["values"]:
                ET.SubElement(vals, "value", code=f"{int(v['value'])}").text = v["description"]

    for m in meta:
        add(group, m, f"{vehicle}:{m['name']}")
    if meta:  # MAVProxy reads both sections and expects each to have parameters
        add(libs, meta[0], meta[0]["name"])
    return ET.tostring(root, encoding="unicode") + "\n"
