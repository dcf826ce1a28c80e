"""The auv-autopilot process: links, the fixed-rate loop (lockstep: one tick per HIL_SENSOR on the
simulator's time stamps; real time: a monotonic deadline scheduler, with the homing plans in a worker process),
CAN output, clean exit.

Lockstep costs (benchmarks/lockstep.py): the sensors are decoded from the datagram into the collector's fields
(drivers.mavlink_link.drain_fields, no pymavlink objects); FIN_CMD goes out through the bus's data-frame sender;
FIN_STATUS frames are read while the loop waits for the next sensors and applied at the tick; and the wait
polls for LOCKSTEP_SPIN_S before it sleeps, since the sensors follow the command within the simulator's step."""
from __future__ import annotations

import collections
import contextlib
import json
import multiprocessing
import os
import select
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.core import Autopilot, Command
from autopilot.inputs import FIELDS, InputCollector
from configs.kernels import kernel_report
from drivers.fin_codec import FIN_CMD_ID, FIN_STATUS_ID, FinCodec, FinCommand, FrameError, next_counter
from drivers.mavlink_link import FieldReader, drain_fields, open_link
from drivers.stop_signals import StopSignals

LOCKSTEP_SPIN_S = 0.0003  # lockstep: poll this long for the next sensors before sleeping (see wait_input)
SLOW_TICK_NS = 10_000_000  # a tick (with its ground-station service) longer than 10 ms is recorded, stage by stage
SENSOR_SILENT_S = 0.5  # real time: wall seconds without sensor data that the daemon reports (the sim stalled)
_yield = getattr(os, "sched_yield", lambda: None)


def _warm_planner() -> None:
    """Run once in the planner process at start: the imports a plan needs."""
    import guidance.homing  # noqa: F401

MAV_TYPE_SUBMARINE = 12
MAV_AUTOPILOT_GENERIC = 0


@dataclass
class LoopStats:
    ticks: int = 0
    overruns: int = 0
    late_s_max: float = 0.0
    events: list[tuple[float, str]] = field(default_factory=list)
    modes: list[tuple[float, str]] = field(default_factory=list)
    bad_frames: int = 0
    tick_errors: int = 0  # ticks that raised (Autopilot.tick_failed answered them)
    failing: bool = False  # the last tick raised
    late_ms: list[float] = field(default_factory=list)  # real time: how late each tick started
    overrun_at: list[tuple[float, float]] = field(default_factory=list)  # (unix time s, late ms), the first 50
    slow_ticks: list[dict] = field(default_factory=list)  # ticks longer than SLOW_TICK_NS: where the time went
    stage_us: dict[str, list[float]] = field(default_factory=lambda: {k: [] for k in ("nav", "guidance", "control",
                                                                                       "io", "tick")})


def run(ap: Autopilot, *, sim_url: str, can_bus: Any, lockstep: bool, rate_hz: float, idle_timeout_s: float = 10.0,
        out_dir: Path | None = None, log: Callable[[str], None] = print, max_ticks: int | None = None,
        gcs: Any = None, flight_log: Any = None, session: Any = None, start_events: Sequence[str] = (),
        stop: StopSignals | None = None) -> LoopStats:
    """gcs: an autopilot.gcs.server.GcsServer (served before and after every tick, and while waiting for the
    simulator); flight_log: an autopilot.flight_log.FlightLog recording every tick; session: an
    autopilot.session.SessionStore told the armed state and mode after every tick (it writes on a change) and
    of a clean stop at the end; stop: the stop signals, when the caller holds them (else run does, until its
    summary is written)."""
    loop = _Loop(ap, sim_url, can_bus, log, gcs, flight_log, session)
    stats = loop.stats
    for e in start_events:  # what the start decided (a recovery after a crash)
        loop.event(0.0, e)
        if gcs is not None:
            gcs.text(2, e)  # MAV_SEVERITY_CRITICAL
    with contextlib.ExitStack() as held:
        if stop is None:  # the caller (the process main) holds them until its own outputs are written
            stop = held.enter_context(StopSignals())
        _run_loop(loop, ap, stop, lockstep, rate_hz, idle_timeout_s, max_ticks)
        if out_dir is not None:
            _write_summary(out_dir, ap, stats, gcs)
    return stats


def _run_loop(loop: _Loop, ap: Autopilot, stop: StopSignals, lockstep: bool, rate_hz: float,
              idle_timeout_s: float, max_ticks: int | None) -> None:
    stats = loop.stats

    def go_on() -> bool:
        return not stop.requested and (max_ticks is None or stats.ticks < max_ticks)

    planner = None if lockstep else _start_planner(ap)
    try:
        if lockstep:
            loop.run_lockstep(go_on, idle_timeout_s)
        else:
            loop.run_realtime(go_on, 1.0 / rate_hz)
    finally:
        if planner is not None:
            ap.set_planner(None)
            planner.shutdown(wait=False, cancel_futures=True)
        loop.close()


def _start_planner(ap: Autopilot) -> ProcessPoolExecutor:
    """Real time: homing plans (30-60 ms of CPU) in a worker process, not in the tick and not in a thread of
    this one: numpy and scipy hold the interpreter lock for whole calls, and a planner thread made the loop late
    by up to 155 ms (1-8 overruns per plan in tests/test_gcs_mavproxy.py)."""
    planner = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
    planner.submit(_warm_planner)  # the worker starts and imports now, while nothing is waiting for it
    ap.set_planner(planner)
    return planner


class _Loop:
    """The daemon's links and the loop's state: the sim link (sensors in), the CAN bus (fin commands out, fin
    status in), the ground station, and what one tick records."""

    def __init__(self, ap: Autopilot, sim_url: str, can_bus: Any, log: Callable[[str], None], gcs: Any,
                 flight_log: Any, session: Any) -> None:
        self.ap, self.can_bus, self.log, self.gcs = ap, can_bus, log, gcs
        self.flight_log, self.session = flight_log, session
        self.link = open_link(sim_url, source_system=1, source_component=1)
        self.reader = FieldReader(self.link, FIELDS)  # the sensor messages decoded straight into the fields
        self.codec = FinCodec()
        self.inputs = InputCollector()
        # FIN_CMD: the bus's own data-frame sender when it has one (the loopback bus: the same datagram as
        # can_bus.send(codec.encode_command(...)), without the dataclass, the can.Message and msgpack)
        make_sender = getattr(can_bus, "data_frame_sender", None)
        self.send_cmd_data = make_sender(FIN_CMD_ID, 8) if make_sender is not None else None
        # FIN_STATUS frames are read (and decoded) as they arrive while the loop waits for the sensors, off the
        # tick's critical path; they are applied at the next tick, in order, with its time, as if read there
        self.fin_pending: collections.deque[Any] = collections.deque(maxlen=1024)
        try:
            self.can_fd = can_bus.fileno()
        except (NotImplementedError, AttributeError, OSError):  # e.g. python-can's virtual bus
            self.can_fd = None
        self.wait_fds = [self.link.port] if self.can_fd is None else [self.link.port, self.can_fd]
        self.stats = LoopStats()
        self.counter = 0  # FIN_CMD's rolling counter: the next command carries next_counter(counter)
        self.commanded = False  # until the first command the counter follows the fin node's echo (a restart)
        self.next_hb = 0.0
        self.last_mode: Any = None
        self.started = False
        self.last_input = time.monotonic()

    def event(self, t: float, e: str) -> None:
        self.stats.events.append((t, e))
        self.log(f"[{t:8.2f}] {e}")

    def heartbeat(self) -> None:
        now = time.monotonic()
        if now >= self.next_hb:
            self.link.mav.heartbeat_send(MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_GENERIC, 128 if self.ap.armed else 0,
                                         0, 0)
            self.next_hb = now + 1.0

    def send_command(self, cmd: Command) -> None:
        self.commanded = True
        self.counter = counter = next_counter(self.counter)
        if self.send_cmd_data is not None:
            self.send_cmd_data(self.codec.command_data(cmd[0], cmd[1], cmd[2], cmd[3], cmd[4], counter))
        else:
            self.can_bus.send(self.codec.encode_command(FinCommand(cmd[0], cmd[1], cmd[2], cmd[3], cmd[4], counter)))

    def serve_gcs(self, t: float | None) -> None:
        gcs = self.gcs
        gcs.poll(t)
        t_log = t if t is not None else (self.ap.last_t if self.ap.last_t is not None else 0.0)
        for e in gcs.events:
            self.event(t_log, e)
        gcs.events.clear()

    def wait_input(self, timeout_s: float, spin_s: float) -> None:
        """Until the sim link has data or timeout_s passes; FIN_STATUS frames are read as they come. The first
        spin_s are spent polling (yielding the CPU between polls) instead of sleeping: in lockstep the sensors
        follow the command by the simulator's step, a few tens of microseconds, less than a wake-up costs."""
        spin_until = time.monotonic() + spin_s if spin_s > 0 else 0.0
        can_fd, port = self.can_fd, self.link.port
        while True:
            spinning = spin_until and time.monotonic() < spin_until
            ready = select.select(self.wait_fds, [], [], 0.0 if spinning else timeout_s)[0]
            if can_fd is not None and can_fd in ready:
                self.read_fin_status()
            if port in ready or not spinning and (not ready or can_fd is None):
                return
            if spinning and not ready:
                _yield()

    def read_fin_status(self) -> None:
        """Every frame pending on the bus now: FIN_STATUS decoded into fin_pending, bad ones counted. Before
        the first command the counter takes the status' echo, so that a restarted daemon continues the fin
        node's sequence (the node refuses counters behind its last one)."""
        while (f := self.can_bus.recv(timeout=0)) is not None:
            if f.arbitration_id == FIN_STATUS_ID:
                try:
                    st = self.codec.decode_status(f)
                except FrameError:
                    self.stats.bad_frames += 1
                    continue
                self.fin_pending.append(st)
                if not self.commanded:
                    self.counter = st.counter

    def do_tick(self, t_wall: float | None, io_ns: int) -> None:
        """One tick on the inputs collected since the last: fin status, the ground station's requests, the
        autopilot's tick, the command, telemetry and logs, and the tick's timing by stage."""
        ap, gcs, stats = self.ap, self.gcs, self.stats
        c0 = time.perf_counter_ns()
        snap = self.inputs.take()
        t = snap.t_s if t_wall is None else t_wall
        assert t is not None  # a lockstep tick is the answer to a HIL_SENSOR, which stamps snap.t_s
        self.read_fin_status()
        pending = self.fin_pending
        while pending:
            st = pending.popleft()
            ap.on_fin_status(t, (st.rudder_rad, st.stern_rad, st.bow_port_rad, st.bow_stbd_rad), st.faults)
        if gcs is not None:  # commands, parameter writes and mission changes take effect at this tick
            self.serve_gcs(t)
        c1 = time.perf_counter_ns()
        try:
            out = ap.tick(t, snap)
            stats.failing = False
        except Exception as exc:  # noqa: BLE001 - a defect in the tick must not leave the vehicle without a loop
            stats.tick_errors += 1
            if not stats.failing:
                self.log(f"[{t:8.2f}] tick error:\n{traceback.format_exc()}")
            out = ap.tick_failed(t, exc, first=not stats.failing)
            stats.failing = True
        c2 = time.perf_counter_ns()
        self.send_command(out.command)
        c3 = time.perf_counter_ns()
        if gcs is not None:
            gcs.publish(t, out.events, (c3 - c0) * 1e-9)
        c4 = time.perf_counter_ns()
        if self.flight_log is not None:
            self.flight_log.record(t, ap, out)
        if self.session is not None:
            self.session.record(ap.armed, ap.mode.value)
        c5 = time.perf_counter_ns()
        self._record(io_ns, (c0, c1, c2, c3, c4, c5))
        for e in out.events:
            self.event(t, e)
        if out.mode is not self.last_mode:
            stats.modes.append((t, out.mode.value))
            self.last_mode = out.mode

    def _record(self, io_ns: int, c: tuple[int, int, int, int, int, int]) -> None:
        """A tick's timing: by stage, and where the time went in a tick longer than SLOW_TICK_NS."""
        stats = self.stats
        c0, c1, c2, c3, c4, c5 = c
        if c5 - c0 > SLOW_TICK_NS and len(stats.slow_ticks) < 50:  # where a late loop's time went
            stats.slow_ticks.append({"unix_s": round(time.time(), 3), "gcs_in_ms": round((c1 - c0) / 1e6, 1),
                                     "tick_ms": round((c2 - c1) / 1e6, 1), "gcs_out_ms": round((c4 - c3) / 1e6, 1),
                                     "logs_ms": round((c5 - c4) / 1e6, 1)})
        stats.ticks += 1
        su = stats.stage_us
        nav_ns, gd_ns, ctl_ns = self.ap.stage_ns
        su["nav"].append(nav_ns / 1e3)
        su["guidance"].append(gd_ns / 1e3)
        su["control"].append(ctl_ns / 1e3)
        su["io"].append((io_ns + (c1 - c0) + (c3 - c2)) / 1e3)
        su["tick"].append((io_ns + c3 - c0) / 1e3)

    def run_lockstep(self, go: Callable[[], bool], idle_timeout_s: float) -> None:
        """Lockstep: one tick per HIL_SENSOR, as soon as its datagram is in; the ground station is served while
        the simulator is not stepping; stops after idle_timeout_s of silence once started."""
        link, reader, inputs, gcs = self.link, self.reader, self.inputs, self.gcs
        feed = inputs.feed_fields
        while go():
            self.heartbeat()
            r0 = time.perf_counter_ns()
            msgs = drain_fields(link, reader, max_datagrams=1)  # the step's datagram: tick on it at once
            io_ns = time.perf_counter_ns() - r0
            if not msgs:
                if gcs is not None and time.monotonic() - self.last_input > 0.05:
                    self.serve_gcs(None)  # the simulator is not stepping: serve the ground station meanwhile
                    gcs.publish(None, [])
                if self.started and time.monotonic() - self.last_input > idle_timeout_s:
                    self.log("simulator silent: stopping")
                    break
                self.wait_input(0.002 if self.started else 0.1, LOCKSTEP_SPIN_S if self.started else 0.0)
                continue
            self.last_input = time.monotonic()
            self.started = True
            for name, m in msgs:
                f0 = time.perf_counter_ns()
                if name is not None:
                    feed(name, m)
                else:
                    inputs.feed(m)
                io_ns += time.perf_counter_ns() - f0
                if inputs.tick_ready:
                    self.do_tick(None, io_ns)
                    io_ns = 0

    def run_realtime(self, go: Callable[[], bool], period: float) -> None:
        """Real time: a tick every period on the monotonic clock (the deadline k periods after the start),
        stamped on the sensors' clock; overruns and lateness counted, a sensor silence reported."""
        t0_wall = time.monotonic()
        k = 0
        silent = False  # no sensor data for SENSOR_SILENT_S (reported once, and again when it comes back)
        while go():
            self.heartbeat()
            deadline = t0_wall + (k + 1) * period
            self._collect_until(deadline)
            late = time.monotonic() - deadline
            self._lateness(late, period)
            self.inputs.tick_ready = False
            # tick on the wall clock, stamped on the sensors' clock (the ranges and reports carry the sensors'
            # time stamps, so navigation must run on the same clock)
            t_tick = self.inputs.last_sensor_t if self.inputs.last_sensor_t is not None else k * period
            silent_s = time.monotonic() - self.last_input
            if self.started and (silent_s > SENSOR_SILENT_S) != silent:  # the simulator (the sensors) stalled
                silent = not silent
                e = (f"no sensor data for {silent_s:.1f} s: the tick holds its last command" if silent
                     else "sensor data again")
                self.event(t_tick, e)
                if self.gcs is not None:
                    self.gcs.text(4, e)  # MAV_SEVERITY_WARNING
            self.do_tick(t_tick, 0)
            k += 1

    def _collect_until(self, deadline: float) -> None:
        """Real time: feed every sensor message that arrives until the deadline."""
        inputs = self.inputs
        while True:
            for name, m in drain_fields(self.link, self.reader):
                if name is not None:
                    inputs.feed_fields(name, m)
                else:
                    inputs.feed(m)
                self.last_input = time.monotonic()
                self.started = True
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            select.select([self.link.port], [], [], remaining)

    def _lateness(self, late: float, period: float) -> None:
        stats = self.stats
        if late > period:
            stats.overruns += 1
            if len(stats.overrun_at) < 50:  # when and by how much: what else was going on is the cause
                stats.overrun_at.append((round(time.time(), 3), round(late * 1e3, 1)))
        stats.late_s_max = max(stats.late_s_max, late)
        stats.late_ms.append(late * 1e3)

    def close(self) -> None:
        """Fins neutral and the propeller stopped before anything else, then the links."""
        try:
            self.send_command((0.0, 0.0, 0.0, 0.0, 0.0))
        except Exception as exc:  # noqa: BLE001 - the bus may already be gone
            self.log(f"could not send the neutral command: {exc}")
        self.link.close()
        if self.gcs is not None:
            self.gcs.close()


def _write_summary(out_dir: Path, ap: Autopilot, stats: LoopStats, gcs: Any) -> None:
    """autopilot.json: the loop's counts and timing, modes and events, the final state, the kernels that ran."""
    out_dir.mkdir(parents=True, exist_ok=True)
    timing = {f"{k}_us": {"median": float(np.median(v)), "p99": float(np.percentile(v, 99))}
              for k, v in stats.stage_us.items() if v}
    laws = (("heading", ap.steering.heading), ("depth", ap.steering.depth))
    summary = {"ticks": stats.ticks, "overruns": stats.overruns, "overrun_at": stats.overrun_at,
               "slow_ticks": stats.slow_ticks,
               "late_max_ms": stats.late_s_max * 1e3,
               "jitter_p99_ms": float(np.percentile(stats.late_ms, 99)) if stats.late_ms else None,
               "timing": timing, "modes": stats.modes,
               "events": stats.events, "bad_fin_frames": stats.bad_frames, "tick_errors": stats.tick_errors,
               "armed": ap.armed,
               "final_mode": ap.mode.value, "failsafes": ap.failsafes.active,
               "parameters": dict(ap.params.overrides) if ap.params is not None else {},
               "nav": {"initialised": ap.ekf.initialised},
               "kernels": {"loaded": kernel_report(), "steering": ap.steering.kernel,
                           "care": getattr(getattr(ap.steering.heading, "solver", None), "kernel", None)},
               "control": {"law": ap.steering.law_name, **{f"{name}_held_solves": law.held_solves
                                                           for name, law in laws if hasattr(law, "held_solves")}}}
    if gcs is not None:
        summary["gcs"] = gcs.stats()
    tmp = out_dir / "autopilot.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2, default=str))
    tmp.replace(out_dir / "autopilot.json")
