"""auv-sitl: the simulator process (also `python -m sitl`)."""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from configs.can import load_can_profile
from configs.scenario import DEFAULT_SCENARIO, load_scenario
from configs.schema import ConfigError


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="auv-sitl", description="AUV simulator: 6-DOF vehicle, ocean, LBL network, "
                                 "moving dock, CAN fin node; MAVLink sensors to the autopilot")
    ap.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario file (configs/scenarios/)")
    ap.add_argument("--sim-url", default="udpin:127.0.0.1:14560",
                    help="MAVLink link to the autopilot (the simulator listens; loopback only)")
    ap.add_argument("--can-profile", default=None, help="CAN profile from configs/can.toml (default: "
                    "$AUV_CAN_PROFILE or 'default')")
    ap.add_argument("--can-port", type=int, default=None, help="UDP port of the loopback CAN bus")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", default=True, help="the simulator owns time (default)")
    mode.add_argument("--realtime", action="store_true", help="run on the wall clock")
    ap.add_argument("--speedup", type=float, default=1.0, help="real-time mode: simulated s per wall s")
    ap.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    ap.add_argument("--time-limit", type=float, default=None, help="override the scenario's time limit (s)")
    ap.add_argument("--command-timeout", type=float, default=2.0,
                    help="lockstep: wall seconds to wait for a command before stepping without it")
    ap.add_argument("--silence-stop", type=float, default=10.0, metavar="S",
                    help="lockstep: end the run after S wall seconds without a command (0: never)")
    ap.add_argument("--connect-timeout", type=float, default=60.0, help="wall seconds to wait for the autopilot")
    ap.add_argument("--out", type=Path, default=None, help="write truth.npz and sitl_result.json here")
    ap.add_argument("--lbl-off-after", type=float, default=None, metavar="S",
                    help="fault injection: the LBL network stops answering after S simulated seconds")
    ap.add_argument("--fin-silent-after", type=float, default=None, metavar="S",
                    help="fault injection: the fin node stops sending status frames after S simulated seconds")
    ap.add_argument("--fault", action="append", default=[], metavar="KIND@START[+DUR][:NAME=V,...]",
                    help="schedule a fault (repeatable), added to the scenario's [[faults]]: e.g. "
                         "fin_jam@30:fin=0,angle_deg=15, dvl_lost@60+30, beacon_dead@0:beacon=1 (docs/faults.md)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    from sitl.app import SitlOptions, Stop, run

    try:
        if Path(args.scenario).suffix == ".json":  # an effective scenario, as the launcher writes it
            from configs.scenario_json import load_scenario_json

            scenario = load_scenario_json(args.scenario)
        else:
            scenario = load_scenario(args.scenario)
        if args.seed is not None or args.time_limit is not None:
            run_cfg = scenario.run
            if args.seed is not None:
                run_cfg = replace(run_cfg, seed=args.seed)
            if args.time_limit is not None:
                run_cfg = replace(run_cfg, time_limit_s=args.time_limit)
            scenario = replace(scenario, run=run_cfg, judge=replace(scenario.judge, time_limit_s=run_cfg.time_limit_s))
        if args.fault:
            from configs.scenario import parse_fault

            scenario = replace(scenario, faults=scenario.faults + tuple(parse_fault(f) for f in args.fault))
        profile = load_can_profile(args.can_profile, port=args.can_port)
    except (ConfigError, ValueError, ImportError) as exc:
        print(f"auv-sitl: {exc}", file=sys.stderr)
        return 2
    if args.speedup <= 0:
        print("auv-sitl: --speedup must be positive", file=sys.stderr)
        return 2
    if not args.silence_stop >= 0:
        print("auv-sitl: --silence-stop must be >= 0", file=sys.stderr)
        return 2
    opts = SitlOptions(sim_url=args.sim_url, can_profile=profile, lockstep=not args.realtime, speedup=args.speedup,
                       command_timeout_s=args.command_timeout, silence_stop_s=args.silence_stop,
                       connect_timeout_s=args.connect_timeout,
                       out_dir=args.out, progress=None if args.quiet else (lambda s: print(s, flush=True)),
                       lbl_off_after_s=args.lbl_off_after, fin_silent_after_s=args.fin_silent_after)
    try:
        result = run(scenario, opts)
    except (Stop, TimeoutError) as exc:
        print(f"auv-sitl: {exc}", file=sys.stderr)
        return 3
    print(json.dumps({k: result[k] for k in ("docked", "reason", "time_s", "steps", "rtf", "late_commands",
                                             "truth_sha256")}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
