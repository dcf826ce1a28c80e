"""Small helpers the benchmark scripts (and the end-to-end tests) use: writing their JSON, starting the
simulator and the autopilot as a lockstep pair, and ending the processes they started."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from configs.kernels import kernel_report

ROOT = Path(__file__).resolve().parents[1]


def kernels() -> dict[str, str]:
    """The compiled kernels of this tree and what became of them (configs.kernels): what this process, and the
    processes a benchmark starts from the same tree, run."""
    import autopilot.control.riccati  # noqa: F401 - importing them loads and checks the kernels
    import sitl.vehicle.dynamics  # noqa: F401

    return kernel_report()


def write_json(path: Path, result: Any, *, allow_nan: bool = True) -> None:
    """Write a benchmark's figures (numpy scalars become floats), with the kernels that ran (`kernels`); the
    folder is created if needed."""
    if isinstance(result, dict) and "kernels" not in result:
        result = {**result, "kernels": kernels()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2, default=float, allow_nan=allow_nan))


def finish(path: Path | None, result: Any, *, status: int = 0, allow_nan: bool = True) -> int:
    """The end of a benchmark's main: its figures written to `path` when one was given (--json, by
    `write_json`, so with the kernels that ran), and its exit status returned."""
    if path is not None:
        write_json(path, result, allow_nan=allow_nan)
    return status


def stop(proc: subprocess.Popen, grace_s: float = 5.0, *, group: bool = False) -> None:
    """End a process we started, by its pid: SIGTERM, then SIGKILL after grace_s. No-op if it has exited.
    group: the whole process group it leads (started with start_new_session=True: a campaign and its cluster)."""
    kill = os.killpg if group else os.kill
    if proc.poll() is None:
        kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            kill(proc.pid, signal.SIGKILL)
    proc.wait()


@dataclass
class PairRun:
    """How a pair run ended: return codes and stderr of both processes, and the wall time from their start to
    the simulator's exit."""

    sitl_rc: int
    sitl_err: str
    ap_rc: int
    ap_err: str
    launch_wall_s: float

    def check(self) -> None:
        """Raise unless both processes exited 0 (with the end of the failing one's stderr)."""
        for name, rc, err in (("auv-sitl", self.sitl_rc, self.sitl_err), ("auv-autopilot", self.ap_rc, self.ap_err)):
            if rc != 0:
                raise RuntimeError(f"{name} exited with {rc}: {err[-2000:]}")


def run_pair(out: Path, *, sitl_args: Sequence[str] = (), ap_args: Sequence[str] = (), gcs: str = "none",
             sitl_prefix: Sequence[str] | None = None, ap_prefix: Sequence[str] | None = None,
             timeout_s: float = 900.0, stop_autopilot: bool = False) -> PairRun:
    """auv-sitl (listening) and auv-autopilot (armed, AUTO, no saved state, ground-station link `gcs`) on free
    loopback ports, both writing into `out`; waits for the simulator's end, then the autopilot's (sent SIGTERM
    first when stop_autopilot: a real-time daemon runs until told to stop); both are stopped by pid in any
    case. `*_prefix` replaces [python, -m] for one side (e.g. a profiler)."""
    from drivers.can_loopback import free_port as free_can_port
    from drivers.mavlink_link import free_udp_port
    from harness.pair import autopilot_command, sitl_command

    sim_port, can_port = free_udp_port(), free_can_port()
    sitl_cmd = sitl_command(sim_port, can_port, out, "--quiet", *sitl_args, prefix=sitl_prefix)
    ap_cmd = autopilot_command(sim_port, can_port, out, "--arm", "--mode", "AUTO", "--quiet", "--idle-timeout", "2",
                               "--no-state", *ap_args, gcs=[gcs], prefix=ap_prefix or (sys.executable, "-m"))
    t0 = time.monotonic()
    sitl = subprocess.Popen(sitl_cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ap = subprocess.Popen(ap_cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _, sitl_err = sitl.communicate(timeout=timeout_s)
        launch_wall = time.monotonic() - t0
        if stop_autopilot and ap.poll() is None:
            os.kill(ap.pid, signal.SIGTERM)
        _, ap_err = ap.communicate(timeout=60)
    finally:
        for p in (sitl, ap):
            stop(p)
    return PairRun(sitl.returncode, sitl_err, ap.returncode, ap_err, launch_wall)
