"""auv-autopilot: the vehicle computer's daemon (also `python -m autopilot`)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from configs.autopilot import DEFAULT_AUTOPILOT, load_autopilot
from configs.can import load_can_profile
from configs.control import LAWS, load_control
from configs.docking import load_docking
from configs.homing import load_homing
from configs.los import load_los
from configs.scenario import load_chart_obstacles
from configs.schema import ConfigError
from configs.vehicle import load_vehicle


def build(args: argparse.Namespace):
    from autopilot.core import Autopilot, Mode
    from autopilot.mission import MissionSettings
    from autopilot.nav.dock_estimator import DockParams
    from autopilot.nav.ekf import EkfParams
    from guidance.homing import PotentialParams
    from guidance.los import LosParams
    from guidance.vector_field import WeightSchedule

    cfg = load_autopilot(args.config)
    vehicle = load_vehicle(cfg.vehicle_file)
    control = load_control()
    hom, dock, m = load_homing(), load_docking(), cfg.mission
    settings = MissionSettings(
        mission=m, homing_resolution_m=hom.resolution_m, safety_radius_m=hom.safety_radius_m,
        potential=PotentialParams(**hom.potential_kwargs()), schedule=WeightSchedule(**dock.schedule_args()),
        turn_radius_m=dock.turn_radius_m, path_step_s=dock.step_s, arrive_radius_m=dock.arrive_radius_m,
        path_max_time_s=dock.max_time_s, capture_radius_m=dock.capture_radius_m,
        waypoint_spacing_m=dock.waypoint_spacing_m, los=LosParams(**load_los()))
    ekf_params, dock_params = _navigation_params()
    ap = Autopilot(cfg, vehicle, control, settings, load_chart_obstacles(cfg.chart_file), ekf_params, dock_params,
                   law=args.law)
    if args.arm:
        ap.arm(True)
    if args.mode:
        ap.set_mode(Mode(args.mode))
    profile = load_can_profile(args.can_profile or None, port=args.can_port)
    return cfg, ap, profile


def _navigation_params():
    from autopilot.nav.dock_estimator import DockParams
    from autopilot.nav.ekf import EkfParams

    from configs.navigation import load_navigation

    nav = load_navigation()
    return EkfParams(**nav.ekf), DockParams(**nav.dock)


def main(argv: list[str] | None = None) -> int:
    ap_ = argparse.ArgumentParser(prog="auv-autopilot", description="AUV autopilot daemon")
    ap_.add_argument("--config", type=Path, default=DEFAULT_AUTOPILOT)
    ap_.add_argument("--sim-url", default=None, help="MAVLink link to the simulator / sensors (default from config)")
    ap_.add_argument("--can-profile", default=None)
    ap_.add_argument("--can-port", type=int, default=None)
    ap_.add_argument("--law", choices=LAWS, default=None, help="control law (default from configs/control.toml)")
    ap_.add_argument("--arm", action="store_true", help="arm at start (no ground station yet)")
    ap_.add_argument("--mode", choices=["MANUAL", "HOLD", "AUTO", "HOMING", "DOCKING", "SURFACE"], default=None)
    mode = ap_.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", default=None)
    mode.add_argument("--realtime", action="store_true")
    ap_.add_argument("--rate", type=float, default=None, help="loop rate in Hz (10-200)")
    ap_.add_argument("--out", type=Path, default=None, help="write autopilot.json (modes, events) here")
    ap_.add_argument("--idle-timeout", type=float, default=10.0,
                     help="lockstep: stop when the simulator has been silent this long (wall seconds)")
    ap_.add_argument("--quiet", action="store_true")
    args = ap_.parse_args(argv)
    try:
        cfg, ap, profile = build(args)
    except (ConfigError, ValueError) as exc:
        print(f"auv-autopilot: {exc}", file=sys.stderr)
        return 2
    rate = args.rate if args.rate is not None else cfg.rate_hz
    if not 10.0 <= rate <= 200.0:
        print("auv-autopilot: --rate must be within 10-200 Hz", file=sys.stderr)
        return 2
    lockstep = cfg.lockstep if not args.realtime else False
    from autopilot.daemon import run
    from drivers.can_bus import open_bus

    bus = open_bus(profile)
    try:
        run(ap, sim_url=args.sim_url or cfg.sim_url, can_bus=bus, lockstep=lockstep, rate_hz=rate, out_dir=args.out,
            idle_timeout_s=args.idle_timeout,
            log=(lambda s: None) if args.quiet else (lambda s: print(s, flush=True)))
    finally:
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
