"""Depth at a few tenths of a metre per second through the water, below the control reversal speed of the
stern plane: GUIDED's hold (weathervane or drift), where the laws of sections III-IV are not used (their
design models, eq. 12, are scheduled no lower than control.toml's min_speed_m_s). Pure: state in the object,
time and measurements as arguments.

Why the plane works the other way there. Held deflected, the stern plane's lift Z_ds u^2 ds pushes the hull
up or down directly, and its moment M_ds u^2 ds pitches it against the metacentric restoring moment
z_G W theta, so that the pitched hull's own lift, Z_w u w with w = u theta, pushes the other way. The direct
force goes with u^2 and the hull's with u^4, so the steady vertical speed per radian of plane (eq. 12 solved for
its steady state with q = 0: the heave and pitch rows give w and theta, and z_dot = w - u theta) changes sign
at a control reversal speed: 0.40 m/s for the NPS AUV. Below it a plane deflected trailing edge down (ds > 0)
makes the hull rise; above it, dive, as at cruise.

Why it is needed. A hull crabbing through the water has a vertical force from its cross-flow, Z_vv v^2:
weathervaned into a 0.12 m/s current with the water 0.05 m/s on its beam, some 2.5 N upwards, and with the
heave damping Z_w u of a hull at 0.1 m/s, a rise of 0.006 m/s; with the planes neutral, sweep variation 3#0
held at N 105 E 30 rose 1 m in 450 s and gave the point up for the depth (autopilot.core, GUID_DEPTH_BAND).

The law. The heave of the hull at speed u is first order in the vertical speed, tau z_ddot + z_dot =
G(u) ds + d, with tau = m_33 / |Z_w u| (m_33 with the added mass) and G(u) the steady gain above; d is what
the plane must cancel. With c = G ds as the input, z_dot filtered (rate_filter_s), and the closed loop
(s + omega)(s^2 + 2 zeta omega s + omega^2):
    c = z_dot_f + tau (omega^2 (1 + 2 zeta) e + omega^3 integral(e) - omega (1 + 2 zeta) z_dot_f),  e = z_d - z,
held within the plane's limits, slewed at rate_limit_deg_s (the depth law of eq. 12 at 0.2-0.3 m/s switched the
plane end to end faster than the servo follows), and the integral frozen while the plane is saturated. Outside
the speeds where |G| is at least authority_share of its largest value (near the reversal, and stopped), the
plane is neutral and the integral held."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.design_model import DesignModel, Subsystem
from configs.control import SlowDepthConfig
from configs.vehicle import VehicleConfig

_MAX_GAP_S = 1.0  # a step this long after the last one starts the law afresh
_GRID_M_S = np.arange(0.01, 1.0 + 1e-9, 0.01)  # speeds at which the steady gain is tabulated


def steady_gain(model: DesignModel, speed_m_s: float) -> float:
    """The steady vertical speed per radian of stern plane at `speed_m_s` (m/s per rad; > 0: dives), from the
    depth design model (eq. 12) at rest in heave and pitch (w_dot = q_dot = q = 0)."""
    a, b = model.linear(speed_m_s)
    w, theta = np.linalg.solve(a[:2][:, [0, 2]], -b[:2, 0])
    return float(w - speed_m_s * theta)


def _gain_table(model: DesignModel) -> np.ndarray:
    """steady_gain at each of the tabulated speeds."""
    return np.array([steady_gain(model, u) for u in _GRID_M_S])


def _sign_change(g: np.ndarray) -> float:
    """Where the tabulated gain g changes sign (m/s), interpolated between the tabulated speeds."""
    k = int(np.nonzero(np.sign(g[1:]) != np.sign(g[:-1]))[0][0])
    return float(_GRID_M_S[k] - g[k] * (_GRID_M_S[k + 1] - _GRID_M_S[k]) / (g[k + 1] - g[k]))


def reversal_speed(model: DesignModel) -> float:
    """The control reversal speed (m/s): where steady_gain changes sign, between the tabulated speeds."""
    return _sign_change(_gain_table(model))


@dataclass(frozen=True)
class SlowDepthOutput:
    stern_rad: float
    active: bool  # False: outside the speeds the law acts at (the plane neutral)


class SlowDepth:
    """The slow depth law (module docstring) for one vehicle; step() once a tick while it is in use, reset()
    when the depth law of eq. 12 has the plane again."""

    def __init__(self, vehicle: VehicleConfig, cfg: SlowDepthConfig) -> None:
        self.cfg = cfg
        self.model = DesignModel(vehicle, Subsystem.DEPTH)
        self.fin_max_rad = vehicle.fin_max_rad
        self._gain = _gain_table(self.model)
        below = _GRID_M_S < _sign_change(self._gain)
        strong = np.abs(self._gain) >= cfg.authority_share * float(np.abs(self._gain[below]).max())
        band = _GRID_M_S[strong & below]
        self.min_speed_m_s, self.max_speed_m_s = float(band.min()), float(band.max())
        self._m33 = float(vehicle.mass_matrix()[2, 2])
        self._zw = abs(vehicle.dim("Zw"))
        self.reset()

    def reset(self) -> None:
        self.t_s: float | None = None
        self.integral_m_s = 0.0
        self.rate_m_s = 0.0  # the filtered vertical speed (down positive)
        self.stern_rad = 0.0

    def gain(self, speed_m_s: float) -> float:
        """steady_gain at this speed, interpolated in the table (m/s per rad)."""
        return float(np.interp(speed_m_s, _GRID_M_S, self._gain))

    def step(self, t_s: float, depth_d_m: float, depth_m: float, z_dot_m_s: float, speed_m_s: float
             ) -> SlowDepthOutput:
        """The stern plane for depth `depth_d_m` at `depth_m`, going down at `z_dot_m_s`, `speed_m_s` through
        the water."""
        c = self.cfg
        dt = 0.0 if self.t_s is None else max(0.0, t_s - self.t_s)
        if dt > _MAX_GAP_S:  # not stepped for a while (the plane was someone else's): start afresh
            self.reset()
            dt = 0.0
        self.t_s = t_s
        a = min(1.0, dt / c.rate_filter_s) if dt > 0.0 else 1.0
        self.rate_m_s += a * (z_dot_m_s - self.rate_m_s)
        active = self.min_speed_m_s <= speed_m_s <= self.max_speed_m_s
        target = 0.0
        e = depth_d_m - depth_m
        if active:
            w, z = c.bandwidth_rad_s, c.damping
            tau = self._m33 / (self._zw * speed_m_s)
            cmd = self.rate_m_s + tau * (w * w * (1.0 + 2.0 * z) * e + w**3 * self.integral_m_s
                                         - w * (1.0 + 2.0 * z) * self.rate_m_s)
            target = cmd / self.gain(speed_m_s)
            saturated = abs(target) >= self.fin_max_rad
            target = max(-self.fin_max_rad, min(self.fin_max_rad, target))
            if not saturated:
                self.integral_m_s += e * dt
        step = c.rate_limit_rad_s * dt
        self.stern_rad += max(-step, min(step, target - self.stern_rad))
        return SlowDepthOutput(self.stern_rad, active)


def vertical_speed(u_r_m_s: float, w_r_m_s: float, theta_rad: float) -> float:
    """The vertical speed over ground (down positive) of a hull at pitch theta_rad moving (u_r, w_r) through
    water with no vertical current, roll neglected."""
    return -math.sin(theta_rad) * u_r_m_s + math.cos(theta_rad) * w_r_m_s
