"""The auv-sitl process: steps the World, sends the sensor messages over MAVLink, is the fin node on CAN,
keeps time in lockstep (or real time with a speedup), and writes the truth log and the result JSON.

Lockstep, as PX4 and ArduPilot SITL do it: the simulator owns time. Each step it sends that step's sensor
messages with HIL_SENSOR last (time_usec = simulated time), waits for the autopilot's FIN_CMD on CAN, and only
then integrates the step. A command that does not come within command_timeout_s (wall clock) is counted as
late, and the step runs with the last valid command (the fin node's own timeout, in simulated time, then
takes over); after silence_stop_s of wall time without a command the run ends ("autopilot silent").
Start-up: the simulator listens on the sim link and starts once the autopilot has sent anything (its
HEARTBEAT), so neither process has to be started first.
"""
from __future__ import annotations

import gc
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from configs.kernels import kernel_report
from configs.scenario import Scenario
from drivers.can_bus import open_bus
from drivers.fin_codec import FIN_STATUS_ID, FinCodec
from drivers.mavlink_link import drain, link_state, open_link, send_many, write
from drivers.stop_signals import StopSignals
from sitl.fin_node import FinNode
from sitl.sim_link import prepare as prepare_packets
from sitl.sim_link import step_messages, usec
from sitl.truth_log import TruthLog
from sitl.world import World

SIM_SYSTEM_ID = 1
SIM_COMPONENT_ID = 220  # the vehicle's simulated sensors (the autopilot is component 1)


@dataclass
class SitlOptions:
    sim_url: str = "udpin:127.0.0.1:14560"
    can_profile: dict = field(default_factory=dict)
    lockstep: bool = True
    speedup: float = 1.0  # real-time mode: simulated seconds per wall second
    command_timeout_s: float = 2.0  # lockstep: wall time to wait for a command before stepping without it
    silence_stop_s: float = 10.0  # lockstep: end the run after this long without a command (0: never)
    connect_timeout_s: float = 60.0  # wall time to wait for the autopilot to appear
    out_dir: Path | None = None
    progress: Callable[[str], None] | None = None
    lbl_off_after_s: float | None = None  # fault injection: the LBL network stops answering after this time
    fin_silent_after_s: float | None = None  # fault injection: the fin node stops sending status frames


class Stop(Exception):
    pass


def run(scenario: Scenario, opts: SitlOptions) -> dict[str, Any]:
    """Run the scenario to the judge's decision (docked, failed or time limit); returns the result dict."""
    world = World(scenario)
    codec = FinCodec()
    node = FinNode(codec, scenario.fin_node.command_timeout_s, scenario.fin_node.heartbeat_period_s)
    log = TruthLog()
    link = open_link(opts.sim_url, source_system=SIM_SYSTEM_ID, source_component=SIM_COMPONENT_ID)
    bus = open_bus(opts.can_profile)
    with StopSignals() as stopping:  # until the outputs are written: a SIGTERM at the end cannot lose them
        steps = _Steps(scenario, world, node, log, link, bus, opts, stopping)
        try:
            steps.connect()
            steps.loop()
        finally:
            if steps.frozen:
                gc.unfreeze()
            wall = time.monotonic() - steps.wall0
            bus.shutdown()
            link.close()
        result = _result(scenario, world, node, link, log, steps, wall, opts.lockstep)
        if opts.out_dir is not None:
            out = Path(opts.out_dir)
            log.write(out / "truth.npz")
            tmp = out / "sitl_result.json.tmp"
            tmp.write_text(json.dumps(result, indent=2, allow_nan=False, default=float))
            tmp.replace(out / "sitl_result.json")
    return result


class _Steps:
    """The simulator's loop over its links: each step the sensors out on the sim link, the autopilot's command
    awaited (lockstep) or the step paced (real time) on CAN, the world advanced, the fin node's answer out."""

    def __init__(self, scenario: Scenario, world: World, node: FinNode, log: TruthLog, link: Any, bus: Any,
                 opts: SitlOptions, stopping: StopSignals) -> None:
        self.scenario, self.world, self.node, self.log = scenario, world, node, log
        self.link, self.bus, self.opts, self.stopping = link, bus, opts, stopping
        self.late = 0
        self.silence_reason: str | None = None  # the run ended without the judge: the autopilot stopped answering
        self.wall0 = time.monotonic()
        self.frozen = False

    def connect(self) -> None:
        """Prepare the packers, wait for the autopilot, and freeze what exists now out of the collector."""
        self.enc = prepare_packets(self.link)
        self.send_status = _status_sender(self.bus)
        _wait_for_peer(self.link, self.opts.connect_timeout_s, self.stopping)
        # what exists now (modules, the dialect, the world) lives on: keep it out of the collector's scans,
        # which otherwise cost a millisecond or so each in the middle of a step
        gc.collect()
        gc.freeze()
        self.frozen = True
        self.wall0 = time.monotonic()

    def loop(self) -> None:
        world, log, node = self.world, self.log, self.node
        self.next_status_t = 0.0
        pending = None  # the last step's truth (parts) and LBL replies: logged while the autopilot works
        self.silent_since: float | None = None  # lockstep: wall time of the first of the late commands in a row
        self.pace0 = self.wall0  # real time: step k ends at pace0 + k dt / speedup (a stall moves it on)
        stalls = sorted((f for f in self.scenario.faults if f.kind == "sim_stall"), key=lambda f: f.start_s)
        while world.result is None and not self.stopping.requested:
            t = world.t_s
            while stalls and stalls[0].start_s <= t:  # fault injection: the whole simulator stops (wall time),
                stall_s = stalls.pop(0).param("stall_s")  # then goes on at its pace (no catching up)
                time.sleep(stall_s)
                self.pace0 += stall_s
            sensed = self._send_sensors(t)
            if pending is not None:
                log.add_parts(*pending)
                pending = None
            if not self._exchange(t):
                break
            command = node.actuator_command(t)
            pending = (world.truth_parts(command), sensed.ranges)
            world.advance(command)
            self._answer(world.t_s)
        if pending is not None:
            log.add_parts(*pending)

    def _send_sensors(self, t: float) -> Any:
        """The step's sensor messages (and once a second SIM_STATUS) in one datagram."""
        world, opts, link = self.world, self.opts, self.link
        sensed = world.sense()
        if opts.lbl_off_after_s is not None and t >= opts.lbl_off_after_s:
            sensed.ranges = []
        status = None
        if t + 1e-9 >= self.next_status_t:
            wall = time.monotonic() - self.wall0
            status = (usec(t), world.step_index, self.late, 0, t / wall if wall > 0 else 0.0, int(opts.lockstep))
            self.next_status_t += 1.0
        sound = self.scenario.lbl.sound_speed_m_s
        if link.mav.send_callback is None:  # packed without message objects, one datagram
            write(link, b"".join(step_messages(self.enc, sensed, sound, status=status)))
        else:  # a tlog writer or the like wants the message objects
            send_many(link, step_messages(link.mav, sensed, sound, status=status))
        return sensed

    def _exchange(self, t: float) -> bool:
        """Lockstep: the autopilot's command for this step, or a late step counted (False: it has been silent
        for silence_stop_s, the run ends). Real time: the step paced on the wall clock."""
        opts = self.opts
        if not opts.lockstep:
            _pace(self.bus, self.node, t, self.pace0 + (self.world.step_index + 1) * self.world.dt / opts.speedup)
            return True
        if _await_command(self.bus, self.node, t, opts.command_timeout_s):
            self.silent_since = None
            return True
        self.late += 1
        drain(self.link)  # a restarted autopilot speaks from a new address: answer it from the next step
        now = time.monotonic()
        if self.silent_since is None:  # when the first of these waits began
            self.silent_since = now - opts.command_timeout_s
        if 0.0 < opts.silence_stop_s <= now - self.silent_since:
            self.silence_reason = f"autopilot silent (no command for {now - self.silent_since:.1f} s)"
            return False
        return True

    def _answer(self, t_next: float) -> None:
        """The fin node's status (and heartbeat) after the step; every 50 steps the sim link drained."""
        world, node, opts = self.world, self.node, self.opts
        silent = opts.fin_silent_after_s is not None and t_next >= opts.fin_silent_after_s
        if silent:
            pass  # fault injection: the fin node still drives the fins but no longer answers
        elif self.send_status is not None:
            self.send_status(node.status_data(world.measured_actuators(), t_next, world.faults.node_faults(t_next)))
        else:
            self.bus.send(node.status_frame(world.measured_actuators(), t_next, world.faults.node_faults(t_next)))
        hb = None if silent else node.heartbeat_frame(t_next)
        if hb is not None:
            self.bus.send(hb)
        if world.step_index % 50 == 0:
            drain(self.link)  # the autopilot's heartbeats: keep the socket buffer empty
            if opts.progress is not None:
                opts.progress(f"t {world.t_s:7.1f} s  pos ({world.x[6]:7.1f}, {world.x[7]:7.1f}, "
                              f"{world.x[8]:5.1f}) m")


def _result(scenario: Scenario, world: World, node: FinNode, link: Any, log: TruthLog, steps: _Steps, wall: float,
            lockstep: bool) -> dict[str, Any]:
    """sitl_result.json: the judge's decision and entrance errors, the run's counts, the truth's hash, the
    kernels that ran."""
    r = world.result
    return {
        "docked": bool(r.docked) if r is not None else False,
        "reason": (r.reason if r is not None else steps.silence_reason if steps.silence_reason is not None
                   else f"stopped by signal {steps.stopping.signal}"),
        "time_s": r.time_s if r is not None else world.t_s,
        "entrance": None if r is None else {
            "lateral_err_m": r.lateral_err_m, "vertical_err_m": r.vertical_err_m,
            "heading_err_deg": r.heading_err_deg, "pitch_err_deg": r.pitch_err_deg, "speed_m_s": r.speed_m_s},
        "detail": r.detail if r is not None else "",
        "steps": world.step_index,
        "sim_time_s": world.t_s,
        "wall_s": wall,
        "rtf": world.t_s / wall if wall > 0 else None,
        "lockstep": lockstep,
        "late_commands": steps.late,
        "fin_node": {"accepted": node.counters.accepted, "rejected": node.counters.rejected,
                     "timeouts": node.counters.timeouts},
        "mavlink_bad_packets": link_state(link).bad_packets,
        "seed": scenario.run.seed,
        "scenario": scenario.path,
        "truth_sha256": log.sha256(),
        "kernels": {"loaded": kernel_report(), "sixdof": world.model.kernel},
    }


def _wait_for_peer(link, timeout_s: float, stopping: StopSignals) -> None:
    """Block until the autopilot has sent anything on the sim link (udpin then replies to its address)."""
    deadline = time.monotonic() + timeout_s
    while not drain(link):
        if stopping.requested:
            raise Stop("stopped before the autopilot appeared")
        if time.monotonic() > deadline:
            raise TimeoutError(f"no MAVLink traffic from the autopilot within {timeout_s} s")
        time.sleep(0.01)


def _status_sender(bus) -> Callable[[bytes], None] | None:
    """The bus's own sender of FIN_STATUS data frames when it has one (the loopback bus: same datagram as
    bus.send(node.status_frame(...)), without a can.Message per step), else None."""
    make = getattr(bus, "data_frame_sender", None)
    return make(FIN_STATUS_ID, 8) if make is not None else None


SPIN_S = 0.002  # lockstep: poll without sleeping this long before blocking (a wake-up costs 20-50 us)
_yield = getattr(os, "sched_yield", lambda: None)


def _await_command(bus, node: FinNode, t_s: float, timeout_s: float) -> bool:
    """Lockstep: wait until a valid FIN_CMD arrives (True) or the wall-clock timeout passes (False). The
    answer usually comes within a few hundred microseconds, so the first SPIN_S are spent polling; each empty
    poll yields the CPU, so that an autopilot which has to share this core (a busy 2-core machine) runs at
    once instead of after the spin (sched_yield costs well under a microsecond when nothing else is ready)."""
    recv, monotonic = bus.recv, time.monotonic
    now = monotonic()
    deadline, spin_until = now + timeout_s, now + SPIN_S
    while True:
        msg = recv(timeout=0.0)
        if msg is not None and node.on_frame(msg, t_s) is not None:
            return True
        now = monotonic()
        if now < spin_until:
            if msg is None:
                _yield()
            continue
        remaining = deadline - now
        if remaining <= 0:
            return False
        msg = recv(timeout=remaining)
        if msg is not None and node.on_frame(msg, t_s) is not None:
            return True


def _pace(bus, node: FinNode, t_s: float, wall_deadline: float) -> None:
    """Real time: take every frame that arrives until the step's wall deadline (monotonic, no drift)."""
    while True:
        remaining = wall_deadline - time.monotonic()
        msg = bus.recv(timeout=max(0.0, remaining))
        if msg is not None:
            node.on_frame(msg, t_s)
        elif remaining <= 0:
            return
