"""auv-autopilot: the vehicle computer's daemon (also `python -m autopilot`)."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from configs.autopilot import DEFAULT_AUTOPILOT, load_autopilot
from configs.can import load_can_profile
from configs.control import DEFAULT_CONTROL, LAWS, load_control
from configs.docking import DEFAULT_DOCKING, load_docking
from configs.homing import DEFAULT_HOMING, load_homing
from configs.los import DEFAULT_LOS, load_los
from configs.modes import MODES
from configs.param_metadata import Loader
from configs.scenario import load_chart_obstacles
from configs.schema import ConfigError, read_toml
from configs.vehicle import load_vehicle

LOADERS: dict[str, Loader] = {"autopilot": load_autopilot, "control": load_control, "los": load_los,
                              "docking": load_docking, "homing": load_homing}


def default_state_dir() -> Path:
    """Where the parameter and mission stores live: $AUV_STATE_DIR, else $XDG_STATE_HOME/auv-autopilot, else
    ~/.local/state/auv-autopilot."""
    if os.environ.get("AUV_STATE_DIR"):
        return Path(os.environ["AUV_STATE_DIR"])
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "auv-autopilot"


def mission_settings(objects: dict):
    """The mission's settings from the parsed autopilot, homing, docking and LoS configs."""
    from autopilot.homing_docking import MissionSettings
    from guidance.homing import PotentialParams
    from guidance.los import LosParams
    from guidance.vector_field import WeightSchedule

    hom, dock, m = objects["homing"], objects["docking"], objects["autopilot"].mission
    return MissionSettings(
        mission=m, homing_resolution_m=hom.resolution_m, safety_radius_m=hom.safety_radius_m,
        potential=PotentialParams(**hom.potential_kwargs()), schedule=WeightSchedule(**dock.schedule_args()),
        turn_radius_m=dock.turn_radius_m, path_step_s=dock.step_s, arrive_radius_m=dock.arrive_radius_m,
        path_max_time_s=dock.max_time_s, capture_radius_m=dock.capture_radius_m,
        waypoint_spacing_m=dock.waypoint_spacing_m, align_distance_m=dock.align_distance_m,
        los=LosParams(**objects["los"]))


def param_store(args: argparse.Namespace):
    """The parameter store over the config files, with the --law override and the saved parameters applied."""
    from autopilot.gcs.params import ParamStore

    paths = {"autopilot": Path(args.config), "control": DEFAULT_CONTROL, "los": DEFAULT_LOS,
             "docking": DEFAULT_DOCKING, "homing": DEFAULT_HOMING}
    docs = {k: read_toml(p) for k, p in paths.items()}
    if getattr(args, "law", None):
        docs["control"]["law"] = args.law
    store = getattr(args, "params", None)
    if store is None and not getattr(args, "no_state", False):
        store = default_state_dir() / "params.json"
    ps = ParamStore(paths, LOADERS, store, docs)
    ps.load_store()
    return ps


def build(args: argparse.Namespace):
    from autopilot.core import Autopilot, Mode

    params = param_store(args)
    obj = params.objects
    cfg = obj["autopilot"]
    vehicle = load_vehicle(cfg.vehicle_file)
    ekf_params, dock_params, motion_params = _navigation_params()
    ap = Autopilot(cfg, vehicle, obj["control"], mission_settings(obj), load_chart_obstacles(cfg.chart_file),
                   ekf_params, dock_params, motion=motion_params)
    ap.params = params
    if args.arm:
        ap.arm(True)
    if args.mode:
        ap.set_mode(Mode(args.mode))
    profile = load_can_profile(args.can_profile or None, port=args.can_port)
    return cfg, ap, profile


def session_store(args: argparse.Namespace, ap) -> tuple:
    """The session record; after a crash while armed (and without --arm / --mode) the vehicle comes back armed in
    SURFACE (autopilot.session)."""
    from autopilot.core import Mode
    from autopilot.session import SessionStore, crashed_while_armed

    if args.session_store is not None:
        path = args.session_store
    elif args.no_state:
        path = None
    else:  # beside the parameter store (a run folder's, or the state directory's)
        path = (args.params.parent if args.params is not None else default_state_dir()) / "session.json"
    store = SessionStore(path)
    before = store.load()
    events: list[str] = []
    if crashed_while_armed(before) and not args.arm and args.mode is None:
        ap.arm(True)
        ap.set_mode(Mode.SURFACE)
        events.append(f"restarted after an unclean stop while armed in {before.get('mode')}: armed, SURFACE")
    return store, events


def log_dir(args: argparse.Namespace) -> Path | None:
    """The log folder (flight logs, parameter metadata; served over MAVLink FTP and the log protocol): --log-dir,
    else beside the parameter store (a run folder's, or the state directory's); none with --no-state."""
    if args.log_dir is not None:
        return args.log_dir
    if args.no_state:
        return None
    return (args.params.parent if args.params is not None else default_state_dir()) / "logs"


def write_param_metadata(folder: Path, params) -> list[Path]:
    """The parameter metadata files (configs.param_metadata) into the log folder, atomically."""
    from configs.param_metadata import (
        GENERAL_FILE,
        PARAMETER_FILE,
        build,
        component_general,
        metadata_uri,
        to_apm_pdef_xml,
        to_json,
    )
    from drivers.atomic_file import write_atomic

    files = {s: read_toml(p) for s, p in params.paths.items()}  # the files' values are the defaults
    meta = build(params.specs, params.paths, LOADERS, files)
    folder.mkdir(parents=True, exist_ok=True)
    out = [folder / PARAMETER_FILE, folder / "param_metadata.xml", folder / GENERAL_FILE]
    data = to_json(meta).encode()
    write_atomic(out[0], data)
    write_atomic(out[1], to_apm_pdef_xml(meta).encode())
    # the general file last: it names the parameters' file by its CRC (COMPONENT_METADATA points at it)
    write_atomic(out[2], component_general(data, metadata_uri(PARAMETER_FILE)).encode())
    return out


def save_flight_logs(flight_log, args: argparse.Namespace, folder: Path | None, ap, start_unix_s: float) -> None:
    """At exit: the flight log to --flight-log, and into the log folder as .npz and .tlog (autopilot.flight_tlog)."""
    if args.flight_log is not None:
        flight_log.save(args.flight_log)
    if folder is None or not flight_log.samples:  # a daemon that never flew leaves no log in the folder
        return
    import time

    from pymavlink.dialects.v20 import common as mavlink

    from autopilot.flight_tlog import write_tlog

    g = ap.cfg.gcs
    stem = folder / time.strftime("flight-%Y%m%d-%H%M%S", time.gmtime(start_unix_s))
    flight_log.save(stem.with_suffix(".npz"))
    write_tlog(flight_log, stem.with_suffix(".tlog"), mavlink.MAVLink(None, srcSystem=g.system_id, srcComponent=1),
               start_unix_s=start_unix_s, origin=(g.origin_lat_deg, g.origin_lon_deg),
               fin_max_rad=ap.vehicle.fin_max_rad, rpm_max=ap.vehicle.prop_max_rpm)


def apply_params(ap, params, source: str) -> list[str]:
    """Make an accepted parameter write take effect at the next tick."""
    obj = params.objects
    if source == "control":
        return [ap.reconfigure_control(obj["control"])]
    if source in ("autopilot", "los", "docking", "homing"):
        return ap.reconfigure(obj["autopilot"], mission_settings(obj))
    return []


def _navigation_params():
    from autopilot.nav.dock_estimator import DockParams
    from autopilot.nav.ekf import EkfParams
    from autopilot.nav.motion_filter import MotionFilterParams
    from configs.navigation import load_navigation

    nav = load_navigation()
    return EkfParams(**nav.ekf), DockParams(**nav.dock), MotionFilterParams(**nav.motion)


def make_gcs(args: argparse.Namespace, cfg, ap, rate_hz: float, log):
    """The ground-station server on the configured (or --gcs) links, or None when there are none."""
    urls = args.gcs if args.gcs is not None else list(cfg.gcs.urls)
    urls = [u for u in urls if u and u != "none"]
    if not urls:
        return None
    from autopilot.gcs.fence import (
        FENCE,
        items_from_chart,
        validate_fence,
        validate_fence_item,
    )
    from autopilot.gcs.mission_protocol import MissionServer
    from autopilot.gcs.server import GcsServer
    from autopilot.gcs.telemetry import Origin
    from drivers.gcs_link import GcsLink, load_signing_key
    from drivers.tlog import TlogWriter

    g = cfg.gcs
    key_file = args.signing_key_file if args.signing_key_file is not None else g.signing_key_file
    key = load_signing_key(key_file) if key_file else None
    if args.require_signing and key is None:
        raise ValueError("--require-signing: no signing key (--signing-key-file or [gcs] signing_key_file)")
    if key is None:
        log("MAVLink signing is off: any ground station on the links can command the vehicle")

    def signing_required() -> bool:  # read at every refusal: GCS_SIGNING takes effect at once
        return bool(args.require_signing) or ap.cfg.gcs.signing == "required"
    tlog = TlogWriter(args.tlog) if args.tlog else None
    store = args.mission_store if args.mission_store is not None else (
        None if args.no_state else default_state_dir() / "mission.json")
    missions = MissionServer(store, g.origin_lat_deg, g.origin_lon_deg, cfg.failsafe.max_depth_m,
                             g.mission_max_range_m, capacity=g.mission_capacity, system_id=g.system_id,
                             component_id=1)
    # the fence: the stored one (an earlier upload) or, before any, the chart file
    fence_store = args.fence_store if args.fence_store is not None else (
        None if store is None else Path(store).with_name("fence.json"))
    fence = MissionServer(fence_store, g.origin_lat_deg, g.origin_lon_deg, cfg.failsafe.max_depth_m,
                          g.mission_max_range_m, capacity=g.mission_capacity, system_id=g.system_id, component_id=1,
                          mission_type=FENCE, validate=validate_fence_item, validate_all=validate_fence,
                          default_items=tuple(items_from_chart(ap.mission.obstacles, missions.limits)))
    links = [GcsLink(u, system_id=g.system_id, tlog=tlog, signing_key=key, may_be_unsigned=GcsServer.may_be_unsigned,
                     signing_required=signing_required) for u in urls]
    server = GcsServer(ap, links, ap.params, system_id=g.system_id, origin=Origin(g.origin_lat_deg, g.origin_lon_deg),
                       stream_hz=g.stream_hz,
                       apply_param=lambda source: apply_params(ap, ap.params, source), missions=missions,
                       fence=fence, log_dir=log_dir(args),
                       fin_max_rad=ap.vehicle.fin_max_rad, rpm_max=ap.vehicle.prop_max_rpm, rate_hz=rate_hz, log=log)
    server.tlog = tlog
    missions.broadcast = fence.broadcast = server.broadcast
    for m in ap.params.load_messages:
        server.text(4, m)
    return server


def main(argv: list[str] | None = None) -> int:
    ap_ = argparse.ArgumentParser(prog="auv-autopilot", description="AUV autopilot daemon")
    ap_.add_argument("--config", type=Path, default=DEFAULT_AUTOPILOT)
    ap_.add_argument("--sim-url", default=None, help="MAVLink link to the simulator / sensors (default from config)")
    ap_.add_argument("--can-profile", default=None)
    ap_.add_argument("--can-port", type=int, default=None)
    ap_.add_argument("--law", choices=LAWS, default=None, help="control law (default from configs/control.toml)")
    ap_.add_argument("--arm", action="store_true", help="arm at start (a ground station can arm instead)")
    ap_.add_argument("--mode", choices=[m.name for m in MODES], default=None)
    mode = ap_.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", default=None)
    mode.add_argument("--realtime", action="store_true")
    ap_.add_argument("--rate", type=float, default=None, help="loop rate in Hz (10-200)")
    ap_.add_argument("--gcs", action="append", default=None, metavar="URL",
                     help="ground-station link (repeatable): udpout:HOST:PORT, udpin:HOST:PORT or tcpin:HOST:PORT; "
                          "replaces [gcs] urls of the config; 'none' for no link")
    ap_.add_argument("--tlog", type=Path, default=None, help="write the ground-station links (both ways) here")
    ap_.add_argument("--params", type=Path, default=None, help="parameter store (default: STATE_DIR/params.json)")
    ap_.add_argument("--mission-store", type=Path, default=None, help="mission store (default: STATE_DIR/mission.json)")
    ap_.add_argument("--log-dir", type=Path, default=None,
                     help="log folder: flight logs, parameter metadata; MAVLink FTP and log download serve it "
                          "(default: logs/ beside the parameter store)")
    ap_.add_argument("--fence-store", type=Path, default=None,
                     help="geofence store (default: fence.json beside the mission store)")
    ap_.add_argument("--session-store", type=Path, default=None,
                     help="session record: armed, mode, clean stop (default: session.json beside the parameter "
                          "store)")
    ap_.add_argument("--no-state", action="store_true", help="keep no parameter, mission or session store")
    ap_.add_argument("--signing-key-file", type=Path, default=None,
                     help="MAVLink 2 signing key (64 hex digits, mode 600); state-changing messages must then be "
                          "signed ([gcs] signing / GCS_SIGNING = required)")
    ap_.add_argument("--require-signing", action="store_true",
                     help="refuse to start without a signing key, and refuse unsigned state-changing messages "
                          "whatever [gcs] signing / GCS_SIGNING say")
    ap_.add_argument("--flight-log", type=Path, default=None, help="write the flight log (.npz) here at exit")
    ap_.add_argument("--out", type=Path, default=None, help="write autopilot.json (modes, events) here")
    ap_.add_argument("--idle-timeout", type=float, default=10.0,
                     help="lockstep: stop when the simulator has been silent this long (wall seconds)")
    ap_.add_argument("--quiet", action="store_true")
    args = ap_.parse_args(argv)
    log = (lambda s: None) if args.quiet else (lambda s: print(s, flush=True))
    try:
        cfg, ap, profile = build(args)
        rate = args.rate if args.rate is not None else cfg.rate_hz
        if not 10.0 <= rate <= 200.0:
            raise ValueError("--rate must be within 10-200 Hz")
        gcs = make_gcs(args, cfg, ap, rate, log)
        session, start_events = session_store(args, ap)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"auv-autopilot: {exc}", file=sys.stderr)
        return 2
    lockstep = cfg.lockstep if not args.realtime else False
    import time

    from autopilot.daemon import run
    from drivers.can_bus import open_bus
    from drivers.stop_signals import StopSignals

    logs = log_dir(args)
    if logs is not None:
        try:
            write_param_metadata(logs, ap.params)
        except OSError as exc:
            log(f"auv-autopilot: log folder {logs}: {exc}; no logs or metadata")
            logs = None
    flight_log = None
    if args.flight_log is not None or logs is not None:
        from autopilot.flight_log import FlightLog

        flight_log = FlightLog()
    start_unix_s = time.time()
    bus = open_bus(profile)
    with StopSignals() as stop:  # a stop signal from here on only asks: the logs below are saved
        try:
            run(ap, sim_url=args.sim_url or cfg.sim_url, can_bus=bus, lockstep=lockstep, rate_hz=rate,
                out_dir=args.out, idle_timeout_s=args.idle_timeout, log=log, gcs=gcs, flight_log=flight_log,
                session=session, start_events=start_events, stop=stop)
            session.record(ap.armed, ap.mode.value, clean=True)  # an exception or a SIGKILL never gets here
        finally:
            _close(bus, gcs, flight_log, args, logs, ap, start_unix_s)
    return 0


def _close(bus: Any, gcs: Any, flight_log: Any, args: argparse.Namespace, logs: Path | None, ap: Any,
           start_unix_s: float) -> None:
    """On the way out, also after an exception: the bus, the telemetry log, the flight logs."""
    bus.shutdown()
    if gcs is not None and getattr(gcs, "tlog", None) is not None:
        gcs.tlog.close()
    if flight_log is not None:
        save_flight_logs(flight_log, args, logs, ap, start_unix_s)


if __name__ == "__main__":
    sys.exit(main())
