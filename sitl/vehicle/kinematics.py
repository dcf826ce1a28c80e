"""Euler-angle kinematics of eq. (1): eta_dot = J(eta) nu (Fossen 2011, eqs. 2.18 and 2.29)."""
from __future__ import annotations

import math

import numpy as np


def rotation_body_to_ned(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_nb(Theta): body-fixed to NED rotation (zyx convention)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """T(Theta): body rates (p, q, r) to Euler-angle rates; singular at theta = +-90 deg."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])
