"""Autopilot tick cost and scheduler jitter, from real runs of the two processes:

- a lockstep run of the default scenario (auv-sitl + auv-autopilot over loopback sockets): per-stage compute
  time of the tick, nav_us, guidance_us, control_us, io_us and tick_us (median and p99);
- a real-time run at 50 Hz for --realtime-seconds with the simulator beside it (also real time): jitter_p99_ms
  (how late ticks start against the monotonic deadline) and overruns (ticks more than one period late).

    python -m benchmarks.tick --json out/tick.json
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.common import stop, write_json
from drivers.can_loopback import free_port as free_can_port
from drivers.mavlink_link import free_udp_port

ROOT = Path(__file__).resolve().parents[1]


def pair(out: Path, sitl_extra: list[str], ap_extra: list[str], timeout_s: float) -> dict:
    sim_port, can_port = free_udp_port(), free_can_port()
    sitl = subprocess.Popen([sys.executable, "-m", "sitl", "--sim-url", f"udpin:127.0.0.1:{sim_port}", "--can-port",
                             str(can_port), "--out", str(out), "--quiet"] + sitl_extra, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ap = subprocess.Popen([sys.executable, "-m", "autopilot", "--sim-url", f"udpout:127.0.0.1:{sim_port}",
                           "--can-port", str(can_port), "--arm", "--mode", "AUTO", "--out", str(out), "--quiet",
                           "--idle-timeout", "2", "--gcs", "none", "--no-state"] + ap_extra, cwd=ROOT,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        sitl.communicate(timeout=timeout_s)
        if "--realtime" in ap_extra:  # a real-time daemon runs until told to stop
            os.kill(ap.pid, signal.SIGTERM)
        ap.communicate(timeout=60)
    finally:
        for p in (sitl, ap):
            stop(p)
    return json.loads((out / "autopilot.json").read_text())


def main(argv: list[str] | None = None) -> int:
    ap_ = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap_.add_argument("--json", type=Path)
    ap_.add_argument("--realtime-seconds", type=float, default=60.0)
    args = ap_.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        lock = pair(Path(d) / "lockstep", [], [], 900)
        rt = pair(Path(d) / "realtime", ["--realtime", "--time-limit", str(args.realtime_seconds)], ["--realtime"],
                  args.realtime_seconds + 120)
    result = {k: v for k, v in lock["timing"].items()}
    result.update({"jitter_p99_ms": rt["jitter_p99_ms"], "overruns": rt["overruns"], "realtime_ticks": rt["ticks"],
                   "lockstep_ticks": lock["ticks"]})
    for k in ("nav_us", "guidance_us", "control_us", "io_us", "tick_us"):
        print(f"{k:12s} median {result[k]['median']:8.1f}   p99 {result[k]['p99']:8.1f}")
    print(f"real time 50 Hz, {rt['ticks']} ticks: jitter_p99_ms {rt['jitter_p99_ms']:.3f}  overruns {rt['overruns']}")
    if args.json:
        write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
