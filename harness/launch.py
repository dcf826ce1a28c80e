"""auv-launch: one docking mission, end to end. Starts `auv-sitl` and `auv-autopilot` as processes on free
loopback ports (lockstep by default), arms the vehicle and starts AUTO over its own ground-station link, shows
the progress (sim time, mode, distance to the dock), stops every child by its pid at the end (docked, failed,
time limit, a child gone or Ctrl-C) and writes the run folder:

  sitl_result.json, truth.npz        the simulator's judge and truth (auv-sitl --out)
  autopilot.json, flight.npz         the autopilot's summary and flight log (--out, --flight-log)
  gcs.tlog, params.json, mission.json  the ground-station traffic and this run's own parameter / mission stores
  can.log                            every CAN frame, candump format (python-can), from a listening bus
  sitl.log, autopilot.log            the children's output
  report.json, *.png                 harness.report and harness.plots

Exit status: 0 exactly when the vehicle docked; 1 not docked; 2 bad arguments or configuration; 3 a child
failed to start or died; 130 interrupted. `auv-launch --sweep N --seed S [--jobs J]` runs harness.sweep. The command
line is harness.launch_cli.

The autopilot gets its own ground-station link to the launcher (--gcs), the tlog, parameter and mission stores
and the flight log in the run folder. AUV_LAUNCH_AUTOPILOT replaces the autopilot command (default
`python -m autopilot`).
"""
from __future__ import annotations

import json
import math
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from configs.modes import MODE_NAMES_BY_NUMBER
from configs.scenario import DEFAULT_SCENARIO, Scenario, load_scenario
from configs.schema import ConfigError
from harness.pair import ROOT, autopilot_command, sitl_command

GCS_SYSTEM_ID, GCS_COMPONENT_ID = 255, 190  # a ground station's usual ids
MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE = 400, 176
RUN_FILES = ("scenario.json", "sitl_result.json", "truth.npz", "autopilot.json", "flight.npz", "gcs.tlog", "can.log",
             "report.json", "launch.json", "sitl.log", "autopilot.log", "mavproxy.log", "mavproxy.tlog",
             "mavproxy.tlog.raw", "mav.parm")
EXIT_DOCKED, EXIT_NOT_DOCKED, EXIT_USAGE, EXIT_CHILD, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


@dataclass
class LaunchOptions:
    scenario: Path = DEFAULT_SCENARIO
    out: Path = Path("out/run")
    vary: tuple[int, int] | None = None  # (sweep seed, index): harness.variations.vary_scenario
    sweep_ranges: Path | None = None  # the ranges of the variation (default configs/scenarios/sweep.toml)
    seed: int | None = None  # override the scenario's seed
    time_limit_s: float | None = None
    realtime: bool = False
    speedup: float = 1.0
    gcs_out: list[str] = field(default_factory=list)
    mavproxy: bool = False
    can_profile: str | None = None
    can_log: bool = True
    plots: bool = True
    law: str | None = None
    progress: str = "auto"  # auto (bar on a terminal, lines otherwise), bar, lines, none
    wall_timeout_s: float | None = None  # default: from the time limit


# ------------------------------------------------------------------------------------------------ helpers

def mavproxy_executable() -> str:
    """mavproxy.py next to this interpreter (a venv's bin) or on PATH."""
    here = Path(sys.executable).parent / "mavproxy.py"
    found = str(here) if here.is_file() else shutil.which("mavproxy.py")
    if found is None:
        raise ConfigError(Path("mavproxy.py"), "--mavproxy", "MAVProxy is not installed (pip install MAVProxy)")
    return found


def effective_scenario(opts: LaunchOptions) -> Scenario:
    """The scenario the simulator will run (written to RUN/scenario.json for it): the file, the variation, the
    seed and time-limit overrides."""
    sc = load_scenario(opts.scenario)
    if opts.vary is not None:
        from configs.sweep import DEFAULT_SWEEP, load_sweep
        from harness.variations import vary_scenario

        sc = vary_scenario(sc, opts.vary[0], opts.vary[1], load_sweep(opts.sweep_ranges or DEFAULT_SWEEP))
    run = sc.run
    if opts.seed is not None:
        run = replace(run, seed=opts.seed)
    if opts.time_limit_s is not None:
        run = replace(run, time_limit_s=opts.time_limit_s)
    return replace(sc, run=run, judge=replace(sc.judge, time_limit_s=run.time_limit_s))


def fence_for(scenario: Scenario) -> list:
    """The scenario's obstacles as fence rows (configs.geofence, LOCAL_NED: exact), which the launcher uploads
    before every run: the vehicle's chart is then the scenario's, whatever an earlier run left in the run
    folder's fence store (the one source of truth for the obstacles stays the scenario; the autopilot's chart
    file is only its fence before any upload)."""
    from configs.geofence import chart_rows

    return chart_rows(scenario.obstacles)


class Child:
    """A started process: output to a log file through a reader thread (each line also to on_line)."""

    def __init__(self, name: str, cmd: list[str], log_path: Path, on_line: Callable[[str], None] | None = None,
                 new_session: bool = True, foreground: bool = False, cwd: Path = ROOT) -> None:
        self.name, self.cmd = name, cmd
        self.log = open(log_path, "w", buffering=1)
        self.log.write("$ " + shlex.join(cmd) + "\n")
        self.tail: list[str] = []
        if foreground:  # MAVProxy: on the launcher's terminal
            self.proc: subprocess.Popen[Any] = subprocess.Popen(cmd, cwd=cwd)
            self.thread = None
            return
        self.proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     stdin=subprocess.DEVNULL, start_new_session=new_session, bufsize=1)
        self.thread = threading.Thread(target=self._read, args=(on_line,), daemon=True, name=f"read-{name}")
        self.thread.start()

    def _read(self, on_line: Callable[[str], None] | None) -> None:
        assert self.proc.stdout is not None  # the reader thread runs only for stdout=PIPE
        for line in self.proc.stdout:
            self.log.write(line)
            self.tail = (self.tail + [line.rstrip()])[-20:]
            if on_line is not None:
                try:
                    on_line(line)
                except Exception:  # noqa: BLE001 - a progress parser must not kill the reader
                    pass

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig: int = signal.SIGTERM, grace_s: float = 10.0) -> int:
        """End it by its pid: sig, then SIGKILL after grace_s. Returns the exit status."""
        if self.proc.poll() is None:
            try:
                os.kill(self.proc.pid, sig)
                self.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        rc = self.proc.wait()
        if self.thread is not None:
            self.thread.join(timeout=5.0)
        self.log.close()
        return rc


class CanRecorder:
    """A listening bus on the run's CAN profile: every frame to a candump-format log (python-can's
    CanutilsLogWriter through can.Notifier, in its own thread, off the lockstep path); frames counted by id."""

    def __init__(self, profile: dict, path: Path) -> None:
        import can

        from drivers.can_bus import open_bus

        self.bus = open_bus(profile)
        self.writer = can.CanutilsLogWriter(path, channel="can0")
        self.counts: dict[int, int] = {}
        counts = self.counts

        class _Count(can.Listener):
            def on_message_received(self, msg: can.Message) -> None:
                counts[msg.arbitration_id] = counts.get(msg.arbitration_id, 0) + 1

        self.notifier = can.Notifier(self.bus, [self.writer, _Count()], timeout=0.2)

    def stop(self) -> dict[str, int]:
        self.notifier.stop()
        self.writer.stop()
        self.bus.shutdown()
        return {f"0x{k:03X}": v for k, v in sorted(self.counts.items())}


@dataclass
class Progress:
    t_s: float = 0.0
    mode: str = "-"
    dock_m: float = math.nan
    dock0_m: float = math.nan
    source: str = "children"  # "gcs" once the autopilot's telemetry arrives
    armed: bool = False
    acks: dict[int, int] = field(default_factory=dict)
    target: int | None = None  # the autopilot's system id (from its HEARTBEAT)
    sent_s: float = -math.inf  # when the arm / AUTO commands last went out

    def line(self, width: int = 24) -> str:
        frac = 0.0
        if math.isfinite(self.dock_m) and math.isfinite(self.dock0_m) and self.dock0_m > 0:
            frac = min(1.0, max(0.0, 1.0 - self.dock_m / self.dock0_m))
        k = int(round(frac * width))
        dock = f"{self.dock_m:7.1f} m" if math.isfinite(self.dock_m) else "      - m"
        return f"[{'#' * k}{'.' * (width - k)}] t {self.t_s:7.1f} s  {self.mode:<8s} dock {dock}"


_SITL_LINE = re.compile(r"^t\s+([-\d.]+) s\s+pos \(\s*([-\d.]+),\s*([-\d.]+),")
_AP_MODE = re.compile(r"^\[\s*([-\d.]+)\]\s+mode (\w+)")


# ------------------------------------------------------------------------------------------------ one run

class Interrupted(Exception):
    pass


def run_once(opts: LaunchOptions, stop_flag: threading.Event | None = None,
             echo: Callable[[str], None] = lambda s: print(s, flush=True)) -> tuple[int, dict]:
    """One launched mission; returns (exit status, report). stop_flag set from outside ends it early."""
    from configs.can import load_can_profile
    from configs.scenario_json import write_scenario_json
    from drivers.can_loopback import free_port as free_can_port
    from drivers.mavlink_link import bound_port, drain, free_udp_port, open_link

    stop_flag = stop_flag or threading.Event()
    out = _fresh_run_folder(opts.out)
    scenario = effective_scenario(opts)
    # the simulator flies exactly this scenario (variation, seed and time limit applied here: the variations
    # are the harness's, which the simulator does not import)
    scenario_file = write_scenario_json(scenario, out / "scenario.json")
    fence_items = fence_for(scenario)
    mavproxy = mavproxy_executable() if opts.mavproxy else None  # a missing MAVProxy stops it before anything runs
    sim_port, can_port = free_udp_port(), free_can_port()
    profile = load_can_profile(opts.can_profile, port=can_port)
    realtime = opts.realtime or opts.speedup != 1.0
    wall_timeout = _wall_timeout(opts, scenario.run.time_limit_s, realtime)
    prog, on_sitl, on_ap = _progress_from_logs(scenario)
    launch = _launch_record(opts, scenario, sim_port, can_port, profile.get("interface"), realtime)
    children: list[Child] = []
    recorder = None
    gcs = None
    status, reason = EXIT_NOT_DOCKED, ""
    wall0, cpu0 = time.monotonic(), time.process_time()
    try:
        if opts.can_log:
            recorder = CanRecorder(profile, out / "can.log")
        # the launcher's own ground-station link: progress, arming and AUTO
        gcs = open_link("udpin:127.0.0.1:0", source_system=GCS_SYSTEM_ID, source_component=GCS_COMPONENT_ID)
        mavproxy_port = free_udp_port() if opts.mavproxy else None
        ap_cmd = _autopilot_cmd(opts, sim_port, can_port, out, realtime, bound_port(gcs), mavproxy_port)
        launch["autopilot_cmd"] = ap_cmd
        children.append(Child("autopilot", ap_cmd, out / "autopilot.log", on_ap))
        # the scenario's chart as the vehicle's fence, before anything runs
        launch["fence_items"] = _upload_fence(gcs, drain, fence_items, prog, children[0], stop_flag)
        if gcs is not None:  # arm and start AUTO before the simulator owns time, so nothing runs unarmed
            _arm_and_auto(gcs, drain, prog, children[0], stop_flag, timeout_s=20.0)
        launch["sitl_cmd"] = sitl_cmd = _sitl_cmd(opts, sim_port, can_port, out, scenario_file, realtime)
        sitl = Child("sitl", sitl_cmd, out / "sitl.log", on_sitl)
        children.append(sitl)
        if mavproxy is not None and mavproxy_port is not None:
            children.append(_mavproxy_child(mavproxy, mavproxy_port, out))
        show = _progress_printer(opts.progress if not opts.mavproxy else "none", echo)
        status, reason = _watch(sitl, children[0], gcs, drain, prog, show, stop_flag, wall0, wall_timeout)
        show(prog, final=True)
    except Interrupted:
        status, reason = EXIT_INTERRUPTED, "interrupted"
    except (OSError, TimeoutError) as exc:
        status, reason = EXIT_CHILD, f"{type(exc).__name__}: {exc}"
    finally:
        launch["exit_codes"] = _stop_all(children)
        if gcs is not None:
            gcs.close()
        launch["can_frames"] = recorder.stop() if recorder is not None else None
    launch["wall_s"] = time.monotonic() - wall0
    launch["launcher_cpu_s"] = time.process_time() - cpu0  # this process: progress, GCS link, CAN recorder
    status, launch["reason"] = _sitl_failure(status, reason, children, launch["exit_codes"], out)
    return _report(out, launch, status, scenario, opts.plots, echo)


def _launch_record(opts: LaunchOptions, scenario: Scenario, sim_port: int, can_port: int, can_interface: Any,
                   realtime: bool) -> dict[str, Any]:
    """The start of report.json's "launch" section: ports, pacing and the run's seed and time limit."""
    return {"sim_port": sim_port, "can_port": can_port, "can_profile": can_interface, "lockstep": not realtime,
            "speedup": opts.speedup, "vary": list(opts.vary) if opts.vary else None, "seed": scenario.run.seed,
            "time_limit_s": scenario.run.time_limit_s}


def _wall_timeout(opts: LaunchOptions, limit_s: float, realtime: bool) -> float:
    """How long the launcher waits for the simulator's end: --wall-timeout, else the time limit in wall time
    (lockstep runs faster than real time) with room for the start."""
    if opts.wall_timeout_s:
        return opts.wall_timeout_s
    return limit_s / opts.speedup * 1.5 + 120.0 if realtime else limit_s + 120.0


def _stop_all(children: list[Child]) -> dict[str, int | None]:
    """Every child by its pid: the simulator first (it writes its truth and result on SIGTERM), then the
    autopilot (its summary, flight log and the neutral fin command), MAVProxy last; their exit codes."""
    return {c.name: c.stop(signal.SIGTERM, grace_s=15.0)
            for c in sorted(children, key=lambda c: {"sitl": 0, "autopilot": 1}.get(c.name, 2))}


def _sitl_failure(status: int, reason: str, children: list[Child], codes: dict[str, int | None],
                  out: Path) -> tuple[int, str]:
    """A simulator that failed without a result makes the run a child failure, with its last lines."""
    sitl_rc = codes.get("sitl")
    if status == EXIT_NOT_DOCKED and sitl_rc not in (0, None) and not (out / "sitl_result.json").is_file():
        tail = next((c.tail for c in children if c.name == "sitl"), [])
        return EXIT_CHILD, reason or f"auv-sitl exited with status {sitl_rc}: " + " | ".join(tail[-3:])
    return status, reason


def _progress_from_logs(scenario: Scenario) -> tuple[Progress, Callable[[str], None], Callable[[str], None]]:
    """The progress bar's state and the two log-line readers that feed it (the simulator's position lines and
    the autopilot's mode changes) until the ground-station link takes over."""
    dock_ne = scenario.dock.mean_position_ned[:2]
    start_ne = scenario.vehicle.position_ned[:2]
    prog = Progress(dock0_m=math.hypot(*(dock_ne - start_ne)))
    prog.dock_m = prog.dock0_m

    def on_sitl(line: str) -> None:
        m = _SITL_LINE.match(line)
        if m and prog.source != "gcs":
            prog.t_s = float(m.group(1))
            prog.dock_m = math.hypot(float(m.group(2)) - dock_ne[0], float(m.group(3)) - dock_ne[1])

    def on_ap(line: str) -> None:
        m = _AP_MODE.match(line)
        if m and prog.source != "gcs":
            prog.mode = m.group(2)

    return prog, on_sitl, on_ap


def _mavproxy_child(mavproxy: str, port: int, out: Path) -> Child:
    """MAVProxy in the foreground on its own link, with the vehicle's mode names and its logs in the run folder."""
    mp = [mavproxy, f"--master=udpin:127.0.0.1:{port}", "--cmd=set param_ftp 0",
          "--load-module=harness.mavproxy_auv",  # the vehicle's mode names (AVAILABLE_MODES)
          f"--state-basedir={out}", f"--logfile={out / 'mavproxy.tlog'}"]
    return Child("mavproxy", mp, out / "mavproxy.log", foreground=True, cwd=out)


def _fresh_run_folder(out_arg: Path | str) -> Path:
    """The run folder, absolute (the children run in the repository's root, cwd=ROOT, the user's --out is
    relative to theirs), emptied of every file of an earlier run (none may be reported as this one's)."""
    out = Path(out_arg).resolve()
    out.mkdir(parents=True, exist_ok=True)
    for name in RUN_FILES:
        (out / name).unlink(missing_ok=True)
    for png in out.glob("*.png"):
        png.unlink()
    return out


def _autopilot_cmd(opts: LaunchOptions, sim_port: int, can_port: int, out: Path, realtime: bool, gcs_port: int,
                   mavproxy_port: int | None) -> list[str]:
    """The autopilot's command line: its links (the launcher's ground-station port, the user's, MAVProxy's) and
    its files in the run folder."""
    ap_cmd = autopilot_command(sim_port, can_port, out, "--idle-timeout", "5")
    if opts.can_profile:
        ap_cmd += ["--can-profile", opts.can_profile]
    if opts.law:
        ap_cmd += ["--law", opts.law]
    if realtime:
        ap_cmd += ["--realtime"]
    for flag, name in (("--tlog", "gcs.tlog"), ("--params", "params.json"), ("--mission-store", "mission.json"),
                       ("--flight-log", "flight.npz"), ("--log-dir", "logs")):
        ap_cmd += [flag, str(out / name)]
    ap_cmd += ["--gcs", f"udpout:127.0.0.1:{gcs_port}"]
    for url in opts.gcs_out:
        ap_cmd += ["--gcs", url]
    if mavproxy_port is not None:
        ap_cmd += ["--gcs", f"udpout:127.0.0.1:{mavproxy_port}"]
    return ap_cmd


def _sitl_cmd(opts: LaunchOptions, sim_port: int, can_port: int, out: Path, scenario_file: Path,
              realtime: bool) -> list[str]:
    """The simulator's command line: the effective scenario of the run folder, lockstep or real time."""
    cmd = sitl_command(sim_port, can_port, out, "--scenario", str(scenario_file), "--connect-timeout", "60")
    if opts.can_profile:
        cmd += ["--can-profile", opts.can_profile]
    if realtime:
        cmd += ["--realtime", "--speedup", str(opts.speedup)]
    return cmd


def _watch(sitl: Child, ap: Child, gcs: Any, drain: Callable[..., Any], prog: Progress,
           show: Callable[..., None], stop_flag: threading.Event, wall0: float,
           wall_timeout: float) -> tuple[int, str]:
    """Follow the run until the simulator ends it (exit status and reason left to the report), the autopilot
    dies, the wall-clock deadline passes or stop_flag is set (Interrupted)."""
    while True:
        if stop_flag.is_set():
            raise Interrupted()
        if gcs is not None:
            _follow(gcs, drain, prog)
        if not sitl.alive():
            return EXIT_NOT_DOCKED, ""
        if not ap.alive():
            return EXIT_CHILD, f"the autopilot exited with status {ap.proc.returncode} during the run"
        if time.monotonic() - wall0 > wall_timeout:
            return EXIT_NOT_DOCKED, f"wall-clock timeout after {wall_timeout:.0f} s"
        show(prog)
        time.sleep(0.05)


def _report(out: Path, launch: dict[str, Any], status: int, scenario: Scenario, plots: bool,
            echo: Callable[[str], None]) -> tuple[int, dict[str, Any]]:
    """launch.json, report.json and the plots; the exit status (docked: 0)."""
    from harness.report import write_report

    (out / "launch.json").write_text(json.dumps(launch, indent=2, default=str))
    report = write_report(out, launch)
    if plots and (out / "truth.npz").is_file():
        from harness.plots import write_plots

        try:
            report["plots"] = write_plots(out, scenario)
        except Exception as exc:  # noqa: BLE001 - a plotting problem must not hide the run's result
            report["plots"] = []
            echo(f"auv-launch: plots failed: {type(exc).__name__}: {exc}")
    if report.get("docked") and status == EXIT_NOT_DOCKED:
        status = EXIT_DOCKED
    return status, report


def _upload_fence(gcs, drain, items: list, prog: Progress, ap: Child, stop_flag: threading.Event) -> int:
    """Wait for the autopilot's HEARTBEAT, then upload the fence (harness.fence_upload); its item count."""
    from harness.fence_upload import upload_items

    deadline = time.monotonic() + 20.0
    while prog.target is None:
        if stop_flag.is_set():
            raise Interrupted()
        if not ap.alive() or time.monotonic() > deadline:
            raise OSError("the autopilot did not come up for the fence upload: " + " | ".join(ap.tail[-3:]))
        for m in drain(gcs):
            _take(m, prog)
        time.sleep(0.02)
    return upload_items(gcs, drain, prog.target, items, on_message=lambda m: _take(m, prog))


def _arm_and_auto(gcs, drain, prog: Progress, ap: Child, stop_flag: threading.Event, timeout_s: float) -> None:
    """Wait for the autopilot's HEARTBEAT on the launcher's link, then arm and set AUTO (COMMAND_LONG, repeated
    until acknowledged). If the autopilot does not answer in timeout_s the simulator is started anyway and the
    commands keep going while it runs (see _follow)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if stop_flag.is_set():
            raise Interrupted()
        if not ap.alive():
            raise OSError(f"the autopilot exited with status {ap.proc.returncode} at start: "
                          + " | ".join(ap.tail[-3:]))
        _follow(gcs, drain, prog)
        if _started(prog):
            return
        time.sleep(0.02)


def _started(prog: Progress) -> bool:
    return prog.acks.get(MAV_CMD_COMPONENT_ARM_DISARM) == 0 and prog.acks.get(MAV_CMD_DO_SET_MODE) == 0


def _take(m, prog: Progress) -> None:
    t = m.get_type()
    if t == "HEARTBEAT" and m.get_srcComponent() == 1:
        prog.target = m.get_srcSystem()
        prog.mode = MODE_NAMES_BY_NUMBER.get(int(m.custom_mode), str(m.custom_mode))
        prog.armed = bool(m.base_mode & 128)
        prog.source = "gcs"
    elif t == "ATTITUDE":
        prog.t_s = m.time_boot_ms / 1000.0
    elif t == "NAMED_VALUE_FLOAT" and m.name.rstrip("\x00") == "DOCK_DIST":
        if math.isfinite(m.value):
            prog.dock_m = float(m.value)
            if not math.isfinite(prog.dock0_m) or prog.dock0_m < m.value:
                prog.dock0_m = float(m.value)
    elif t == "COMMAND_ACK":
        prog.acks[int(m.command)] = int(m.result)


def _follow(gcs, drain, prog: Progress) -> None:
    """Read the launcher's GCS link; (re)send arm and AUTO every 0.5 s until both are acknowledged."""
    for m in drain(gcs):
        _take(m, prog)
    now = time.monotonic()
    if prog.target is not None and not _started(prog) and now - prog.sent_s >= 0.5:
        if prog.acks.get(MAV_CMD_COMPONENT_ARM_DISARM) != 0:
            gcs.mav.command_long_send(prog.target, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        if prog.acks.get(MAV_CMD_DO_SET_MODE) != 0:
            gcs.mav.command_long_send(prog.target, 1, MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0)
        prog.sent_s = now


def _progress_printer(kind: str, echo: Callable[[str], None]) -> Callable[..., None]:
    tty = sys.stdout.isatty()
    if kind == "auto":
        kind = "bar" if tty else "lines"
    state = {"last": 0.0}

    def show(p: Progress, final: bool = False) -> None:
        now = time.monotonic()
        if kind == "none":
            return
        if kind == "bar":
            if final or now - state["last"] >= 0.2:
                sys.stdout.write("\r" + p.line() + ("\n" if final else ""))
                sys.stdout.flush()
                state["last"] = now
        elif final or now - state["last"] >= 5.0:
            echo(p.line())
            state["last"] = now

    return show


# ------------------------------------------------------------------------------------------------ CLI
