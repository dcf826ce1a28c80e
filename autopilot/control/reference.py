"""Reference models that turn a heading or depth step into a smooth, feasible desired state x_d(t) with its
derivative x_d_dot, the "desired trajectory" of the paper's eq. (4) and the h^T x_d_dot term of eq. (7).

Second order, critically damped, rate limited, with a continuous acceleration:

    y_dot_cmd = r_max sat(omega (target - y) / r_max),   y_ddot = (y_dot_cmd - y_dot) / tau,  tau = 1 / (4 omega)

so the output rate never exceeds r_max (heading turn rate, or the vertical-speed limit in depth) and the
acceleration has no jumps (a jump would appear in q_d = -z_ddot_d / u and kick the fins). Small steps give
y'' + 4 omega y' + 4 omega^2 y = 4 omega^2 target: critically damped at 2 omega. Pure: state in, state out.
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
    """Advance the reference by dt towards target (semi-implicit Euler)."""
    err = wrap_pi(target - s.y) if angular else target - s.y
    rate_cmd = max(-rate_max, min(rate_max, omega * err))
    acc = (rate_cmd - s.y_dot) * 4.0 * omega
    y_dot = s.y_dot + acc * dt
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
