"""Closed-loop path following on the 6-DOF model: LoS (eq. 24) -> heading reference -> SDRE-HOSMC heading and
depth control at the control rate, in an ocean current. Used by benchmarks.guidance (Fig. 8) and its tests.
The loop feeds true state to the laws, as the paper's simulations do; the daemon will use its estimates."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control import make_law
from autopilot.control.design_model import Subsystem
from autopilot.control.reference import RefState, depth_desired, heading_desired, reference_step
from benchmarks.controllers import water_relative
from configs.control import ControlConfig
from configs.vehicle import VehicleConfig
from geometry.angles import wrap_pi
from guidance.los import LosParams, LosState, los_step
from sitl.vehicle.dynamics import Environment, SixDofModel


@dataclass
class Flight:
    t: np.ndarray
    xy: np.ndarray  # (k, 2) true horizontal position
    psi: np.ndarray  # heading (rad)
    depth: np.ndarray
    xte: np.ndarray  # LoS cross-track error (m)
    rudder_cmd: np.ndarray
    done: bool  # crossed the last waypoint's plane
    final_xy: np.ndarray
    final_psi: float


def fly_path(waypoints: np.ndarray, start_psi_rad: float, depth_m: float, vehicle: VehicleConfig,
             control: ControlConfig, los: LosParams, current_ned_m_s: np.ndarray, rpm: float = 1300.0,
             law: str = "sdre_hosmc", control_rate_hz: float = 50.0, sim_dt_s: float = 0.02,
             max_time_s: float = 900.0) -> Flight:
    """Start on the first waypoint at the straight-run speed of `rpm`, follow the path until the last
    waypoint's perpendicular plane is crossed (or max_time_s)."""
    model = SixDofModel(vehicle)
    heading = make_law(law, Subsystem.HEADING, vehicle, control)
    turn_sway = heading.model.turn_sway()  # v_d of a turn, as Steering flies it
    depth = make_law(law, Subsystem.DEPTH, vehicle, control)
    hs, ds = heading.initial_state(), depth.initial_state()
    u0 = vehicle.prop_advance_k_m * rpm * 2 * math.pi / 60
    x = model.trim_state(u0, depth_m=depth_m, psi_rad=start_psi_rad)
    x[6:8] = waypoints[0]
    env = Environment(np.asarray(current_ned_m_s, dtype=float), np.zeros(6))
    cmd = np.array([0.0, 0.0, 0.0, 0.0, rpm])
    gh, gd = control.heading, control.depth
    ref_h, ref_d = RefState(start_psi_rad, 0.0), RefState(depth_m, 0.0)
    st = LosState()
    dt = 1.0 / control_rate_hz
    substeps = max(1, int(round(dt / sim_dt_s)))
    rec = []
    done = False
    for i in range(int(max_time_s * control_rate_hz)):
        t = i * dt
        out, st = los_step(los, waypoints, st, t, x[6:8])
        if out.done:
            done = True
            break
        ref_h = reference_step(ref_h, out.psi_d_rad, dt, gh.ref_omega, gh.ref_rate_max, angular=True)
        ref_d = reference_step(ref_d, depth_m, dt, gd.ref_omega, gd.ref_rate_max)
        nu_r = water_relative(x, env.current_ned_m_s)  # the design models are water-relative
        xd_h, xdd_h = heading_desired(ref_h, nu_r[0], control.min_speed_m_s, turn_sway)
        xd_d, xdd_d = depth_desired(ref_d, nu_r[0], control.min_speed_m_s)
        oh, hs = heading.update(hs, t, np.array([nu_r[1], x[5], x[11]]), xd_h, nu_r[0], xdd_h)
        od, ds = depth.update(ds, t, np.array([nu_r[2], x[4], x[10], x[8]]), xd_d, nu_r[0], xdd_d)
        cmd[0], cmd[1] = oh.fin_rad, od.fin_rad
        rec.append((t, x[6], x[7], x[11], x[8], out.xte_m, oh.fin_rad))
        for _ in range(substeps):
            x = model.step(x, cmd, env, dt / substeps)
    r = np.array(rec)
    return Flight(r[:, 0], r[:, 1:3], r[:, 3], r[:, 4], r[:, 5], r[:, 6], done, x[6:8].copy(), float(x[11]))


def flight_metrics(f: Flight, dock_xy: np.ndarray, dock_heading_rad: float) -> dict:
    """xte_rms_m, xte_max_m, final_dist_to_dock_m, final_heading_err_deg (heading against the dock axis)."""
    return {
        "xte_rms_m": float(np.sqrt(np.mean(f.xte**2))),
        "xte_max_m": float(np.max(np.abs(f.xte))),
        "final_dist_to_dock_m": float(np.hypot(*(f.final_xy - dock_xy))),
        "final_heading_err_deg": float(abs(math.degrees(wrap_pi(f.final_psi - dock_heading_rad)))),
        "reached": bool(f.done),
        "flight_time_s": float(f.t[-1]),
    }
