"""End-to-end lockstep speed of the whole system: auv-sitl and auv-autopilot as two real processes over loopback
sockets (MAVLink UDP, loopback CAN bus) on the default scenario (configs/scenarios/dock.toml, 50 Hz), run to its
end (docked, failed or the time limit).

- e2e_rtf = sim_s / wall_s: simulated seconds per wall second, both from the simulator's sitl_result.json.
  wall_s is the simulator's monotonic clock from its first step (once the autopilot has said anything on the
  sim link) to the end of its last step, so process start-up, imports and the dialect load are not in it.
- launch_wall_s: the benchmark's own clock from starting the processes to the simulator's exit (with start-up).
- the per-process figures they write: the autopilot's tick timing (autopilot.json: nav, guidance, control,
  io, tick; median and p99 in microseconds) and the simulator's late commands and MAVLink bad packets.

    python -m benchmarks.lockstep --json out/lockstep.json [--time-limit S] [--seed N]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from benchmarks.common import finish
from benchmarks.common import run_pair as pair_run
from drivers.mavlink_link import free_udp_port


def run_pair(out: Path, *, time_limit_s: float | None = None, seed: int | None = None,
             sitl_prefix: list[str] | None = None, ap_prefix: list[str] | None = None,
             timeout_s: float = 900.0) -> dict:
    """Run auv-sitl and auv-autopilot in lockstep once; returns the figures. `*_prefix` replaces
    [python, -m] for one side (e.g. [python, -m, cProfile, -o, FILE, -m] to profile it)."""
    sitl_args = ["--connect-timeout", "60"]
    if time_limit_s is not None:
        sitl_args += ["--time-limit", str(time_limit_s)]
    if seed is not None:
        sitl_args += ["--seed", str(seed)]
    # a ground-station link as in use (1 Hz heartbeat, default telemetry rates)
    run = pair_run(out, sitl_args=sitl_args, gcs=f"udpout:127.0.0.1:{free_udp_port()}", sitl_prefix=sitl_prefix,
                   ap_prefix=ap_prefix, timeout_s=timeout_s)
    run.check()
    launch_wall = run.launch_wall_s
    res = json.loads((out / "sitl_result.json").read_text())
    apj = json.loads((out / "autopilot.json").read_text())
    sim_s, wall_s = res["sim_time_s"], res["wall_s"]
    return {
        "e2e_rtf": sim_s / wall_s if wall_s > 0 else None,
        "sim_s": sim_s,
        "wall_s": wall_s,
        "steps": res["steps"],
        "us_per_step": wall_s / res["steps"] * 1e6 if res["steps"] else None,
        "launch_wall_s": launch_wall,
        "sitl": {"rtf": res["rtf"], "late_commands": res["late_commands"],
                 "mavlink_bad_packets": res["mavlink_bad_packets"], "fin_node": res["fin_node"],
                 "kernels": res["kernels"]},
        "autopilot": {"ticks": apj["ticks"], "timing": apj["timing"], "bad_fin_frames": apj["bad_fin_frames"],
                      "final_mode": apj["final_mode"], "failsafes": apj["failsafes"], "kernels": apj["kernels"]},
        "outcome": {"docked": res["docked"], "reason": res["reason"], "time_s": res["time_s"],
                    "entrance": res["entrance"], "truth_sha256": res["truth_sha256"], "seed": res["seed"]},
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", type=Path)
    p.add_argument("--time-limit", type=float, default=None, help="simulated seconds (default: the scenario's)")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--out", type=Path, default=None, help="keep the run's files here (default: a temporary folder)")
    p.add_argument("--profile", type=Path, default=None, metavar="DIR",
                   help="run both processes under cProfile, writing DIR/sitl.prof and DIR/autopilot.prof "
                        "(slower: the figures are then not the benchmark's)")
    args = p.parse_args(argv)
    if args.time_limit is not None and args.time_limit <= 0:
        p.error("--time-limit must be positive")
    kw: dict = {"time_limit_s": args.time_limit, "seed": args.seed}
    if args.profile is not None:
        args.profile.mkdir(parents=True, exist_ok=True)
        prof = [sys.executable, "-m", "cProfile", "-o"]
        kw["sitl_prefix"] = prof + [str(args.profile.resolve() / "sitl.prof"), "-m"]
        kw["ap_prefix"] = prof + [str(args.profile.resolve() / "autopilot.prof"), "-m"]
    if args.out is not None:
        r = run_pair(args.out, **kw)
    else:
        with tempfile.TemporaryDirectory() as d:
            r = run_pair(Path(d), **kw)
    o = r["outcome"]
    print(f"e2e_rtf {r['e2e_rtf']:7.1f}  ({r['sim_s']:.1f} sim s in {r['wall_s']:.2f} wall s, {r['steps']} steps, "
          f"{r['us_per_step']:.0f} us per step; {r['launch_wall_s']:.2f} s with start-up)")
    print(f"sitl: rtf {r['sitl']['rtf']:.1f}, late commands {r['sitl']['late_commands']}, "
          f"bad MAVLink packets {r['sitl']['mavlink_bad_packets']}")
    for k, v in r["autopilot"]["timing"].items():
        print(f"autopilot {k:12s} median {v['median']:7.1f}  p99 {v['p99']:7.1f}")
    print(f"outcome: docked {o['docked']} ({o['reason']}) at {o['time_s']:.2f} s, truth {o['truth_sha256'][:16]}")
    return finish(args.json, r)


if __name__ == "__main__":
    sys.exit(main())
