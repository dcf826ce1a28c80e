"""The auv-autopilot process: links, the fixed-rate loop (lockstep: one tick per HIL_SENSOR on the
simulator's time stamps; real time: a monotonic deadline scheduler), CAN output, clean exit."""
from __future__ import annotations

import json
import math
import select
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from autopilot.core import Autopilot, Mode
from autopilot.inputs import InputCollector
from drivers.fin_codec import FIN_STATUS_ID, FinCodec, FinCommand, FrameError, next_counter
from drivers.mavlink_link import drain, open_link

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


def run(ap: Autopilot, *, sim_url: str, can_bus, lockstep: bool, rate_hz: float, idle_timeout_s: float = 10.0,
        out_dir: Path | None = None, log: Callable[[str], None] = print, max_ticks: int | None = None) -> LoopStats:
    link = open_link(sim_url, source_system=1, source_component=1)
    codec = FinCodec()
    inputs = InputCollector()
    stats = LoopStats()
    stop = {"sig": None}

    def on_signal(signum, _frame):
        stop["sig"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    counter = 0
    next_hb = 0.0
    last_mode = None
    started = False
    last_input = time.monotonic()
    period = 1.0 / rate_hz
    t0_wall = time.monotonic()
    k = 0

    def heartbeat() -> None:
        nonlocal next_hb
        now = time.monotonic()
        if now >= next_hb:
            link.mav.heartbeat_send(MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_GENERIC, 128 if ap.armed else 0, 0, 0)
            next_hb = now + 1.0

    def send_command(cmd) -> None:
        nonlocal counter
        counter = next_counter(counter)
        can_bus.send(codec.encode_command(FinCommand(cmd[0], cmd[1], cmd[2], cmd[3], cmd[4], counter)))

    def do_tick(t_wall: float | None) -> None:
        nonlocal last_mode
        snap = inputs.take()
        t = snap.t_s if t_wall is None else t_wall
        while (f := can_bus.recv(timeout=0)) is not None:
            if f.arbitration_id == FIN_STATUS_ID:
                try:
                    st = codec.decode_status(f)
                except FrameError:
                    stats.bad_frames += 1
                    continue
                ap.on_fin_status(t, (st.rudder_rad, st.stern_rad, st.bow_port_rad, st.bow_stbd_rad), st.faults)
        out = ap.tick(t, snap)
        send_command(out.command)
        stats.ticks += 1
        for e in out.events:
            stats.events.append((t, e))
            log(f"[{t:8.2f}] {e}")
        if out.mode is not last_mode:
            stats.modes.append((t, out.mode.value))
            last_mode = out.mode

    try:
        while stop["sig"] is None and (max_ticks is None or stats.ticks < max_ticks):
            heartbeat()
            if lockstep:
                msgs = drain(link, post=False)
                if not msgs:
                    if started and time.monotonic() - last_input > idle_timeout_s:
                        log("simulator silent: stopping")
                        break
                    select.select([link.port], [], [], 0.002 if started else 0.1)
                    continue
                last_input = time.monotonic()
                started = True
                for m in msgs:
                    inputs.feed(m)
                    if inputs.tick_ready:
                        do_tick(None)
            else:
                deadline = t0_wall + (k + 1) * period
                while True:
                    for m in drain(link, post=False):
                        inputs.feed(m)
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        break
                    select.select([link.port], [], [], remaining)
                late = time.monotonic() - deadline
                if late > period:
                    stats.overruns += 1
                stats.late_s_max = max(stats.late_s_max, late)
                inputs.tick_ready = False
                do_tick(k * period)
                k += 1
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        try:  # fins neutral, propeller stopped, before anything else
            send_command((0.0, 0.0, 0.0, 0.0, 0.0))
        except Exception as exc:  # noqa: BLE001 - the bus may already be gone
            log(f"could not send the neutral command: {exc}")
        link.close()
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        summary = {"ticks": stats.ticks, "overruns": stats.overruns, "modes": stats.modes,
                   "events": stats.events, "bad_fin_frames": stats.bad_frames, "armed": ap.armed,
                   "final_mode": ap.mode.value, "failsafes": ap.failsafes.active,
                   "nav": {"initialised": ap.ekf.initialised}}
        tmp = out_dir / "autopilot.json.tmp"
        tmp.write_text(json.dumps(summary, indent=2, default=str))
        tmp.replace(out_dir / "autopilot.json")
    return stats
