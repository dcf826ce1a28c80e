"""Simulator speed, measured side by side in one run:

- physics_rtf: simulated seconds per wall second of the World (6-DOF model, current, LBL, sensors, dock,
  judge) stepped in one process without I/O, at the scenario's step (0.02 s);
- lockstep_rtf: the same for the auv-sitl process in lockstep at 50 Hz against a minimal scripted peer
  (harness.scripted_peer) over real loopback sockets (MAVLink UDP and the loopback CAN bus).

    python -m benchmarks.sitl --json out/sitl.json
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.common import finish, stop
from configs.scenario import DEFAULT_SCENARIO, load_scenario
from drivers.can_loopback import free_port as free_can_port
from drivers.mavlink_link import free_udp_port
from sitl.world import World

ROOT = Path(__file__).resolve().parents[1]


def physics_rtf(sim_seconds: float = 300.0) -> dict:
    scenario = load_scenario(DEFAULT_SCENARIO)
    world = World(scenario)
    cmd = np.array([0.0, 0.0, 0.0, 0.0, scenario.vehicle.propeller_rpm])
    n = int(sim_seconds / world.dt)
    t0 = time.perf_counter()
    for _ in range(n):
        world.sense()
        world.advance(cmd)
        if world.result is not None:  # the uncontrolled vehicle runs into something: start over
            world = World(scenario)
    wall = time.perf_counter() - t0
    return {"physics_rtf": n * world.dt / wall, "physics_us_per_step": wall / n * 1e6, "kernel": world.model.kernel}


def lockstep_rtf(sim_seconds: float = 120.0) -> dict:
    sim_port, can_port = free_udp_port(), free_can_port()
    sitl = subprocess.Popen([sys.executable, "-m", "sitl", "--sim-url", f"udpin:127.0.0.1:{sim_port}",
                             "--can-port", str(can_port), "--can-profile", "default", "--time-limit", str(sim_seconds),
                             "--quiet"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    peer = subprocess.Popen([sys.executable, "-m", "harness.scripted_peer", "--sim-port", str(sim_port), "--can-port",
                             str(can_port), "--rudder-deg", "3", "--idle", "3"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = sitl.communicate(timeout=600)
    finally:
        for p in (sitl, peer):
            stop(p)
    if sitl.returncode != 0:
        raise RuntimeError(f"auv-sitl failed: {err}")
    res = json.loads(out.strip().splitlines()[-1])
    return {"lockstep_rtf": res["rtf"], "lockstep_steps": res["steps"], "late_commands": res["late_commands"],
            "lockstep_us_per_step": 0.02 / res["rtf"] * 1e6 if res["rtf"] else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--seconds", type=float, default=120.0, help="simulated seconds of the lockstep run")
    args = ap.parse_args(argv)
    result = physics_rtf()
    result.update(lockstep_rtf(args.seconds))
    print(f"physics_rtf  {result['physics_rtf']:8.0f}  ({result['physics_us_per_step']:.1f} us per step, "
          f"6-DOF kernel {result['kernel']})")
    print(f"lockstep_rtf {result['lockstep_rtf']:8.0f}  ({result['lockstep_us_per_step']:.1f} us per step, "
          f"{result['lockstep_steps']} steps, {result['late_commands']} late commands)")
    return finish(args.json, result)


if __name__ == "__main__":
    sys.exit(main())
