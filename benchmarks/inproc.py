"""In-process lockstep runs (harness.inproc: the autopilot and the simulator in one process, step for step as
the two processes run them over MAVLink and CAN), from the command line:

    python -m benchmarks.inproc                       # the default scenario; prints its truth_sha256
    python -m benchmarks.inproc --sweep 20 --seed 1 [--jobs 2] [--json PATH] [--truth]

--truth keeps every run's truth log and prints its truth_sha256 and one hash over the sweep's (in variation
order): what a change that must not alter behaviour is checked with against its base commit.

--sweep runs its variations through harness.engine.run_many, the engine of auv-campaign and benchmarks.docking
(more than one job: a Dask LocalCluster). The names below are harness.inproc's, kept here for scripts.
"""
from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

from benchmarks.common import write_json
from configs.scenario import DEFAULT_SCENARIO, load_scenario
from configs.sweep import DEFAULT_SWEEP
from harness.engine import run_many
from harness.inproc import (
    Job,
    Probe,
    build_autopilot,
    job_scenario,
    run_job,
    run_scenario,
    sweep_scenario,
)

__all__ = ["Job", "Probe", "build_autopilot", "job_scenario", "main", "run_job", "run_many", "run_scenario",
           "sweep_scenario"]


def _line(label: str, res: dict) -> str:
    e = res["entrance"]
    return (f"{label:>6}  {'DOCKED' if res['docked'] else 'miss  '}  {res['reason']:<22} "
            f"lateral {e['lateral_err_m']:+6.2f} m"
            f"  vertical {e['vertical_err_m']:+5.2f} m  heading {e['heading_err_deg']:+6.1f} deg  speed "
            f"{e['speed_m_s']:4.2f} m/s  t {res['time_s']:6.1f} s  (wall {res['wall_s']:.0f} s)")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.inproc", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="the (base) scenario file")
    p.add_argument("--sweep", type=int, default=0, metavar="N", help="run N seeded variations (harness.variations)")
    p.add_argument("--seed", type=int, default=1, help="the sweep seed")
    p.add_argument("--start", type=int, default=0, help="first variation index")
    p.add_argument("--sweep-ranges", type=Path, default=DEFAULT_SWEEP, help="the sweep ranges file")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (more than 1: a Dask LocalCluster)")
    p.add_argument("--law", default=None, help="control law (default from configs/control.toml)")
    p.add_argument("--json", type=Path, default=None, help="write the results here")
    p.add_argument("--truth", action="store_true", help="keep each run's truth log and print its hash")
    args = p.parse_args(argv)
    if args.sweep <= 0:
        res = run_scenario(load_scenario(args.scenario), law=args.law)
        print(_line("base", res), flush=True)
        print(f"truth_sha256 {res['truth_sha256']}")
        if args.json is not None:
            write_json(args.json, {"runs": [res]})
        return 0 if res["docked"] else 1
    jobs = [Job("sweep", args.seed, i, str(args.scenario), str(args.sweep_ranges), args.law, truth=args.truth)
            for i in range(args.start, args.start + args.sweep)]
    results: list[dict] = []
    for res in run_many(jobs, args.jobs):
        results.append(res)
        print(_line(f"#{res['index']}", res), flush=True)
    docked = sum(r["docked"] for r in results)
    lat = [abs(r["entrance"]["lateral_err_m"]) for r in results]
    print(f"docked {docked} of {len(results)} ({100.0 * docked / len(results):.0f} %), sweep seed {args.seed}; "
          f"|lateral| median {sorted(lat)[len(lat) // 2]:.2f} m, max {max(lat):.2f} m")
    if args.truth:
        ordered = sorted(results, key=lambda r: r["index"])
        for r in ordered:
            print(f"#{r['index']} truth_sha256 {r['truth_sha256']}")
        hashes = [r["truth_sha256"] for r in ordered]
        print(f"sweep_truth_sha256 {hashlib.sha256(''.join(hashes).encode()).hexdigest()}")
    if args.json is not None:
        write_json(args.json, {"sweep_seed": args.seed, "docked": docked, "runs": len(results),
                               "success_rate": docked / len(results),
                               "results": [{k: v for k, v in r.items() if k not in ("events",)} for r in results]},
                   allow_nan=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
