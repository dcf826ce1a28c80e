"""The project's MAVLink dialect (configs/mavlink/auv.xml), generated with pymavlink's mavgen at run time.

The Python module is generated once per (dialect XML, included XMLs, pymavlink version) into a per-user cache,

    $XDG_CACHE_HOME/auv-autopilot/mavlink/<hash>/auv.py      (XDG_CACHE_HOME defaults to ~/.cache)

never into site-packages. Generation happens in a private temporary directory next to the final one, which is
then renamed into place in one step, so several processes starting at once all succeed: the first rename wins,
the others discard their copy and use the winner's.

`load_dialect()` imports that module as `pymavlink.dialects.v20.auv` and appends its folder to
`pymavlink.dialects.v20.__path__`, so `mavutil.mavlink_connection(..., dialect="auv")` works afterwards (with
MAVLINK20 set in the environment, which drivers.mavlink_link does). It is idempotent and cached in-process.
"""
from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import json
import os
import py_compile
import shutil
import subprocess
import sys
import tempfile
import threading
import types
import xml.etree.ElementTree as ET
from pathlib import Path

from configs.schema import CONFIG_DIR

DEFAULT_XML = CONFIG_DIR / "mavlink" / "auv.xml"

# Bump when the layout of the cache or the generation command changes: it is part of the hash.
_CACHE_FORMAT = "1"
_GENERATE_TIMEOUT_S = 120.0

_lock = threading.Lock()
_loaded: dict[str, types.ModuleType] = {}


class DialectError(RuntimeError):
    """The dialect XML could not be read, resolved or generated; the message names the XML file."""


def dialect_name(xml_path: Path | str = DEFAULT_XML) -> str:
    """The dialect's name, the stem of its XML file: "auv" for the project dialect."""
    return Path(xml_path).stem


def pymavlink_version() -> str:
    try:
        return importlib.metadata.version("pymavlink")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - source checkout without metadata
        import pymavlink

        return getattr(pymavlink, "__version__", "unknown")


def cache_root() -> Path:
    """$XDG_CACHE_HOME/auv-autopilot/mavlink, or ~/.cache/auv-autopilot/mavlink (read at every call)."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    root = Path(base) if base and os.path.isabs(base) else Path.home() / ".cache"
    return root / "auv-autopilot" / "mavlink"


def _pymavlink_xml_dirs() -> list[Path]:
    import pymavlink

    pkg = Path(pymavlink.__file__).resolve().parent
    return [pkg / "dialects" / "v20", pkg / "message_definitions" / "v1.0"]


def _includes(path: Path, root_xml: Path) -> list[str]:
    try:
        tree = ET.parse(path)
    except (OSError, ET.ParseError) as exc:
        raise DialectError(f"{root_xml}: cannot read {path.name}: {exc}") from None
    return [(e.text or "").strip() for e in tree.getroot().findall("include")]


def _resolve(xml_path: Path) -> list[Path]:
    """The dialect XML followed by every file it includes (transitively), each found next to the including
    file first, then among pymavlink's own XMLs. Includes must be plain file names."""
    if not xml_path.is_file():
        raise DialectError(f"{xml_path}: dialect XML not found")
    files = [xml_path]
    seen = {xml_path.name}
    i = 0
    while i < len(files):
        current = files[i]
        i += 1
        for inc in _includes(current, xml_path):
            if not inc or os.path.basename(inc) != inc:
                raise DialectError(f"{xml_path}: include {inc!r} in {current.name} must be a plain file name")
            if inc in seen:
                continue
            for d in [current.parent, xml_path.parent, *_pymavlink_xml_dirs()]:
                cand = d / inc
                if cand.is_file():
                    files.append(cand)
                    seen.add(inc)
                    break
            else:
                raise DialectError(f"{xml_path}: included file {inc!r} (from {current.name}) not found next to "
                                   f"it nor among pymavlink's dialect XMLs")
    return files


def _digest(files: list[Path]) -> str:
    h = hashlib.sha256()
    h.update(f"format={_CACHE_FORMAT};pymavlink={pymavlink_version()};".encode())
    for f in files:
        data = f.read_bytes()
        h.update(f"{f.name}:{len(data)}:".encode())
        h.update(data)
    return h.hexdigest()[:20]


def _message_ids(xml_path: Path) -> dict[str, int]:
    root = ET.parse(xml_path).getroot()
    out = {}
    for m in root.iter("message"):
        try:
            out[m.attrib["name"]] = int(m.attrib["id"])
        except (KeyError, ValueError):
            raise DialectError(f"{xml_path}: a <message> lacks a valid name or id") from None
    return out


def cache_dir(xml_path: Path | str = DEFAULT_XML) -> Path:
    """Where the generated module for this XML lives (it may not exist yet)."""
    xml_path = Path(xml_path).resolve()
    return cache_root() / _digest(_resolve(xml_path))


def generate(xml_path: Path | str = DEFAULT_XML) -> Path:
    """Generate the dialect's Python module into the cache unless it is there already; return its folder.

    Safe under concurrent first use by several processes (private temp dir, then an atomic rename)."""
    xml_path = Path(xml_path).resolve()
    files = _resolve(xml_path)
    name = dialect_name(xml_path)
    final = cache_root() / _digest(files)
    if (final / f"{name}.py").is_file():
        return final

    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.tmp-", dir=final.parent))
    except OSError as exc:
        raise DialectError(f"{xml_path}: cannot create the dialect cache under {final.parent}: {exc}") from None
    try:
        xml_dir = tmp / "xml"
        xml_dir.mkdir()
        for f in files:
            shutil.copyfile(f, xml_dir / f.name)
        out = tmp / f"{name}.py"
        cmd = [sys.executable, "-m", "pymavlink.tools.mavgen", "--lang=Python3", "--wire-protocol=2.0",
               "-o", str(out), str(xml_dir / xml_path.name)]
        env = {k: v for k, v in os.environ.items() if k not in ("MAVLINK_DIALECT", "PYTHONSTARTUP")}
        env["PYTHONDONTWRITEBYTECODE"] = "1"  # mavgen's own imports must not write caches into site-packages
        try:
            proc = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True,
                                  timeout=_GENERATE_TIMEOUT_S)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise DialectError(f"{xml_path}: mavgen could not run: {exc}") from None
        log = (proc.stdout or "") + (proc.stderr or "")
        if proc.returncode != 0 or not out.is_file():
            tail = "\n".join(log.strip().splitlines()[-15:])
            raise DialectError(f"{xml_path}: mavgen failed (exit code {proc.returncode}):\n{tail}")
        text = out.read_text(encoding="utf-8")
        for msg, mid in _message_ids(xml_path).items():
            if f"MAVLINK_MSG_ID_{msg} = {mid}" not in text:
                raise DialectError(f"{xml_path}: mavgen output lacks message {msg} ({mid}); log:\n{log[-2000:]}")
        try:
            # Byte-compile now: the module is large (about 0.3 s to compile) and processes may run with
            # PYTHONDONTWRITEBYTECODE, which forbids writing the cache at import but not reading it.
            py_compile.compile(str(out), cfile=importlib.util.cache_from_source(str(out)), doraise=True)
        except (py_compile.PyCompileError, OSError) as exc:
            raise DialectError(f"{xml_path}: the generated module does not compile: {exc}") from None
        (tmp / "manifest.json").write_text(json.dumps({
            "dialect": name,
            "xml": str(xml_path),
            "files": [f.name for f in files],
            "pymavlink": pymavlink_version(),
            "python": sys.version.split()[0],
        }, indent=1) + "\n")
        try:
            os.rename(tmp, final)
        except OSError:
            # Another process won the race (final exists and is not empty): use its copy.
            if not (final / f"{name}.py").is_file():
                raise DialectError(f"{xml_path}: cannot move the generated dialect into {final}") from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return final


def load_dialect(xml_path: Path | str = DEFAULT_XML) -> types.ModuleType:
    """Generate (if needed) and import the dialect; return the module (`pymavlink.dialects.v20.<name>`).

    Afterwards `mavutil.mavlink_connection(url, dialect=<name>)` uses it. Idempotent, cached in-process."""
    xml_path = Path(xml_path).resolve()
    key = str(xml_path)
    mod = _loaded.get(key)
    if mod is not None:
        return mod
    with _lock:
        mod = _loaded.get(key)
        if mod is not None:
            return mod
        folder = generate(xml_path)
        name = dialect_name(xml_path)
        modname = f"pymavlink.dialects.v20.{name}"
        path = folder / f"{name}.py"

        import pymavlink.dialects.v20 as v20

        if str(folder) not in list(v20.__path__):
            v20.__path__.append(str(folder))
        existing = sys.modules.get(modname)
        if existing is not None and Path(getattr(existing, "__file__", "") or "").resolve() == path.resolve():
            mod = existing
        else:
            # Load our file explicitly: a stale module of the same name elsewhere on __path__ (for example one
            # that pymavlink's own fallback generated into site-packages) must not shadow it.
            spec = importlib.util.spec_from_file_location(modname, path)
            if spec is None or spec.loader is None:
                raise DialectError(f"{xml_path}: cannot import the generated module {path}")
            mod = importlib.util.module_from_spec(spec)
            sys.modules[modname] = mod
            try:
                spec.loader.exec_module(mod)
            except Exception as exc:
                sys.modules.pop(modname, None)
                if existing is not None:
                    sys.modules[modname] = existing
                raise DialectError(f"{xml_path}: the generated module {path} does not import: {exc}") from exc
        setattr(v20, name, mod)
        _loaded[key] = mod
        return mod
