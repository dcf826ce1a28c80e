"""Sliding mode control of eqs. (5)-(10):

    u = -k^T x + h^T x_d_dot / (h^T b) - K_sigma sgn(h^T b) s(sigma),   sigma = h^T (x - x_d)

with s = sgn (eq. 8), sat(sigma / Phi) (eq. 9) or tanh(sigma / Phi) (eq. 10). As in eq. (8), K_sigma is in
fin radians ("corresponding to the maximum value of the controller input"); its sign follows h^T b so that
sigma sigma_dot < 0. The feedback acts on the state itself, so h^T A_c x = 0 cancels exactly (eq. 6)."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from autopilot.control.base import LawOutput, LawState, tracking_error
from autopilot.control.design_model import DesignModel
from autopilot.control.sliding import SWITCHES, ScheduledSurfaceLaw


class SlidingModeControl(ScheduledSurfaceLaw):
    """Healey & Lienard SMC of one subsystem (no internal state besides the time stamp)."""

    def __init__(self, model: DesignModel, poles: tuple[float, ...], k_sigma_rad: float, phi: float, switch: str,
                 fin_max_rad: float, min_speed_m_s: float, speed_bin_m_s: float) -> None:
        super().__init__(model, poles, fin_max_rad, min_speed_m_s, speed_bin_m_s)
        self.name = f"smc_{switch}"
        self.k_sigma = k_sigma_rad
        self.phi = phi
        self.switch = SWITCHES[switch]

    def update(self, state: LawState, t_s: float, x: np.ndarray, x_d: np.ndarray, speed_m_s: float,
               x_d_dot: np.ndarray | None = None) -> tuple[LawOutput, LawState]:
        srf = self.surface(speed_m_s)
        e = tracking_error(self.model.subsystem, x, x_d)
        sigma = float(srf.h @ e)
        u_eq = -float(srf.k @ x)
        ff = float(srf.h @ x_d_dot) / srf.hb if x_d_dot is not None else 0.0
        u_sw = ff - self.k_sigma * math.copysign(1.0, srf.hb) * self.switch(sigma, self.phi)
        fin = float(np.clip(u_eq + u_sw, -self.fin_max, self.fin_max))
        return LawOutput(fin, sigma, u_eq, u_sw), replace(state, t_s=t_s, fin_rad=fin)
