"""Fast, certified solver for the continuous algebraic Riccati equation (CARE).

The SDRE controller solves, at every control step, the CARE of eq. (18) of the paper

    A(x)^T P + P A(x) - P B(x) R^-1 B(x)^T P + Q = 0                       (18)

and applies the gain of eq. (19)

    K = R^-1 B^T P,   u = -K x.                                             (19)

A and B change only slightly between steps, so :class:`CareSolver` warm-starts a Newton-Kleinman
iteration from the previous solution (a few microseconds in the C kernel ``autopilot.control._care``)
and falls back to :func:`scipy.linalg.solve_continuous_are` only when there is no warm start yet or the
fast path cannot certify its answer.

Certification (no eigenvalues in the fast path): with Q > 0 every Newton-Kleinman iterate X solves a
Lyapunov equation A_k^T X + X A_k = -W with W > 0, so X > 0 (Cholesky succeeds) iff A_k = A - B K_k is
Hurwitz.  At the converged P the CARE reads (A - BK)^T P + P (A - BK) = -(Q + K^T R K) + E with E the
residual matrix, so P > 0 and ||E||_2 < lambda_min(Q) prove that A - B K is Hurwitz.  The fast answer is
accepted only if the kernel reports status 0 and its relative residual is below both ``residual_tol`` and
that bound.

Kernel status codes (C and numpy paths alike): 0 converged and certified, 1 not stabilising (bad warm
start), 2 singular Lyapunov system, 3 no convergence within ``max_iter``.

Environment: ``AUV_CARE_NO_KERNEL=1`` (any value other than empty/``0``) makes newly constructed solvers
use the numpy implementation of the same algorithm even if the C extension is built.

This module does no I/O.
"""
from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import scipy.linalg

from configs.kernels import load_kernel

# optional compiled kernel, built by setup.py (python setup.py build_ext --inplace); a build of another version
# of the C file is refused (configs.kernels)
_ckernel: Any = load_kernel("autopilot.control._care", "autopilot/control/_care.c", "AUV_CARE_NO_KERNEL")

__all__ = [
    "STATUS_OK",
    "STATUS_NOT_STABILISING",
    "STATUS_SINGULAR",
    "STATUS_NO_CONVERGENCE",
    "CareSolver",
    "is_stabilising",
    "kernel_available",
    "nk_solve_numpy",
    "solve_care_scipy",
]

STATUS_OK = 0
STATUS_NOT_STABILISING = 1
STATUS_SINGULAR = 2
STATUS_NO_CONVERGENCE = 3

_C_MAX_N = getattr(_ckernel, "MAX_N", 8)
_C_MAX_M = getattr(_ckernel, "MAX_M", 8)


def kernel_available() -> bool:
    """True if the compiled kernel ``autopilot.control._care`` could be imported."""
    return _ckernel is not None


def solve_care_scipy(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Stabilising solution P of the CARE (18) by SciPy's Schur method, symmetrised."""
    p: np.ndarray = scipy.linalg.solve_continuous_are(a, b, q, r)
    sym: np.ndarray = 0.5 * (p + p.T)
    return sym


def is_stabilising(a: np.ndarray, b: np.ndarray, k: np.ndarray) -> bool:
    """True if A - B K is Hurwitz (max real part of its eigenvalues < 0), via numpy eig.

    Used by the tests and the fallback path, never by the fast path.
    """
    ak = np.asarray(a, dtype=float) - np.asarray(b, dtype=float) @ np.asarray(k, dtype=float)
    if not np.all(np.isfinite(ak)):
        return False
    return bool(np.max(np.linalg.eigvals(ak).real) < 0.0)


def nk_solve_numpy(
    a: np.ndarray,
    b: np.ndarray,
    q: np.ndarray,
    rinv: np.ndarray,
    p: np.ndarray,
    max_iter: int = 8,
    tol: float = 1e-12,
    k: np.ndarray | None = None,
) -> tuple[int, int, float]:
    """Numpy twin of the C ``nk_solve``: same algorithm, status codes and in/out convention.

    Newton-Kleinman from the warm start ``p`` (modified in place, and only on status 0; so is the optional
    (m, n) output ``k``, which receives Rinv B^T P). Each Lyapunov
    equation A_k^T X + X A_k = -W is solved by the Kronecker-product linear system
    (I kron A_k^T + A_k^T kron I) vec(X) = -vec(W); each iterate is certified by np.linalg.cholesky.
    Returns (status, iterations, relative Riccati residual).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    rinv = np.asarray(rinv, dtype=np.float64)
    n = a.shape[0]
    if a.ndim != 2 or a.shape != (n, n) or q.shape != (n, n) or p.shape != (n, n):
        raise ValueError("A, Q and P must be square and of the same size")
    if b.ndim != 2 or b.shape[0] != n or rinv.shape != (b.shape[1], b.shape[1]):
        raise ValueError("B must be (n, m) and Rinv (m, m)")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.all(np.isfinite(p))):
        raise ValueError("non-finite input")
    x_prev = 0.5 * (p + p.T)
    eye = np.eye(n)
    qn = max(1.0, float(np.max(np.abs(q))))

    def residual(pp: np.ndarray) -> float:
        g = b.T @ pp
        res = a.T @ pp + pp @ a - g.T @ rinv @ g + q
        return float(np.max(np.abs(res))) / qn

    status = STATUS_NO_CONVERGENCE
    iterations = 0
    for it in range(1, max_iter + 1):
        iterations = it
        g = b.T @ x_prev
        gain = rinv @ g
        ak = a - b @ gain
        w = q + g.T @ gain
        lhs = np.kron(eye, ak.T) + np.kron(ak.T, eye)
        try:
            x = np.linalg.solve(lhs, -w.reshape(-1, order="F")).reshape((n, n), order="F")
        except np.linalg.LinAlgError:
            status = STATUS_SINGULAR
            break
        if not np.all(np.isfinite(x)):
            status = STATUS_SINGULAR
            break
        x = 0.5 * (x + x.T)
        try:
            np.linalg.cholesky(x)
        except np.linalg.LinAlgError:
            status = STATUS_NOT_STABILISING
            break
        diff = float(np.max(np.abs(x - x_prev)))
        xn = float(np.max(np.abs(x)))
        x_prev = x
        if diff <= tol * max(1.0, xn):
            status = STATUS_OK
            break
    if status == STATUS_OK:
        p[...] = x_prev
        if k is not None:
            k[...] = rinv @ (b.T @ x_prev)
        return status, iterations, residual(x_prev)
    return status, iterations, residual(0.5 * (p + p.T))


def _spd(x: object, name: str) -> np.ndarray:
    """Validate a symmetric positive-definite matrix; return it symmetrised, C-contiguous float64."""
    try:
        m = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real matrix: {exc}") from None
    if m.ndim != 2 or m.shape[0] != m.shape[1] or m.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty square matrix, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{name} must be finite")
    scale = max(1.0, float(np.max(np.abs(m))))
    if float(np.max(np.abs(m - m.T))) > 1e-10 * scale:
        raise ValueError(f"{name} must be symmetric")
    m = np.ascontiguousarray(0.5 * (m + m.T))
    try:
        np.linalg.cholesky(m)
    except np.linalg.LinAlgError:
        raise ValueError(f"{name} must be positive definite") from None
    return m


class CareSolver:
    """Warm-started, certified CARE solver for one (Q, R) pair and changing (A, B).

    ``solve(a, b)`` returns (P, K) with P the stabilising solution of eq. (18) and K = R^-1 B^T P
    (eq. (19)). Public counters: ``fast_solves``, ``fallback_solves``, ``last_path`` ("fast" or
    "scipy"; None before the first call), and for diagnostics ``last_status``, ``last_iterations``,
    ``last_residual`` of the last fast-path attempt (status -1: the kernel rejected the input).

    The compiled SDRE-HOSMC step (``_care.SdreKernel``, see sdre_hosmc.py) does this fast path itself on a
    solver it is given: it reads ``_warm``, works in place on ``_p`` and keeps the counters above as
    ``solve`` does, so ``_p`` must stay the same array (it is only ever written in place).
    """

    def __init__(
        self,
        q: np.ndarray,
        r: np.ndarray,
        *,
        max_iter: int = 8,
        tol: float = 1e-12,
        residual_tol: float = 1e-9,
        use_kernel: bool = True,
    ) -> None:
        self._q = _spd(q, "q")
        r_arr = np.asarray(r, dtype=np.float64)
        if r_arr.ndim == 0:
            r_arr = r_arr.reshape(1, 1)
        self._r = _spd(r_arr, "r")
        n = self._q.shape[0]
        m = self._r.shape[0]
        if int(max_iter) < 1:
            raise ValueError("max_iter must be >= 1")
        if not (tol >= 0.0 and math.isfinite(tol)):
            raise ValueError("tol must be finite and >= 0")
        if not (residual_tol > 0.0):
            raise ValueError("residual_tol must be > 0")
        self.n = n
        self.m = m
        self._max_iter = int(max_iter)
        self._tol = float(tol)
        self.residual_tol = float(residual_tol)

        rinv = scipy.linalg.cho_solve(scipy.linalg.cho_factor(self._r), np.eye(m))
        self._rinv = np.ascontiguousarray(0.5 * (rinv + rinv.T))

        # Certification bound: the kernel's residual is ||E||_max / max(1, ||Q||_max) and
        # ||E||_2 <= n ||E||_max, so residual < lambda_min(Q) / (n max(1, ||Q||_max)) keeps
        # Q + K^T R K - E positive definite, which with P > 0 proves A - B K Hurwitz. Half of it for margin.
        lam_min_q = float(np.linalg.eigvalsh(self._q)[0])
        q_max = max(1.0, float(np.max(np.abs(self._q))))
        self._res_limit = min(self.residual_tol, 0.5 * lam_min_q / (n * q_max))

        no_kernel = os.environ.get("AUV_CARE_NO_KERNEL", "").strip() not in ("", "0")
        self._use_c = bool(use_kernel) and not no_kernel and _ckernel is not None and n <= _C_MAX_N and m <= _C_MAX_M
        self._nk = _ckernel.nk_solve if self._use_c else nk_solve_numpy

        self._p = np.zeros((n, n))
        self._warm = False
        self.fast_solves = 0
        self.fallback_solves = 0
        self.last_path: str | None = None
        self.last_status: int | None = None
        self.last_iterations = 0
        self.last_residual = math.nan

    @property
    def kernel(self) -> str:
        """"c" if the compiled kernel is used for the fast path, else "numpy"."""
        return "c" if self._use_c else "numpy"

    @property
    def has_warm_start(self) -> bool:
        """True once a solution is available to warm-start the next call."""
        return self._warm

    @property
    def q(self) -> np.ndarray:
        return self._q.copy()

    @property
    def r(self) -> np.ndarray:
        return self._r.copy()

    def reset(self) -> None:
        """Forget the warm start (the next call goes through SciPy). Counters are kept."""
        self._warm = False

    def set_warm_start(self, p: np.ndarray) -> None:
        """Use ``p`` (n x n, symmetrised) as the warm start of the next call, e.g. a stored solution.

        Safe with any finite ``p``: a non-stabilising warm start is detected by the certification and the
        call falls back to SciPy.
        """
        p_arr = np.asarray(p, dtype=np.float64)
        if p_arr.shape != (self.n, self.n) or not np.all(np.isfinite(p_arr)):
            raise ValueError(f"warm start must be a finite ({self.n}, {self.n}) matrix, got shape {p_arr.shape}")
        np.copyto(self._p, 0.5 * (p_arr + p_arr.T))
        self._warm = True

    def solve(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (P, K): stabilising solution of eq. (18) for (A, B) and K = R^-1 B^T P (eq. (19)).

        Fast path: Newton-Kleinman warm-started from the previous P, accepted only if certified
        (status 0, residual small). Otherwise SciPy, verified by eigenvalues. The returned arrays are
        fresh (mutating them does not affect the warm start).
        """
        if self._warm:
            p = self._p  # in/out; both kernels write p and k only on status 0
            k = np.empty((self.m, self.n))
            try:
                status, iters, res = self._nk(a, b, self._q, self._rinv, p, self._max_iter, self._tol, k)
            except (TypeError, ValueError, BufferError):
                status, iters, res = self._retry_converted(a, b, p, k)
            self.last_status = status
            self.last_iterations = iters
            self.last_residual = res
            if status == 0 and res <= self._res_limit:
                self.fast_solves += 1
                self.last_path = "fast"
                return p.copy(), k
        return self._solve_fallback(a, b)

    def _retry_converted(
        self, a: np.ndarray, b: np.ndarray, p: np.ndarray, k: np.ndarray
    ) -> tuple[int, int, float]:
        """Second attempt with a and b converted to C-contiguous float64 (slow path only)."""
        try:
            a = np.ascontiguousarray(a, dtype=np.float64)
            b = np.ascontiguousarray(b, dtype=np.float64)
            return self._nk(a, b, self._q, self._rinv, p, self._max_iter, self._tol, k)
        except (TypeError, ValueError, BufferError):
            return -1, 0, math.nan

    def _solve_fallback(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._warm = False
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        if a.ndim != 2 or b.ndim != 2:
            raise ValueError(f"a must be (n, n) and b (n, m), got shapes {a.shape} and {b.shape}")
        try:
            p = solve_care_scipy(a, b, self._q, self._r)
        except np.linalg.LinAlgError as exc:  # e.g. (A, B) not stabilisable
            raise RuntimeError(f"CARE fallback: SciPy found no stabilising solution ({exc})") from exc
        k = self._rinv @ (b.T @ p)
        if not (np.all(np.isfinite(p)) and is_stabilising(a, b, k)):
            raise RuntimeError(
                "CARE fallback: SciPy's solution does not stabilise A - B K "
                "((A, B) not stabilisable or numerically ill-conditioned)"
            )
        np.copyto(self._p, p)
        self._warm = True
        self.fallback_solves += 1
        self.last_path = "scipy"
        return p.copy(), k
