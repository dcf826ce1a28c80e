"""What the heading and depth laws are given of the vehicle's motion: the AHRS angles fused with the gyro
rates, the depth fused with its kinematic rate, and the DVL's sway and heave velocities smoothed.

The laws of eqs. (4)-(19) feed their states straight into the fins (u = -K x plus the sliding term), and
the super-twisting term of eq. (15b) multiplies |sigma|^(1/2) sgn(sigma), whose gain is unbounded at
sigma = 0: white noise on a measured state goes to the fins amplified. The AHRS's heading noise (0.5 deg
white, at 50 Hz) alone moves the commanded rudder by ~70 deg/s of total variation. A real autopilot does not
steer on raw samples: it fuses the rate gyros (quiet: 0.05 deg/s) with the angles (noisy, unbiased).

Complementary filters (second-order in the estimate's error, first-order in form), per angle a:

    a_hat' = a_dot(gyro) + k (a_meas - a_hat)                 (heading wrapped to +-pi)

(stepped as a prediction with the rate, then a correction by k dt of the error at the prediction)

with the Euler-angle rates of the measured body rates (Fossen 2011, eq. 2.29), psi_dot = (q sin phi +
r cos phi) / cos theta, theta_dot = q cos phi - r sin phi. The transfer from the true angle to the estimate
is 1 (no lag) when the gyro is right; the angle noise passes with the bandwidth k (its standard deviation
shrinks by sqrt(k dt / 2): 0.5 deg -> 0.035 deg at k = 0.5 /s, 50 Hz); a gyro bias b leaves b / k
(0.01 deg/s -> 0.02 deg). Depth likewise, with z_dot = -u sin theta + w cos theta cos phi (+ v sin phi
cos theta) from the speed through the water and the DVL's body velocities. The DVL's sway and heave speeds
(5 Hz, held between samples) go through a first-order low pass of time constant velocity_tau_s, and the
gyro's r and q (0.05 deg/s white: 14 deg/s of rudder total variation through the laws' rate gains) through
one of rate_tau_s. These are the lags added here; they are short against the sway, heave, yaw and pitch
time constants of the design models of eqs. (11)-(12) (seconds at cruise) and the laws' sliding-mode
bounds cover them (docs/architecture.md).

Pure: state in the object, time and measurements as arguments.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from geometry.angles import wrap_pi


@dataclass(frozen=True)
class MotionFilterParams:
    heading_gain_1_s: float  # k of the heading filter (1/s)
    pitch_gain_1_s: float
    depth_gain_1_s: float
    velocity_tau_s: float  # time constant of the sway / heave low pass (s); 0: no filtering
    rate_tau_s: float  # time constant of the yaw / pitch rate low pass (s); 0: no filtering
    max_step_s: float  # a longer gap between samples restarts the filter from the measurements


class MotionEstimate(NamedTuple):
    psi_rad: float
    theta_rad: float
    depth_m: float
    v_m_s: float
    w_m_s: float
    q_rad_s: float
    r_rad_s: float


def euler_yaw_rate(roll_rad: float, pitch_rad: float, q_rad_s: float, r_rad_s: float) -> float:
    """psi_dot from the body rates (Fossen 2011, eq. 2.29): (q sin phi + r cos phi) / cos theta, cos theta kept
    at least 1e-3 from zero."""
    ct = math.cos(pitch_rad)
    ct = ct if abs(ct) > 1e-3 else math.copysign(1e-3, ct)
    return (q_rad_s * math.sin(roll_rad) + r_rad_s * math.cos(roll_rad)) / ct


class MotionFilter:
    def __init__(self, params: MotionFilterParams) -> None:
        self.p = params
        self._t: float | None = None
        self._psi = self._theta = self._depth = self._v = self._w = self._q = self._r = 0.0

    def reset(self) -> None:
        self._t = None

    def heading_at(self, t: float, roll: float, q: float, r: float) -> float | None:
        """The heading estimate carried from the last update to t on this tick's body rates (the prediction of
        update, without its correction: no state changes); None before the first update or after a gap."""
        if self._t is None or not 0.0 <= t - self._t <= self.p.max_step_s:
            return None
        return wrap_pi(self._psi + (t - self._t) * euler_yaw_rate(roll, self._theta, q, r))

    def update(self, t: float, roll: float, pitch: float, yaw: float, q: float, r: float, depth_m: float,
               u_m_s: float, v_m_s: float, w_m_s: float) -> MotionEstimate:
        """One step with this tick's measurements (angles and rates of the AHRS, the depth, the body
        velocities relative to the water); returns the estimate at t."""
        p = self.p
        dt = 0.0 if self._t is None else t - self._t
        if self._t is None or not 0.0 <= dt <= p.max_step_s:
            self._t = t
            self._psi, self._theta, self._depth, self._v, self._w = yaw, pitch, depth_m, v_m_s, w_m_s
            self._q, self._r = q, r
            return MotionEstimate(yaw, pitch, depth_m, v_m_s, w_m_s, q, r)
        self._t = t
        cf, sf = math.cos(roll), math.sin(roll)
        ct, st = math.cos(self._theta), math.sin(self._theta)
        ct = ct if abs(ct) > 1e-3 else math.copysign(1e-3, ct)
        psi_dot = euler_yaw_rate(roll, self._theta, q, r)
        theta_dot = q * cf - r * sf
        z_dot = -u_m_s * st + v_m_s * sf * ct + w_m_s * cf * ct
        # predict with the rates, then correct towards the measurement (the error taken at the prediction,
        # so that a steady turn leaves no offset)
        psi = self._psi + dt * psi_dot
        theta = self._theta + dt * theta_dot
        z = self._depth + dt * z_dot
        e_psi = wrap_pi(yaw - psi)
        self._psi = wrap_pi(psi + dt * p.heading_gain_1_s * e_psi)
        self._theta = theta + dt * p.pitch_gain_1_s * (pitch - theta)
        self._depth = z + dt * p.depth_gain_1_s * (depth_m - z)
        a = dt / (p.velocity_tau_s + dt) if p.velocity_tau_s > 0.0 else 1.0
        self._v += a * (v_m_s - self._v)
        self._w += a * (w_m_s - self._w)
        a = dt / (p.rate_tau_s + dt) if p.rate_tau_s > 0.0 else 1.0
        self._q += a * (q - self._q)
        self._r += a * (r - self._r)
        return MotionEstimate(self._psi, self._theta, self._depth, self._v, self._w, self._q, self._r)
