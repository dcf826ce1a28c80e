"""The in-process lockstep harness: the autopilot and the simulator in one process, step for step as the two
processes run them over MAVLink and CAN (`sitl.app.run` and `autopilot.daemon.run` in lockstep), judged by the
scenario's judge. One mission needs no ports and runs anywhere: it is the task of a campaign (harness.engine).

Per simulator step, in the two processes' order:
  world.sense() -> the step's MAVLink messages (sitl.sim_link.step_messages, HIL_SENSOR last), each packed and
  decoded again (the wire's float32 rounding) and fed to autopilot.inputs.InputCollector -> on HIL_SENSOR the
  daemon's tick: the fin node's FIN_STATUS of the last step to ap.on_fin_status, ap.tick, the command encoded
  as FIN_CMD (the DBC's quantisation) -> the fin node takes it -> world.advance(node.actuator_command(t)) ->
  the fin node's FIN_STATUS of the executed step (read by the next tick).
The truth log is the simulator's, so `truth_sha256` can be compared with a two-process run's sitl_result.json.

This is the one module of `harness` that imports `autopilot` (build_autopilot): the rest starts the autopilot
as a process.
"""
from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any, NamedTuple

from configs.scenario import DEFAULT_SCENARIO, Scenario, load_scenario
from configs.sweep import DEFAULT_SWEEP

__all__ = ["Job", "Probe", "build_autopilot", "job_scenario", "run_job", "run_scenario", "sweep_scenario"]

Probe = Callable[[Any, Any, Any], None]  # probe(world, autopilot, tick_output) after every tick


def build_autopilot(law: str | None = None):
    """The Autopilot exactly as `auv-autopilot --arm --mode AUTO` builds it from the configs."""
    from autopilot.__main__ import build
    from configs.autopilot import DEFAULT_AUTOPILOT

    # no_state: the shipped configs only, never parameters saved by an earlier daemon in the user's state folder
    args = argparse.Namespace(config=DEFAULT_AUTOPILOT, law=law, arm=True, mode="AUTO", can_profile=None,
                              can_port=None, params=None, no_state=True)
    _, ap, _ = build(args)
    return ap


def run_scenario(scenario: Scenario, *, law: str | None = None, probe: Probe | None = None,
                 truth: bool = True) -> dict:
    """One lockstep run to the judge's decision; the result dict has sitl_result.json's main fields."""
    from autopilot.inputs import InputCollector
    from drivers.fin_codec import (
        FIN_STATUS_ID,
        FinCodec,
        FinCommand,
        FrameError,
        next_counter,
    )
    from drivers.mavlink_dialect import load_dialect
    from sitl.app import SIM_COMPONENT_ID, SIM_SYSTEM_ID
    from sitl.fin_node import FinNode
    from sitl.sim_link import step_messages, usec
    from sitl.truth_log import TruthLog
    from sitl.world import World

    wall0 = time.perf_counter()
    mod = load_dialect()
    tx = mod.MAVLink(None, srcSystem=SIM_SYSTEM_ID, srcComponent=SIM_COMPONENT_ID)
    rx = mod.MAVLink(None, srcSystem=1, srcComponent=1)
    world = World(scenario)
    codec = FinCodec()
    node = FinNode(codec, scenario.fin_node.command_timeout_s, scenario.fin_node.heartbeat_period_s)
    ap = build_autopilot(law)
    inputs = InputCollector()
    log = TruthLog() if truth else None
    sound = scenario.lbl.sound_speed_m_s
    counter = 0
    status_frames: list = []  # FIN_STATUS frames on the bus, not yet read by the autopilot
    next_status_t = 0.0
    modes: list[tuple[float, str]] = []
    events: list[tuple[float, str]] = []
    ticks = 0
    # total variation of the commanded rudder and stern plane (what reaches the servos, after the DBC)
    fin_tv = [0.0, 0.0]
    last_fins: tuple[float, float] | None = None
    while world.result is None:
        t = world.t_s
        sensed = world.sense()
        status = None
        if t + 1e-9 >= next_status_t:
            status = (usec(t), world.step_index, 0, 0, 0.0, 1)
            next_status_t += 1.0
        for m in step_messages(tx, sensed, sound, status=status):
            inputs.feed(rx.decode(bytearray(m.pack(tx))))  # through the wire format: float32 fields, as received
            if not inputs.tick_ready:
                continue
            snap = inputs.take()
            tt = snap.t_s
            assert tt is not None  # tick_ready: the HIL_SENSOR that closed the snapshot set its time
            for f in status_frames:
                try:
                    st = codec.decode_status(f)
                except FrameError:
                    continue
                ap.on_fin_status(tt, (st.rudder_rad, st.stern_rad, st.bow_port_rad, st.bow_stbd_rad), st.faults)
            status_frames.clear()
            out = ap.tick(tt, snap)
            ticks += 1
            counter = next_counter(counter)
            c = out.command
            node.on_frame(codec.encode_command(FinCommand(c[0], c[1], c[2], c[3], c[4], counter)), t)
            events.extend((tt, e) for e in out.events)
            if not modes or modes[-1][1] != out.mode.value:
                modes.append((tt, out.mode.value))
            if probe is not None:
                probe(world, ap, out)
        command = node.actuator_command(t)
        fins = (float(command[0]), float(command[1]))
        if last_fins is not None:
            fin_tv[0] += abs(fins[0] - last_fins[0])
            fin_tv[1] += abs(fins[1] - last_fins[1])
        last_fins = fins
        if log is not None:
            log.add_parts(world.truth_parts(command), sensed.ranges)
        world.advance(command)
        f = node.status_frame(world.measured_actuators(), world.t_s, world.faults.node_faults(world.t_s))
        if f.arbitration_id == FIN_STATUS_ID:
            status_frames.append(f)
        node.heartbeat_frame(world.t_s)  # the node's heartbeat (the autopilot does not read it)
    r = world.result
    return {
        "docked": bool(r.docked), "reason": r.reason, "time_s": r.time_s,
        "entrance": {"lateral_err_m": r.lateral_err_m, "vertical_err_m": r.vertical_err_m,
                     "heading_err_deg": r.heading_err_deg, "pitch_err_deg": r.pitch_err_deg,
                     "speed_m_s": r.speed_m_s},
        "detail": r.detail, "steps": world.step_index, "ticks": ticks, "seed": scenario.run.seed,
        "fin_tv_deg_s": {"rudder": math.degrees(fin_tv[0]) / max(r.time_s, 1e-9),
                         "stern": math.degrees(fin_tv[1]) / max(r.time_s, 1e-9)},
        "modes": modes, "events": events, "final_mode": ap.mode.value, "failsafes": dict(ap.failsafes.active),
        "truth_sha256": log.sha256() if log is not None else None, "wall_s": time.perf_counter() - wall0,
    }


def sweep_scenario(sweep_seed: int, index: int, base_path: Path = DEFAULT_SCENARIO,
                   sweep_path: Path = DEFAULT_SWEEP) -> Scenario:
    from configs.sweep import load_sweep
    from harness.variations import vary_scenario

    return vary_scenario(load_scenario(base_path), sweep_seed, index, load_sweep(sweep_path))


class Job(NamedTuple):
    """One run of many: variation `variation` of sweep `sweep_seed` of a base scenario and sweep ranges."""

    family: str
    sweep_seed: int
    variation: int
    scenario: str
    sweep: str
    law: str | None = None
    time_limit_s: float | None = None  # instead of the scenario's
    truth: bool = False  # keep the truth log, for its truth_sha256 (a behaviour check across commits)

    @property
    def key(self) -> str:
        """The run's identity in a campaign: family, sweep seed and variation."""
        return f"{self.family}/{self.sweep_seed}/{self.variation}"


def job_scenario(job: Job) -> Scenario:
    """The varied scenario a Job flies."""
    sc = sweep_scenario(job.sweep_seed, job.variation, Path(job.scenario), Path(job.sweep))
    if job.time_limit_s is not None:
        limit = float(job.time_limit_s)
        sc = replace(sc, run=replace(sc.run, time_limit_s=limit), judge=replace(sc.judge, time_limit_s=limit))
    return sc


def run_job(job: Job) -> dict:
    """One run of a Job in this process (the truth log only if job.truth); the result carries the job's family
    and index."""
    res = run_scenario(job_scenario(job), law=job.law, truth=job.truth)
    res["family"], res["index"], res["sweep_seed"] = job.family, job.variation, job.sweep_seed
    return res
