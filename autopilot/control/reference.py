"""Reference models that turn a heading or depth step into a smooth, feasible desired state x_d(t) with its
derivative x_d_dot, the "desired trajectory" of the paper's eq. (4) and the h^T x_d_dot term of eq. (7).

Second-order, critically damped, with a rate limit (as in Fossen's MSS heading autopilots): the output
rate never exceeds r_max (heading) or the vertical speed limit (depth). Pure: state in, state out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RefState:
    y: float  # reference output (psi rad, or z m)
    y_dot: float
    y_ddot: float = 0.0


def wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def reference_step(s: RefState, target: float, dt: float, omega: float, rate_max: float,
                   angular: bool = False) -> RefState:
    """Advance the reference by dt towards target (semi-implicit Euler, rate clipped)."""
    err = wrap_pi(target - s.y) if angular else target - s.y
    acc = omega * omega * err - 2.0 * omega * s.y_dot
    y_dot = max(-rate_max, min(rate_max, s.y_dot + acc * dt))
    acc = (y_dot - s.y_dot) / dt if dt > 0 else 0.0
    y = s.y + y_dot * dt
    return RefState(wrap_pi(y) if angular else y, y_dot, acc)


def heading_desired(s: RefState) -> tuple[np.ndarray, np.ndarray]:
    """x_d = [v_d, r_d, psi_d] = [0, psi_dot, psi] and its derivative."""
    return np.array([0.0, s.y_dot, s.y]), np.array([0.0, s.y_ddot, s.y_dot])


def depth_desired(s: RefState, speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
    """x_d = [w_d, q_d, theta_d, z_d] with theta_d = -z_dot_d / u (z_dot = w - u theta, w_d = 0)."""
    u = max(speed_m_s, 0.3)
    theta_d = -s.y_dot / u
    q_d = -s.y_ddot / u
    return np.array([0.0, q_d, theta_d, s.y]), np.array([0.0, 0.0, q_d, s.y_dot])
