"""The optional compiled kernels (setup.py builds them from C files in the tree) and a check that a build is
the build of the source beside it.

setup.py compiles each kernel with the SHA-256 of its C file (the macro SOURCE_SHA256, exposed as the module's
SOURCE_SHA256). `load_kernel` imports a kernel only if that hash is the hash of the C file now in the tree:
after the C file changes, a build left over from before is refused with a warning that says how to rebuild,
and the Python path runs instead. Where the C file is not shipped (an installed wheel) the build is trusted.

Every load is recorded, so that a run can say which kernel it ran (`kernel_report`, written into
sitl_result.json, autopilot.json and the benchmarks' JSON).
"""
from __future__ import annotations

import hashlib
import importlib
import os
import warnings
from pathlib import Path
from typing import Any

__all__ = ["KernelStatus", "kernel_report", "load_kernel", "source_sha256"]

ROOT = Path(__file__).resolve().parents[1]
REBUILD = "python setup.py build_ext --inplace"

# module name -> what load_kernel found: "c" (loaded, source hash matches), "c, source not shipped", "absent"
# (not built), "stale" (built from another source: refused); kernel_report adds "disabled by VAR"
KernelStatus = str
_STATUS: dict[str, KernelStatus] = {}
_DISABLE_ENV: dict[str, str] = {}


def source_sha256(path: Path) -> str:
    """The SHA-256 of a kernel's C file, as setup.py compiles it in."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_kernel(module: str, source: str, disable_env: str | None = None) -> Any | None:
    """The compiled module `module` (dotted name) built from `source` (a path relative to the project root), or
    None when it is absent or stale. `disable_env` names the environment variable with which its user runs the
    Python path instead (read by the user at construction; the report says so while it is set)."""
    if disable_env:
        _DISABLE_ENV[module] = disable_env
    try:
        mod = importlib.import_module(module)
    except ImportError:
        _STATUS[module] = "absent"
        return None
    src = ROOT / source
    if not src.is_file():
        _STATUS[module] = "c, source not shipped"
        return mod
    built = getattr(mod, "SOURCE_SHA256", "none")
    if built != source_sha256(src):
        _STATUS[module] = "stale"
        warnings.warn(f"{module} was built from another version of {source} (built {built[:12]}, source "
                      f"{source_sha256(src)[:12]}): refused, the Python path runs. Rebuild it with `{REBUILD}`.",
                      RuntimeWarning, stacklevel=2)
        return None
    _STATUS[module] = "c"
    return mod


def kernel_report() -> dict[str, KernelStatus]:
    """What each kernel loaded in this process is: module name -> status (see load_kernel), "disabled by VAR"
    while its environment variable is set."""
    out = {}
    for module, status in sorted(_STATUS.items()):
        env = _DISABLE_ENV.get(module)
        off = env is not None and os.environ.get(env, "").strip() not in ("", "0")
        out[module] = f"disabled by {env}" if off and status.startswith("c") else status
    return out
