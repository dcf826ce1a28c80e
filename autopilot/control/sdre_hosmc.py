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

update() is the reference implementation. update_floats() is the same step on plain floats, done by the compiled
kernel autopilot.control._care.SdreKernel when it is built (bit for bit the same numbers), else by update().
"""
from __future__ import annotations

import functools
import math
from fractions import Fraction
from operator import mul as _mul
from typing import Any

import numpy as np

from autopilot.control.base import LawOutput, LawState, elapsed
from autopilot.control.design_model import DesignModel, Subsystem, _sinc
from autopilot.control.hosmc import _anti_windup, super_twisting_step
from autopilot.control.riccati import CareSolver, _ckernel, solve_care_scipy
from geometry.angles import wrap_pi


def _fma(x: float, y: float, z: float) -> float:
    """x * y + z rounded once (exact rational arithmetic; int / int is correctly rounded)."""
    r = Fraction(x) * Fraction(y) + Fraction(z)
    return r.numerator / r.denominator


@functools.cache
def numpy_products_as_kernel() -> bool:
    """True if numpy computes the SDC model's small products here as SdreKernel does: M @ F (2x2 by 2x2 and by
    2x3) as C[i][j] = fma(M[i][1], F[1][j], M[i][0] F[0][j]) and M @ v as y[i] = fma(M[i][0], v[0], M[i][1] v[1])
    (OpenBLAS's kernels on x86-64 with FMA). Probed once on seeded values, many of which round differently
    with and without the fused operation; if numpy's BLAS sums otherwise, the compiled step stays off (it
    would not be bit for bit update())."""
    rng = np.random.default_rng(20240601)
    informative = 0
    for _ in range(64):
        m = rng.normal(size=(2, 2)) * rng.uniform(0.1, 1e3)
        f = rng.normal(size=(2, 3)) * rng.uniform(1e-2, 1e2)
        ml, fl = m.tolist(), f.tolist()
        for got, cols in ((m @ f, 3), (m @ np.ascontiguousarray(f[:, :2]), 2)):
            for i in range(2):
                for j in range(cols):
                    want = _fma(ml[i][1], fl[1][j], ml[i][0] * fl[0][j])
                    if float(got[i, j]) != want:
                        return False
                    informative += want != ml[i][0] * fl[0][j] + ml[i][1] * fl[1][j]
        v = np.ascontiguousarray(f[:, 0])
        y = m @ v
        for i in range(2):
            if float(y[i]) != _fma(ml[i][0], fl[0][0], ml[i][1] * fl[1][0]):
                return False
    return informative > 0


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
        self._a[2, 1] = 1.0  # psi_dot = r, theta_dot = q (the rest of A_a that does not depend on x: zero)
        self._b = np.zeros((n + 1, 1))
        self._kernel: Any = self._make_kernel()
        self._gain_steps = 0
        self.last_gain = np.zeros(n + 1)
        self.held_solves = 0  # steps whose CARE had no certified solution: the last one held (_held_solution)
        self._design: tuple[np.ndarray, np.ndarray] | None = None  # the min-speed linear design, made if needed

    def _make_kernel(self) -> Any:
        """The compiled step (autopilot.control._care.SdreKernel) if the CARE solver uses the C kernel (so not
        with AUV_CARE_NO_KERNEL) and the built module has it. It copies the model, weights and gains and works
        on this law's solver object (see the C file): do not replace self.solver or change the gains later."""
        s = self.solver
        if s.kernel != "c" or not hasattr(_ckernel, "SdreKernel") or s.m != 1 or not numpy_products_as_kernel():
            return None
        c = self.model._c
        depth = self.model.subsystem is Subsystem.DEPTH
        return _ckernel.SdreKernel(
            s, depth, c.m_inv.ravel().tolist(), c.lin.ravel().tolist(),
            c.const.ravel().tolist(), c.fin.tolist(), c.quad.tolist(), s.q.ravel().tolist(), float(s._rinv[0, 0]),
            s._max_iter, s._tol, s._res_limit, self.k1, self.k2, self.fin_max, self.min_speed,
            None if depth else self.model.turn_sway())

    @property
    def compiled(self) -> bool:
        """True if update_floats (and Steering) run the compiled kernel, with update() as its fallback."""
        return self._kernel is not None

    @property
    def kernel(self) -> Any:
        """The compiled kernel (SdreKernel) or None."""
        return self._kernel

    @property
    def last_gain(self) -> np.ndarray:
        """K of eq. (19) of the last update, (n + 1,)."""
        k = self._kernel
        if k is not None and k.steps != self._gain_steps:  # the kernel has stepped since: its gain is the last
            self._last_gain, self._gain_steps = np.array(k.gain), k.steps
        return self._last_gain

    @last_gain.setter
    def last_gain(self, gain: np.ndarray) -> None:
        self._last_gain = gain
        self._gain_steps = 0 if self._kernel is None else self._kernel.steps

    def initial_state(self) -> LawState:
        return LawState()

    def _held_solution(self) -> tuple[np.ndarray, np.ndarray]:
        """(P, K) for a step whose CARE has no certified stabilising solution (SciPy's fails the eigenvalue
        check: e.g. surfacing from rest, the depth model at a few tenths of a metre per second with B ~ u^2
        tiny and a large depth error): the last certified solution (the solver keeps it in _p; the gain of
        that step), or before any, the design at the linear model (x = 0) at min_speed. Counted in
        held_solves; the next step tries again (SciPy, since the failure dropped the warm start)."""
        self.held_solves += 1
        s = self.solver
        if s.fast_solves + s.fallback_solves > 0:
            return s._p.copy(), np.asarray(self.last_gain, dtype=float).reshape(1, -1).copy()
        if self._design is None:
            a, b, _, _ = self._augmented([0.0] * self.model.n, self.min_speed)
            p = solve_care_scipy(a.copy(), b.copy(), s.q, s.r)
            self._design = (p, s._rinv @ (b.T @ p))
        return self._design[0].copy(), self._design[1].copy()

    def augmented(self, x: np.ndarray, speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
        """A_a(x), B_a(x): the SDC model at max(speed, min_speed) with the output integrator appended."""
        a, b, _, _ = self._augmented(np.asarray(x, dtype=float).tolist(), max(speed_m_s, self.min_speed))
        return a.copy(), b.copy()

    def _augmented(self, x: list[float], u: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A_a, B_a written into the law's own arrays (the entries that do not depend on x stay as set up; the
        CARE solver reads them and keeps no reference), and rows 0-1 of A (2 x n_dyn) and of B (2,)."""
        a_dyn, b_dyn = self.model.sdc_rows(x, u)
        a, b = self._a, self._b
        a[:2, :a_dyn.shape[1]] = a_dyn
        if self.model.subsystem is Subsystem.DEPTH:
            th = x[2]
            a[3, 0] = math.cos(th)
            a[3, 2] = -u * _sinc(th)
        b[:2, 0] = b_dyn
        return a, b, a_dyn, b_dyn

    def update(self, state: LawState, t_s: float, x: np.ndarray, x_d: np.ndarray, speed_m_s: float,
               x_d_dot: np.ndarray | None = None) -> tuple[LawOutput, LawState]:
        # on Python floats: the matrices are small, and numpy's per-call cost was most of the law's time; the
        # numbers are those of the array form up to the summation order of the dot products (1e-15 relative)
        dt = elapsed(state, t_s)
        model = self.model
        n = model.n
        xs = np.asarray(x, dtype=float).tolist()
        xds = np.asarray(x_d, dtype=float).tolist()
        e = [xs[i] - xds[i] for i in range(n)]
        if model.subsystem is Subsystem.HEADING:
            e[2] = wrap_pi(e[2])
        xa = e + [state.e_int]
        a, b, a_dyn, b_dyn = self._augmented(xs, max(speed_m_s, self.min_speed))
        try:
            p, k = self.solver.solve(a, b)
        except RuntimeError:  # no certified stabilising solution at this state: hold the last one
            p, k = self._held_solution()
        kr = k[0]
        self.last_gain = kr.copy()
        kl = kr.tolist()
        b0, b1 = b_dyn.tolist()
        pb = [r0 * b0 + r1 * b1 for r0, r1, *_ in p.tolist()]  # P B_a (only B_a's first two entries are non-zero)
        u_eq = -sum(map(_mul, kl, xa))
        if x_d_dot is not None:
            xdd = np.asarray(x_d_dot, dtype=float).tolist()
            a0, a1 = a_dyn.tolist()
            r0 = xdd[0] - sum(map(_mul, a0, xds))
            r1 = xdd[1] - sum(map(_mul, a1, xds))
            u_eq += (b0 * r0 + b1 * r1) / (b0 * b0 + b1 * b1)  # B^+ (x_d_dot - A x_d)
        sigma = sum(map(_mul, pb, xa)) / (b0 * pb[0] + b1 * pb[1])
        v, nu_next = super_twisting_step(sigma, state.nu, dt, self.k1, self.k2)
        total = u_eq + v
        fin = min(max(total, -self.fin_max), self.fin_max)
        nu_next = _anti_windup(state.nu, nu_next, total, 1.0, self.fin_max)
        y_err = e[model.output]
        e_int = state.e_int + y_err * dt
        push = -kl[-1] * y_err  # sign of the change the integrator asks of the fin
        if abs(total) >= self.fin_max and push * total > 0.0:
            e_int = state.e_int
        return LawOutput(fin, sigma, u_eq, v), LawState(t_s=t_s, nu=nu_next, e_int=e_int, fin_rad=fin)

    def update_floats(self, t_s: float, t_prev: float | None, nu: float, e_int: float, speed_m_s: float,
                      *xs: float) -> tuple[float, float, float, float, float, float]:
        """update() on plain floats: the state (t_s, nu, e_int) of LawState and the n entries of x, of x_d and
        (optional) of x_d_dot, flattened. Returns (fin, sigma, u_eq, u_sw, nu_next, e_int_next): LawOutput, then
        the next state's integrators. The compiled kernel computes exactly what update() computes; update()
        itself runs when the kernel is not built, when the solver has no warm start (cold start: SciPy) and
        when the kernel's warm-started solve is not certified (the kernel then changes nothing; update()
        repeats the attempt and falls back to SciPy, with the solver's usual bookkeeping)."""
        if self._kernel is not None:
            r: tuple[float, float, float, float, float, float] | None = self._kernel.step(
                t_s, t_prev, nu, e_int, speed_m_s, *xs)
            if r is not None:
                return r
        n = self.model.n
        out, st = self.update(LawState(t_s=t_prev, nu=nu, e_int=e_int), t_s, np.array(xs[:n]),
                              np.array(xs[n:2 * n]), speed_m_s, np.array(xs[2 * n:]) if len(xs) > 2 * n else None)
        return out.fin_rad, out.sigma, out.u_eq_rad, out.u_sw_rad, st.nu, st.e_int
