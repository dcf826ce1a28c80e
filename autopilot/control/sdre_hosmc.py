"""SDRE-HOSMC: optimal sliding mode control through the state-dependent Riccati equation (eqs. 16-19)
with a super-twisting term for robustness.

How the two are combined, exactly, at every control step:
1. Error state with integral action: x_a = [x - x_d, integral of (y - y_d)], y the output (psi or z).
2. SDC model at the measured state and speed: A(x), B(x) of DesignModel.sdc (speed dependence, the
   sin(theta)/theta restoring and depth-rate terms, |v| v cross-flow drag), augmented with the integrator.
3. The CARE (18) for (A_a(x), B_a(x), Q, R) is solved (warm-started Newton-Kleinman, see riccati.py);
   the optimal equivalent control is u_eq = u_ff - K x_a with K = R^-1 B^T P (eq. 19) and the feedforward
   u_ff = B^+ (x_d_dot - A x_d) that makes the reference trajectory a solution of the SDC model.
4. The optimal sliding surface is the normalised switching function of that solution,
   sigma = B_a^T P x_a / (B_a^T P B_a): it is zero exactly where the optimal control vanishes, and its
   control gain is one (sigma_dot = ... + u), so the HOSMC gains are in fin radians.
5. u = u_eq + v, v = -k1 |sigma|^(1/2) sgn(sigma) + nu, nu_dot = -k2 sgn(sigma) (super-twisting): the
   continuous 2-sliding term rejects the matched part of the model error and the disturbance that the
   optimal part does not see.
Anti-windup: the output integrator and nu are held while the fin is saturated in the direction they push.
"""
from __future__ import annotations

import numpy as np

from autopilot.control.base import LawOutput, LawState, elapsed, tracking_error
from autopilot.control.design_model import DesignModel
from autopilot.control.hosmc import _anti_windup, super_twisting_step
from autopilot.control.riccati import CareSolver


class SdreHosmc:
    """SDRE-HOSMC of one subsystem. Explicit state: LawState (integrators); the Riccati warm start kept by
    the solver is only a cache (its answers equal a cold solve to 1e-8)."""

    name = "sdre_hosmc"

    def __init__(self, model: DesignModel, q_diag: tuple[float, ...], r: float, k1: float, k2: float,
                 fin_max_rad: float, min_speed_m_s: float) -> None:
        self.model = model
        n = model.n
        if len(q_diag) != n + 1:
            raise ValueError(f"{model.subsystem.value}: q needs {n + 1} weights (states and the integral)")
        self.solver = CareSolver(np.diag(q_diag), np.array([[r]]))
        self.k1 = k1
        self.k2 = k2
        self.fin_max = fin_max_rad
        self.min_speed = min_speed_m_s
        self._a = np.zeros((n + 1, n + 1))
        self._a[n, model.output] = 1.0
        self._b = np.zeros((n + 1, 1))
        self.last_gain = np.zeros(n + 1)

    def initial_state(self) -> LawState:
        return LawState()

    def augmented(self, x: np.ndarray, speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
        """A_a(x), B_a(x): the SDC model at max(speed, min_speed) with the output integrator appended."""
        a, b = self.model.sdc(x, max(speed_m_s, self.min_speed))
        n = self.model.n
        self._a[:n, :n] = a
        self._b[:n] = b
        return self._a.copy(), self._b.copy()

    def update(self, state: LawState, t_s: float, x: np.ndarray, x_d: np.ndarray, speed_m_s: float,
               x_d_dot: np.ndarray | None = None) -> tuple[LawOutput, LawState]:
        dt = elapsed(state, t_s)
        e = tracking_error(self.model.subsystem, x, x_d)
        xa = np.append(e, state.e_int)
        a, b = self.augmented(np.asarray(x, dtype=float), speed_m_s)
        p, k = self.solver.solve(a, b)
        self.last_gain = k[0].copy()
        pb = p @ b[:, 0]
        u_eq = -float(k[0] @ xa)
        if x_d_dot is not None:
            bb = b[: self.model.n, 0]
            resid = np.asarray(x_d_dot, dtype=float) - a[: self.model.n, : self.model.n] @ np.asarray(x_d, dtype=float)
            u_eq += float(bb @ resid) / float(bb @ bb)
        sigma = float(pb @ xa) / float(b[:, 0] @ pb)
        v, nu_next = super_twisting_step(sigma, state.nu, dt, self.k1, self.k2)
        total = u_eq + v
        fin = float(np.clip(total, -self.fin_max, self.fin_max))
        nu_next = _anti_windup(state.nu, nu_next, total, 1.0, self.fin_max)
        y_err = e[self.model.output]
        e_int = state.e_int + y_err * dt
        push = -k[0, -1] * y_err  # sign of the change the integrator asks of the fin
        if abs(total) >= self.fin_max and push * total > 0.0:
            e_int = state.e_int
        return LawOutput(fin, sigma, u_eq, v), LawState(t_s=t_s, nu=nu_next, e_int=e_int, fin_rad=fin)
