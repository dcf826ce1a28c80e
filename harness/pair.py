"""The one place that says how the simulator and the autopilot are started as a pair of processes: their
command lines on a sim link (UDP, the simulator listening) and a CAN bus port, both writing into one run
folder. The launcher (harness.launch), benchmarks.common.run_pair and the ground-station tests build their
processes from these, so a flag changes in one place."""
from __future__ import annotations

import os
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["ROOT", "autopilot_base", "autopilot_command", "sitl_command"]

ROOT = Path(__file__).resolve().parents[1]  # the processes run here (the repository's root)


def autopilot_base() -> list[str]:
    """How the autopilot is started: AUV_LAUNCH_AUTOPILOT (split as a shell would), else python -m autopilot."""
    env = os.environ.get("AUV_LAUNCH_AUTOPILOT")
    return shlex.split(env) if env else [sys.executable, "-m", "autopilot"]


def sitl_command(sim_port: int, can_port: int, out: Path | str, *args: str,
                 prefix: Sequence[str] | None = None) -> list[str]:
    """auv-sitl listening on udpin:127.0.0.1:sim_port, the fin node on CAN port can_port, results into out;
    args are appended (--scenario, --realtime, ...). prefix replaces [python, -m] (e.g. a profiler)."""
    return [*(prefix or (sys.executable, "-m")), "sitl", "--sim-url", f"udpin:127.0.0.1:{sim_port}", "--can-port",
            str(can_port), "--out", str(out), *args]


def autopilot_command(sim_port: int, can_port: int, out: Path | str, *args: str, gcs: Sequence[str] = (),
                      prefix: Sequence[str] | None = None) -> list[str]:
    """auv-autopilot sending to the simulator on udpout:127.0.0.1:sim_port, the fins on CAN port can_port, its
    results into out, one --gcs per ground-station URL; args are appended. prefix replaces the start of the
    command (default autopilot_base())."""
    cmd = [*(list(prefix) + ["autopilot"] if prefix else autopilot_base()), "--sim-url",
           f"udpout:127.0.0.1:{sim_port}", "--can-port", str(can_port), "--out", str(out), *args]
    for url in gcs:
        cmd += ["--gcs", url]
    return cmd
