"""`auv-launch`: the command line of the launcher (harness.launch: one run; harness.sweep: a seeded sweep of
them). Kept apart from the library so that the sweep imports the launcher, and the command line both, with no
import circle."""
from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading
from pathlib import Path

from configs.scenario import DEFAULT_SCENARIO
from configs.schema import ConfigError
from configs.sweep import parse_vary
from drivers.can_bus import CanBusUnavailable
from harness.launch import EXIT_USAGE, LaunchOptions, run_once


def _summary(status: int, rep: dict, out: Path) -> str:
    e = rep.get("entrance") or {}
    ent = ""
    if e:
        ent = (f"; lateral {e['lateral_err_m']:+.2f} m, vertical {e['vertical_err_m']:+.2f} m, heading "
               f"{e['heading_err_deg']:+.1f} deg, speed {e['speed_m_s']:.2f} m/s")
    word = "DOCKED" if rep.get("docked") else "NOT DOCKED"
    return f"{word} ({rep.get('reason')}) at t {rep.get('time_s', 0.0):.1f} s{ent}; run folder {out} (exit {status})"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="auv-launch", description="Run a homing-and-docking mission: auv-sitl + "
                                "auv-autopilot on loopback, a run folder with logs, report.json and plots; or a "
                                "seeded sweep (--sweep N)")
    p.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario file (configs/scenarios/)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--realtime", action="store_true", help="run on the wall clock (default: lockstep)")
    mode.add_argument("--speedup", type=float, default=None, metavar="N", help="real time, N simulated s per wall s")
    p.add_argument("--gcs-out", action="append", default=[], metavar="URL",
                   help="add a ground-station link to the autopilot (pymavlink string, e.g. udpout:127.0.0.1:14550)")
    p.add_argument("--mavproxy", action="store_true", help="start MAVProxy on its own link, in the foreground")
    p.add_argument("--can-profile", default=None, help="CAN profile (configs/can.toml)")
    p.add_argument("--out", type=Path, default=None, help="run folder (default out/run; sweeps out/sweep)")
    p.add_argument("--seed", type=int, default=None, help="scenario seed override; with --sweep the sweep seed")
    p.add_argument("--time-limit", type=float, default=None, metavar="S", help="override the time limit (sim s)")
    p.add_argument("--law", default=None, help="control law of the autopilot")
    p.add_argument("--sweep", type=int, default=None, metavar="N", help="run N seeded variations (harness.sweep)")
    p.add_argument("--jobs", type=int, default=None, metavar="J", help="sweep: parallel runs (default: CPU count)")
    p.add_argument("--vary", default=None, metavar="SEED,INDEX", help="run one variation of the scenario")
    p.add_argument("--sweep-ranges", type=Path, default=None, metavar="TOML",
                   help="the sweep ranges of --vary (default configs/scenarios/sweep.toml)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    p.add_argument("--no-can-log", action="store_true", help="do not record the CAN bus")
    p.add_argument("--progress", choices=("auto", "bar", "lines", "none"), default="auto")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.speedup is not None and not (math.isfinite(args.speedup) and args.speedup > 0):
            raise ValueError("--speedup must be a positive number")
        if args.time_limit is not None and not (math.isfinite(args.time_limit) and args.time_limit > 0):
            raise ValueError("--time-limit must be a positive number of seconds")
        vary = parse_vary(args.vary) if args.vary else None
    except ValueError as exc:
        print(f"auv-launch: {exc}", file=sys.stderr)
        return EXIT_USAGE
    stop = threading.Event()

    def on_signal(signum, _frame):
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        if args.sweep is not None:
            from harness.sweep import run_sweep

            if args.sweep <= 0 or (args.jobs is not None and args.jobs <= 0):
                print("auv-launch: --sweep N and --jobs J must be positive", file=sys.stderr)
                return EXIT_USAGE
            base = LaunchOptions(scenario=args.scenario, out=args.out or Path("out/sweep"),
                                 time_limit_s=args.time_limit, realtime=args.realtime, speedup=args.speedup or 1.0,
                                 can_profile=args.can_profile, can_log=not args.no_can_log,
                                 plots=not args.no_plots, law=args.law, progress="none")
            try:
                return run_sweep(base, args.sweep, args.seed if args.seed is not None else 1,
                                 args.jobs or os.cpu_count() or 1, stop)
            except (ConfigError, ValueError, ImportError) as exc:
                print(f"auv-launch: {exc}", file=sys.stderr)
                return EXIT_USAGE
        opts = LaunchOptions(scenario=args.scenario, out=args.out or Path("out/run"), vary=vary,
                             sweep_ranges=args.sweep_ranges, seed=args.seed,
                             time_limit_s=args.time_limit, realtime=args.realtime, speedup=args.speedup or 1.0,
                             gcs_out=args.gcs_out, mavproxy=args.mavproxy, can_profile=args.can_profile,
                             can_log=not args.no_can_log, plots=not args.no_plots, law=args.law,
                             progress=args.progress)
        try:
            status, rep = run_once(opts, stop)
        except (ConfigError, ValueError, ImportError, CanBusUnavailable) as exc:
            print(f"auv-launch: {exc}", file=sys.stderr)
            return EXIT_USAGE
        print(_summary(status, rep, opts.out), flush=True)
        return status
    finally:
        for s, h in old.items():
            signal.signal(s, h)


if __name__ == "__main__":
    sys.exit(main())
