"""Least-squares trilateration of the horizontal position from slant ranges to beacons at known 3-D positions,
given the vehicle's depth (from pressure). Pure numpy, no I/O.

Model: range_i = sqrt((n - bn_i)^2 + (e - be_i)^2 + (depth - bd_i)^2) + noise_i, noise_i ~ N(0, sigma_i^2);
the unknown is p = (n, e).

Start (closed form, linearised): squaring, |p - b_i|^2 = s_i with s_i = range_i^2 - (depth - bd_i)^2 (the
squared horizontal range; it may come out slightly negative for a beacon almost straight below, which the
algebra tolerates). Subtracting the mean of the equations removes |p|^2:
    -2 (b_i - mean b)^T p = (s_i - mean s) - (|b_i|^2 - mean |b|^2),
an overdetermined linear system solved by least squares. Beacons (nearly) on a line make it rank deficient
(the position is then ambiguous by a mirror image): reported as a failure ("degenerate geometry").

Refinement: Gauss-Newton on the slant ranges, weighted by 1 / sigma_i^2, with the Jacobian
d range_i / d p = (p - b_i)_h^T / range_hat_i, step halving if the cost rises. Covariance: (J^T W J)^-1,
scaled by the a-posteriori variance factor chi2 / dof when that exceeds 1 (conservative for the EKF's start).

Outliers (the LBL channel has 5 % gross, always long, multipath errors of 20-700 m): Baarda's data snooping
test on the standardised residuals w_i = (r_i / sigma_i) / sqrt(1 - h_ii) (h_ii: the leverage, the diagonal
of the weighted hat matrix), which are N(0, 1) for a consistent set. When max |w_i| > w_max the set is
inconsistent, and it is repaired by leave-one-out: every subset without one range is fitted from its own
linear start, and the subset with the lowest chi2 that passes the w-test itself (so it still needs one
redundant range: 2 unknowns, >= 3 ranges, >= 3 distinct beacons) is kept; with max_outliers > 1 this repeats
greedily on the best subset. Why leave-one-out rather than removing the largest w: one gross error in a least
squares fit smears over every residual (with 4 ranges the largest w is often not the bad one), while the
leave-one-out fits are each clean or clearly bad; with the handful of ranges of one or two ping cycles it
costs a few dozen tiny fits. With exactly 3 ranges (one redundant) an outlier is detected (all |w_i| are
equal, the residuals being fully correlated) but cannot be identified: the fit is reported as failed, and
the caller waits for more ranges.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["TrilaterationResult", "trilaterate"]


@dataclass(frozen=True)
class TrilaterationResult:
    """ok: a consistent fit was found (position and covariance are meaningful). residuals: measured minus
    fitted slant range for every input range, NaN for invalid inputs (computed at the final position, so the
    excluded outliers show their gross error). used: the ranges kept in the fit; outliers: indices excluded
    by the outlier test. w_max: the largest |standardised residual| of the kept ranges (0 without redundancy)."""

    ok: bool
    position: np.ndarray  # (2,) north, east (NaN when no fit at all)
    covariance: np.ndarray  # (2, 2)
    residuals: np.ndarray  # (n,)
    used: np.ndarray  # (n,) bool
    outliers: tuple[int, ...]
    chi2: float
    dof: int
    w_max: float
    iterations: int
    reason: str = ""

    @property
    def sigma_m(self) -> float:
        """sqrt of the largest eigenvalue of the covariance."""
        if not np.all(np.isfinite(self.covariance)):
            return math.inf
        return float(math.sqrt(max(0.0, float(np.linalg.eigvalsh(self.covariance)[-1]))))


@dataclass
class _Fit:
    p: np.ndarray
    cov: np.ndarray
    r: np.ndarray
    w: np.ndarray
    chi2: float
    dof: int
    iters: int
    ok: bool
    reason: str = ""

    @property
    def w_max(self) -> float:
        return float(np.max(np.abs(self.w))) if self.w.size else 0.0


def _failed(n: int, reason: str) -> _Fit:
    return _Fit(np.full(2, np.nan), np.full((2, 2), np.inf), np.full(n, np.nan), np.zeros(n), math.inf, n - 2, 0,
                False, reason)


def _linear_start(b: np.ndarray, s: np.ndarray) -> np.ndarray | None:
    """Mean-subtracted linear least squares for p from |p - b_i|^2 = s_i; None when rank deficient."""
    bm = b.mean(axis=0)
    a = -2.0 * (b - bm)
    q = np.einsum("ij,ij->i", b, b)
    y = (s - s.mean()) - (q - q.mean())
    sv = np.linalg.svd(a, compute_uv=False)
    if sv.size < 2 or sv[0] <= 0.0 or sv[1] / sv[0] < 1e-6:
        return None
    p, *_ = np.linalg.lstsq(a, y, rcond=None)
    return p


def _fit(rho: np.ndarray, bh: np.ndarray, dz2: np.ndarray, sig: np.ndarray, max_iter: int, tol: float,
         start: np.ndarray | None, scale_cov: bool = True) -> _Fit:
    n = rho.size
    bad = _failed(n, "")
    if n < 3:
        bad.reason = "fewer than 3 ranges"
        return bad
    p = start if start is not None else _linear_start(bh, rho * rho - dz2)
    if p is None:
        bad.reason = "degenerate geometry (beacons on a line)"
        return bad
    wts = 1.0 / sig

    def evaluate(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        d = p - bh
        rh = np.sqrt(np.einsum("ij,ij->i", d, d) + dz2)
        rh = np.maximum(rh, 1e-6)
        r = rho - rh
        return r, d / rh[:, None], float(np.sum((r * wts) ** 2))

    r, jac, cost = evaluate(p)
    iters = 0
    for iters in range(1, max_iter + 1):  # noqa: B007 (the count after the loop is the result)
        a = jac * wts[:, None]
        try:
            step = np.linalg.lstsq(a, r * wts, rcond=None)[0]
        except np.linalg.LinAlgError:
            break
        lam = 1.0
        while True:
            p_new = p + lam * step
            r_new, jac_new, cost_new = evaluate(p_new)
            if cost_new <= cost * (1.0 + 1e-12) or lam < 1e-3:
                break
            lam *= 0.5
        p, r, jac, cost = p_new, r_new, jac_new, cost_new
        if float(np.hypot(*(lam * step))) < tol:
            break
    a = jac * wts[:, None]
    ata = a.T @ a
    try:
        cov = np.linalg.inv(ata)
    except np.linalg.LinAlgError:
        bad.reason = "singular normal matrix"
        return bad
    if not np.all(np.isfinite(cov)) or np.linalg.eigvalsh(ata)[0] <= 1e-12 * max(1.0, float(np.trace(ata))):
        bad.reason = "singular normal matrix"
        return bad
    dof = n - 2
    h = np.einsum("ij,jk,ik->i", a, cov, a)  # leverages: diag(A (A^T A)^-1 A^T)
    one_minus_h = 1.0 - h
    w = np.where(one_minus_h > 1e-9, (r * wts) / np.sqrt(np.maximum(one_minus_h, 1e-18)), 0.0)
    if dof > 0 and scale_cov:
        cov = cov * max(1.0, cost / dof)
    return _Fit(p, cov, r, w, cost, dof, iters, True)


def trilaterate(
    ranges_m: Sequence[float] | np.ndarray,
    beacons_ned: Sequence[Sequence[float]] | np.ndarray,
    depth_m: float,
    sigma_m: float | Sequence[float] | np.ndarray = 0.5,
    *,
    beacon_ids: Sequence[object] | None = None,
    w_max: float = 4.0,
    max_outliers: int = 1,
    max_iter: int = 15,
    tol_m: float = 1e-4,
    initial: Sequence[float] | None = None,
    scale_covariance: bool = True,
) -> TrilaterationResult:
    """Horizontal position (north, east) from n >= 3 slant ranges to beacons at beacons_ned (n, 3), the
    vehicle at depth_m. sigma_m: one sigma for all ranges or one per range. beacon_ids: which ranges come
    from the same beacon (default: the beacon position), so that ">= 3 distinct beacons" can be required of
    every fit. Ranges or beacons that are not finite, and ranges <= 0, are left out (used = False, residual
    NaN). scale_covariance: multiply the covariance by chi2 / dof when that exceeds 1 (else the a-priori
(J^T W J)^-1). Never raises on bad data: a failure returns ok=False with a reason."""
    rho_all = np.asarray(ranges_m, dtype=float).reshape(-1)
    b_all = np.asarray(beacons_ned, dtype=float).reshape(-1, 3)
    n_all = rho_all.size
    if b_all.shape[0] != n_all:
        raise ValueError(f"{n_all} ranges but {b_all.shape[0]} beacon positions")
    sig_all = np.broadcast_to(np.asarray(sigma_m, dtype=float), (n_all,)).astype(float)
    ids = list(beacon_ids) if beacon_ids is not None else [tuple(b) for b in np.round(b_all, 3).tolist()]
    if len(ids) != n_all:
        raise ValueError(f"{n_all} ranges but {len(ids)} beacon ids")
    depth = float(depth_m)
    valid = (np.isfinite(rho_all) & (rho_all > 0.0) & np.all(np.isfinite(b_all), axis=1)
             & np.isfinite(sig_all) & (sig_all > 0.0))
    nan2 = np.full(2, np.nan)

    def result(fit: _Fit | None, idx: np.ndarray, outliers: tuple[int, ...], reason: str) -> TrilaterationResult:
        used = np.zeros(n_all, dtype=bool)
        residuals = np.full(n_all, np.nan)
        if fit is None or not np.all(np.isfinite(fit.p)):
            return TrilaterationResult(False, nan2.copy(), np.full((2, 2), np.inf), residuals, used, outliers,
                                       math.inf, max(0, idx.size - 2), 0.0, 0 if fit is None else fit.iters,
                                       reason or (fit.reason if fit is not None else ""))
        vi = np.flatnonzero(valid)
        d = fit.p - b_all[vi, :2]
        residuals[vi] = rho_all[vi] - np.sqrt(np.einsum("ij,ij->i", d, d) + (depth - b_all[vi, 2]) ** 2)
        ok = not reason
        if ok:
            used[idx] = True
        return TrilaterationResult(ok, fit.p.copy(), fit.cov.copy(), residuals, used, outliers, fit.chi2, fit.dof,
                                   fit.w_max, fit.iters, reason)

    if not math.isfinite(depth):
        return result(None, np.flatnonzero(valid), (), "vehicle depth is not finite")
    start = None if initial is None else np.asarray(initial, dtype=float).reshape(2)
    if start is not None and not np.all(np.isfinite(start)):
        start = None

    def distinct(idx: np.ndarray) -> int:
        return len({ids[i] for i in idx})

    def fit_idx(idx: np.ndarray, use_start: bool = True) -> _Fit:
        if distinct(idx) < 3:
            return _failed(idx.size, "fewer than 3 distinct beacons")
        b = b_all[idx]
        return _fit(rho_all[idx], b[:, :2], (depth - b[:, 2]) ** 2, sig_all[idx], max_iter, tol_m,
                    start if use_start else None, scale_covariance)

    idx = np.flatnonzero(valid)
    if distinct(idx) < 3:
        return result(None, idx, (), "fewer than 3 distinct beacons with valid ranges")
    fit = fit_idx(idx)
    if not fit.ok:
        return result(fit, idx, (), fit.reason)
    removed: list[int] = []
    while fit.w_max > w_max:
        if len(removed) >= max_outliers:
            return result(fit, idx, tuple(removed), f"inconsistent ranges (|w| = {fit.w_max:.1f} > {w_max})")
        candidates = []
        for j in range(idx.size):
            sub = np.delete(idx, j)
            if sub.size < 3 or distinct(sub) < 3:
                continue
            f = fit_idx(sub, use_start=False)  # its own linear start: the full fit's is spoilt by the outlier
            if f.ok and f.dof >= 1:
                candidates.append((f.chi2, j, f))
        if not candidates:
            return result(fit, idx, tuple(removed),
                          f"inconsistent ranges (|w| = {fit.w_max:.1f} > {w_max}) and no redundancy to find the "
                          "outlier")
        candidates.sort(key=lambda c: c[0])
        _, j, fit = candidates[0]
        removed.append(int(idx[j]))
        idx = np.delete(idx, j)
    return result(fit, idx, tuple(removed), "")
