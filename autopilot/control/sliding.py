"""Sliding-surface design of Healey & Lienard (paper, eqs. 4-7) and the switching functions of eqs. 8-10.

For x_dot = A x + b u: pole placement gives k with eig(A - b k^T) = {0, p_2, ..., p_n}; the surface vector
h is the eigenvector of A_c^T for the zero eigenvalue, so h^T A_c = 0 and sigma_dot = h^T b u_sw + h^T f
(the paper calls h "the right eigenvector of the closed loop"; it is the left one, h^T A_c = 0).
h is scaled so its entry on the output (psi or z) is 1, so sigma carries the output's unit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.base import LawState, SpeedScheduled
from autopilot.control.design_model import DesignModel


@dataclass(frozen=True)
class Surface:
    k: np.ndarray  # (n,) state feedback of u_eq = -k^T x (eq. 5)
    h: np.ndarray  # (n,) sliding surface sigma = h^T (x - x_d) (eq. 4)
    hb: float  # h^T b, the control gain of sigma_dot


def design_surface(a: np.ndarray, b: np.ndarray, poles: tuple[float, ...], output: int) -> Surface:
    """Pole placement with one closed-loop pole at 0 and the surface normal from the left null vector."""
    pole_array = np.asarray(poles, dtype=float)
    if np.count_nonzero(pole_array == 0.0) != 1:
        raise ValueError("exactly one of the poles must be 0 (the sliding direction)")
    import scipy.signal  # here: importing it costs about a second, and only the design needs it

    k = scipy.signal.place_poles(a, b, pole_array).gain_matrix[0]
    ac = a - b @ k[None, :]
    w, vl = np.linalg.eig(ac.T)
    h = np.real(vl[:, np.argmin(np.abs(w))])
    if abs(h[output]) < 1e-12:
        raise ValueError("the surface does not involve the output; choose other poles")
    h = h / h[output]
    return Surface(k=k, h=h, hb=float(h @ b[:, 0]))


def switch_sign(s: float, phi: float) -> float:
    """sgn(sigma), eq. (8)."""
    return math.copysign(1.0, s) if s != 0.0 else 0.0


def switch_sat(s: float, phi: float) -> float:
    """sat(sigma / Phi), eq. (9): linear inside the boundary layer."""
    return max(-1.0, min(1.0, s / phi))


def switch_tanh(s: float, phi: float) -> float:
    """tanh(sigma / Phi), eq. (10)."""
    return math.tanh(s / phi)


SWITCHES = {"sign": switch_sign, "sat": switch_sat, "tanh": switch_tanh}


class ScheduledSurfaceLaw:
    """Shared part of the laws on the Healey & Lienard surface: the speed-scheduled design (k, h) of one
    subsystem and the fin limit. Subclasses add their switching term."""

    def __init__(self, model: DesignModel, poles: tuple[float, ...], fin_max_rad: float, min_speed_m_s: float,
                 speed_bin_m_s: float) -> None:
        self.model = model
        self.poles = tuple(poles)
        self.fin_max = fin_max_rad
        self._designs: SpeedScheduled[Surface] = SpeedScheduled(model, min_speed_m_s, speed_bin_m_s)

    def surface(self, speed_m_s: float) -> Surface:
        return self._designs.get(speed_m_s, lambda a, b: design_surface(a, b, self.poles, self.model.output))

    def initial_state(self) -> LawState:
        return LawState()
