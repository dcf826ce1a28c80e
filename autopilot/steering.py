"""Heading and depth control stage of the tick: set-points through the reference models, then the configured
control law (SMC, HOSMC or SDRE-HOSMC) for the rudder and the stern plane. Pure: state in the object, time and
measurements as arguments."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.control import make_law
from autopilot.control.design_model import Subsystem
from autopilot.control.reference import RefState, depth_desired, heading_desired, reference_step
from configs.control import ControlConfig
from configs.vehicle import VehicleConfig


@dataclass(frozen=True)
class SteeringOutput:
    rudder_rad: float
    stern_rad: float
    sigma_heading: float
    sigma_depth: float


class Steering:
    def __init__(self, vehicle: VehicleConfig, control: ControlConfig, law: str | None = None) -> None:
        self.control = control
        self.law_name = law or control.law
        self.heading = make_law(self.law_name, Subsystem.HEADING, vehicle, control)
        self.depth = make_law(self.law_name, Subsystem.DEPTH, vehicle, control)
        self.hs, self.ds = self.heading.initial_state(), self.depth.initial_state()
        self.ref_h: RefState | None = None
        self.ref_d: RefState | None = None
        self.t_prev: float | None = None
        # the heading reference model's natural frequency and rate limit when not None (a guidance phase that
        # needs a faster heading loop than the configured one: terminal homing), else control.heading's
        self.heading_ref_omega: float | None = None
        self.heading_ref_rate_max: float | None = None
        # read-only view of the last step for logging: its output and the measured heading and depth
        self.last: SteeringOutput | None = None
        self.last_psi: float = float("nan")
        self.last_depth: float = float("nan")

    def step(self, t_s: float, psi_d: float, depth_d: float, *, psi: float, r: float, theta: float, q: float,
             depth: float, v_r: float, w_r: float, u_r: float) -> SteeringOutput:
        g = self.control
        if self.ref_h is None:
            self.ref_h, self.ref_d = RefState(psi, 0.0), RefState(depth, 0.0)
        dt = 0.0 if self.t_prev is None else max(0.0, t_s - self.t_prev)
        self.t_prev = t_s
        if dt > 0:
            om = g.heading.ref_omega if self.heading_ref_omega is None else self.heading_ref_omega
            rmax = g.heading.ref_rate_max if self.heading_ref_rate_max is None else self.heading_ref_rate_max
            self.ref_h = reference_step(self.ref_h, psi_d, dt, om, rmax, angular=True)
            self.ref_d = reference_step(self.ref_d, depth_d, dt, g.depth.ref_omega, g.depth.ref_rate_max)
        xd_h, xdd_h = heading_desired(self.ref_h)
        xd_d, xdd_d = depth_desired(self.ref_d, u_r, g.min_speed_m_s)
        oh, self.hs = self.heading.update(self.hs, t_s, np.array([v_r, r, psi]), xd_h, u_r, xdd_h)
        od, self.ds = self.depth.update(self.ds, t_s, np.array([w_r, q, theta, depth]), xd_d, u_r, xdd_d)
        self.last = SteeringOutput(oh.fin_rad, od.fin_rad, oh.sigma, od.sigma)
        self.last_psi, self.last_depth = psi, depth
        return self.last
