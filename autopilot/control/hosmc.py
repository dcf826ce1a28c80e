"""Higher-order sliding mode control: the super-twisting algorithm (Levant 1993) on the SMC surface.

    u = -k^T x + (h^T x_d_dot - k1 |sigma|^(1/2) sgn(sigma) + nu) / (h^T b),   nu_dot = -k2 sgn(sigma)

Both terms are continuous in time (the discontinuity sits under an integral), so the fin command does not
chatter the way eq. (8) does, while sigma and sigma_dot still reach zero in finite time (a 2-sliding mode,
paper section IV.A). Anti-windup: nu is held while the fin is saturated in the direction nu would push it,
and |nu / (h^T b)| never exceeds the fin limit.
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.control.base import LawOutput, LawState, elapsed, tracking_error
from autopilot.control.design_model import DesignModel
from autopilot.control.sliding import ScheduledSurfaceLaw


def super_twisting_step(sigma: float, nu: float, dt: float, k1: float, k2: float) -> tuple[float, float]:
    """One discrete step of the super-twisting law; returns (v, nu_next) with v = -k1 |s|^1/2 sgn s + nu."""
    sgn = math.copysign(1.0, sigma) if sigma != 0.0 else 0.0
    v = -k1 * math.sqrt(abs(sigma)) * sgn + nu
    return v, nu - k2 * sgn * dt


class SuperTwistingControl(ScheduledSurfaceLaw):
    """Super-twisting HOSMC of one subsystem; the integrator nu is its explicit state."""

    name = "hosmc"

    def __init__(self, model: DesignModel, poles: tuple[float, ...], k1: float, k2: float,
                 fin_max_rad: float, min_speed_m_s: float, speed_bin_m_s: float) -> None:
        super().__init__(model, poles, fin_max_rad, min_speed_m_s, speed_bin_m_s)
        self.k1 = k1
        self.k2 = k2

    def update(self, state: LawState, t_s: float, x: np.ndarray, x_d: np.ndarray, speed_m_s: float,
               x_d_dot: np.ndarray | None = None) -> tuple[LawOutput, LawState]:
        srf = self.surface(speed_m_s)
        dt = elapsed(state, t_s)
        e = tracking_error(self.model.subsystem, x, x_d)
        sigma = float(srf.h @ e)
        u_eq = -float(srf.k @ np.asarray(x, dtype=float))
        ff = float(srf.h @ x_d_dot) if x_d_dot is not None else 0.0
        v, nu_next = super_twisting_step(sigma, state.nu, dt, self.k1, self.k2)
        u_sw = (ff + v) / srf.hb
        total = u_eq + u_sw
        fin = float(np.clip(total, -self.fin_max, self.fin_max))
        nu_next = _anti_windup(state.nu, nu_next, total, srf.hb, self.fin_max)
        return LawOutput(fin, sigma, u_eq, u_sw), LawState(t_s=t_s, nu=nu_next, e_int=state.e_int, fin_rad=fin)


def _anti_windup(nu: float, nu_next: float, total: float, gain: float, fin_max: float) -> float:
    """Hold the integrator while the fin is saturated and the integrator pushes further; bound it."""
    push = (nu_next - nu) / gain  # change of the fin command the integrator asks for
    if abs(total) >= fin_max and push * total > 0.0:
        nu_next = nu
    lim = abs(gain) * fin_max
    return max(-lim, min(lim, nu_next))
