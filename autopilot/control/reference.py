"""Reference models that turn a heading or depth step into a smooth, feasible desired state x_d(t) with its
derivative x_d_dot, the "desired trajectory" of the paper's eq. (4) and the h^T x_d_dot term of eq. (7).

Third order, rate limited, with a continuous acceleration (bounded jerk):

    y_dot_cmd = r_max sat(omega (target - y) / r_max)
    a_cmd     = 4 omega (y_dot_cmd - y_dot)
    y_dddot   = (a_cmd - y_ddot) / tau_a,    tau_a = 1 / (8 omega)

Small steps see poles at 2 omega (double) and 8 omega; the output rate stays within about r_max (turn rate,
or the vertical-speed limit in depth; the acceleration lag lets it overshoot by a few per cent) and the
acceleration never jumps, so q_d = -z_ddot_d / u and the heading reference's r_dot_d stay continuous and do
not kick the fins at a step. Pure: state in, state out.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.angles import wrap_pi


@dataclass(frozen=True)
class RefState:
    y: float  # reference output (psi rad, or z m)
    y_dot: float
    y_ddot: float = 0.0
    y_dddot: float = 0.0




def reference_step(s: RefState, target: float, dt: float, omega: float, rate_max: float,
                   angular: bool = False) -> RefState:
    """Advance the reference by dt towards target (semi-implicit Euler)."""
    return RefState(*reference_step_floats(s.y, s.y_dot, s.y_ddot, target, dt, omega, rate_max, angular))


def reference_step_floats(y: float, y_dot: float, y_ddot: float, target: float, dt: float, omega: float,
                          rate_max: float, angular: bool = False) -> tuple[float, float, float, float]:
    """reference_step on floats: (y, y_dot, y_ddot) of the state in, the next (y, y_dot, y_ddot, y_dddot) out."""
    err = wrap_pi(target - y) if angular else target - y
    rate_cmd = max(-rate_max, min(rate_max, omega * err))
    acc_cmd = (rate_cmd - y_dot) * 4.0 * omega
    jerk = (acc_cmd - y_ddot) * 8.0 * omega
    acc = y_ddot + jerk * dt
    y_dot = y_dot + acc * dt
    y = y + y_dot * dt
    return wrap_pi(y) if angular else y, y_dot, acc, jerk


def heading_desired(s: RefState, speed_m_s: float, min_speed_m_s: float,
                    turn_sway: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """x_d = [v_d, r_d, psi_d] = [k_r psi_dot + kappa psi_ddot / u, psi_dot, psi] and its derivative
    [0, psi_ddot, psi_dot], u = max(speed, min_speed).

    turn_sway = (k_r, kappa) of DesignModel.turn_sway: the sway that the design model carries in the reference's
    turn (quasi-steady, so its derivative is 0 and x_d_dot - A x_d lies in B's range: the feed-forward of eq. (7)
    and of SDRE-HOSMC is then the model's turning rudder). With (0, 0), the paper's v_d = 0, a turn's sway is a
    tracking error: at 1 m/s a 1 deg/s turn takes 4.6 deg of rudder, and the feed-forward gave 0.5 deg of it
    (the rest came from the feedback, 2-4 deg behind the reference)."""
    k_r, kappa = turn_sway
    v_d = k_r * s.y_dot + kappa * s.y_ddot / max(speed_m_s, min_speed_m_s) if (k_r != 0.0 or kappa != 0.0) else 0.0
    return np.array([v_d, s.y_dot, s.y]), np.array([0.0, s.y_ddot, s.y_dot])


def depth_desired(s: RefState, speed_m_s: float, min_speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
    """x_d = [w_d, q_d, theta_d, z_d] with theta_d = -z_dot_d / u (z_dot = w - u theta, w_d = 0), and its
    derivative (speed taken as constant over the step; floored at min_speed_m_s)."""
    u = max(speed_m_s, min_speed_m_s)
    theta_d = -s.y_dot / u
    q_d = -s.y_ddot / u
    return np.array([0.0, q_d, theta_d, s.y]), np.array([0.0, -s.y_dddot / u, q_d, s.y_dot])
