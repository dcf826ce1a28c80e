"""Small helpers every benchmark script uses: writing its JSON and ending the processes it started."""
from __future__ import annotations

import json
import os
import signal
import subprocess
from pathlib import Path
from typing import Any


def write_json(path: Path, result: Any, *, allow_nan: bool = True) -> None:
    """Write a benchmark's figures (numpy scalars become floats); the folder is created if needed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2, default=float, allow_nan=allow_nan))


def stop(proc: subprocess.Popen, grace_s: float = 5.0) -> None:
    """End a process we started, by its pid: SIGTERM, then SIGKILL after grace_s. No-op if it has exited."""
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
