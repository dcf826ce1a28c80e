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
import sys
import tempfile
from pathlib import Path

from benchmarks.common import finish, run_pair


def pair(out: Path, sitl_extra: list[str], ap_extra: list[str], timeout_s: float) -> dict:
    run = run_pair(out, sitl_args=sitl_extra, ap_args=ap_extra, timeout_s=timeout_s,
                   stop_autopilot="--realtime" in ap_extra)  # a real-time daemon runs until told to stop
    run.check()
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
    return finish(args.json, result)


if __name__ == "__main__":
    sys.exit(main())
