"""The autopilot's navigation filter: an EKF over the horizontal position and the water current, corrected by
LBL slant ranges, DVL ground velocity and (near the dock) USBL-derived position fixes. Pure: time and every
measurement are arguments, nothing is read from the clock or the wire; numpy only.

State x = [north, east, current_north, current_east] (m, m/s), covariance P (4 x 4).

Prediction (`predict(t, heading_rad, water_speed_m_s)`): the vehicle moves through the water at the given
speed along the AHRS heading, and the water moves with the current:

    p' = v_w(heading, speed) + c,   c' = white noise (random walk),   v_w = speed (cos heading, sin heading).

The velocity over the interval is the mean of the previous and the new water velocity (trapezoid) plus the
current; F = [[I, dt I], [0, I]]; Q = diag(q_p dt I, q_c^2 dt I) with q_p = position_noise_m2_s (a white
velocity error: water-speed model error, sideslip in turns, heading noise) and q_c = current_walk_m_s_sqrt_s.
The water speed comes from the caller: the propeller map u = k n (k = the vehicle file's prop_advance_k_m,
n the measured, else the commanded, propeller speed in rad/s; `water_speed_from_rpm`) is the straight-run
speed; what it misses in turns and the sideslip end up in q_p and, where persistent, in the current estimate.
A constant heading bias of the AHRS acts like a current across the track and is absorbed by the current
state as well (0.3 deg at 1.5 m/s = 8 mm/s).

Ranges (`update_range`): the one-way range c TWTT / 2 is, to first order, the slant range at the midpoint
t_m = (t_ping + t_rx) / 2 of the two-way travel (it is the mean of the outgoing and return legs). The
position is carried back from the filter time t to t_m along the estimated ground velocity:
p_m = p - (v_w + c)(t - t_m), so h(x) = |[p_m - b_h, depth - b_d]| and H = [u^T, -(t - t_m) u^T],
u = (p_m - b_h) / h. R = max(sigma, range_sigma_floor_m)^2 + beacon_position_sigma_m^2
+ (sound_speed_rel_sigma * range)^2 (the published beacon position's error - the dock's nodes drift by up to
1 m in the simulator while their published positions stay at the mean pose - and a sound-speed error
proportional to the range). This is the plain Kalman R, not DUNE's conservative max(10 + 0.001 r^2, H P H^T)
(which inflates R whenever the filter is uncertain and so weakens the gate); the gate is DUNE's test in its
Kalman form: reject when d^2 = y^2 / (H P H^T + R) > range_gate (default 6.63, chi-square 99 % for 1 dof;
DUNE uses 6). If the message carries the sound speed it was converted with, the range is rescaled to the
navigator's sound_speed_m_s. Measurements that are not plausible (NaN/inf anywhere, range <= 0 or beyond
max_range_m, reception before the ping, a travel time longer than 2 max_range / c + 1 s, or older than
max_range_age_s) are rejected without raising; every rejection is counted by reason.

Initialisation: until the filter is initialised, the position part of the state is dead reckoning from an
arbitrary origin (the current part is already estimated from the DVL). Every range is buffered with the
dead-reckoned position at its midpoint time; once the buffer holds ranges from >= 3 distinct beacons within
init_window_s, they are trilaterated (autopilot.nav.trilateration, robust to one outlier) for the position
NOW: each beacon is shifted by the dead-reckoned motion from that range's midpoint to now, so ranges of two
ping cycles combine while the vehicle moves. The covariance is the fit's, inflated by the dead reckoning's
uncertainty over the span of the ranges used. Before that, `initialised` is False. A USBL position fix also
initialises the filter.

Re-initialisation: a filter that is confidently wrong (started from a position prior far in its tail, or
diverged) rejects the ranges that would correct it, while ranges to beacons along its error's normal still
pass; it never recovers by itself. So when, within reinit_window_s, at least reinit_min_rejected ranges failed
the gate and more failed than passed, every range of that window (accepted or not; not an earlier fit's
outliers) is trilaterated (up to reinit_max_outliers dropped) and, if the fit is good (>= 4 ranges kept,
sigma <= init_max_sigma_m) and disagrees with the filter (d^2 of the difference over P + C_fit above
reinit_gate, 95 % rather than the fix gate's 99.9 %: the rejections already say the filter is wrong, and its
P is the confidence it should not have), the position is reset to it (counted in `reinits`); a fit that
agrees with the filter leaves it alone (the rejections were outliers). The ranges are combined by the motion
between their midpoints and now, taken from the filter's position less every correction the ranges and fixes
have made (what the dead reckoning alone moved), so that a correction between two ranges is not mistaken for
motion.

DVL: a valid sample (NED ground velocity) measures v_w + c, R = (sigma_dvl^2 + water_velocity_sigma_m_s^2) I,
gated at dvl_gate (2 dof); after dvl_reset_count samples in a row fail the gate (the current, or the speed
map, changed beyond the model: say a stalled propeller) the current's covariance is reset to its initial
sigma so that it is learnt afresh (counted in current_resets). Invalid samples (NaN) are refused and counted.

Health (`health()`): position sigma (sqrt of the largest eigenvalue of the position covariance), accepted
ranges per second over health_window_s, time since the last accepted range, counts; `lost()` is the
failsafe's predicate.
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from autopilot.nav.trilateration import TrilaterationResult, trilaterate

__all__ = ["EkfParams", "RangeResult", "NavHealth", "LblEkf", "water_speed_from_rpm", "body_to_ned"]

_TWO_PI = 2.0 * math.pi
_EPS = 2.0 ** -53  # LAPACK's dlamch("E"), relative machine precision
_EPS2 = _EPS * _EPS
_SQRT2 = math.sqrt(2.0)


def _eigvalsh2_max(a: float, b: float, c: float) -> float:
    """The largest eigenvalue of the symmetric [[a, b], [b, c]] exactly as np.linalg.eigvalsh(m)[-1] computes it
    (LAPACK dsyevd -> dsterf -> dlae2 on the lower triangle, the same operations in the same order), without
    numpy's call overhead; NaN, infinity, zero and values LAPACK would rescale go to numpy itself.
    tests/test_navigation.py checks it bit for bit against numpy."""
    if not 1e-100 < abs(a) + abs(b) + abs(c) < 1e100:
        return float(np.linalg.eigvalsh(np.array([[a, b], [b, c]]))[-1])
    if abs(b) <= (math.sqrt(abs(a)) * math.sqrt(abs(c))) * _EPS:  # dsterf's split test: diagonal
        return max(a, c)
    e2 = b * b
    if abs(c) < abs(a):  # dsterf goes QR from the bottom: dlae2(c, |b|, a)
        x, z = c, a
    else:  # QL from the top: dlae2(a, |b|, c)
        x, z = a, c
    if abs(e2) <= _EPS2 * abs(x * z):
        return max(a, c)
    rte = math.sqrt(e2)
    sm = x + z
    adf = abs(x - z)
    ab = abs(rte + rte)
    if adf > ab:
        rt = adf * math.sqrt(1.0 + (ab / adf) * (ab / adf))
    elif adf < ab:
        rt = ab * math.sqrt(1.0 + (adf / ab) * (adf / ab))
    else:
        rt = ab * _SQRT2
    acmx, acmn = (x, z) if abs(x) > abs(z) else (z, x)
    if sm < 0.0:
        rt1 = 0.5 * (sm - rt)
        rt2 = (acmx / rt1) * acmn - (rte / rt1) * rte
    elif sm > 0.0:
        rt1 = 0.5 * (sm + rt)
        rt2 = (acmx / rt1) * acmn - (rte / rt1) * rte
    else:
        rt1, rt2 = 0.5 * rt, -0.5 * rt
    return max(rt1, rt2)


def water_speed_from_rpm(rpm: float, advance_k_m: float) -> float:
    """Straight-run speed through the water from the propeller speed: u = k n, n in rad/s (the vehicle
    file's prop_advance_k_m is k)."""
    return float(advance_k_m) * float(rpm) * _TWO_PI / 60.0


def rpm_for_water_speed(speed_m_s: float, advance_k_m: float) -> float:
    """Inverse of water_speed_from_rpm: the propeller speed (rpm) of a straight-run speed."""
    return float(speed_m_s) / float(advance_k_m) * 60.0 / _TWO_PI


def body_to_ned(v_body: Sequence[float] | np.ndarray, roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Rotate a body-frame vector (x forward, y starboard, z down) into NED with the ZYX Euler angles: use it
    to turn the DVL's body velocity over ground into the NED ground velocity that `update_dvl` takes."""
    cf, sf = math.cos(roll_rad), math.sin(roll_rad)
    ct, st = math.cos(pitch_rad), math.sin(pitch_rad)
    cp, sp = math.cos(yaw_rad), math.sin(yaw_rad)
    r = np.array([
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ])
    return r @ np.asarray(v_body, dtype=float).reshape(3)


@dataclass(frozen=True)
class EkfParams:
    """Tuning of the filter (configs/navigation.toml via configs.navigation.load_navigation().ekf; the defaults
    are the shipped file's values)."""

    # process model
    position_noise_m2_s: float = 0.02
    current_walk_m_s_sqrt_s: float = 0.002
    initial_current_sigma_m_s: float = 0.3
    # LBL ranges
    sound_speed_m_s: float = 1500.0
    sound_speed_rel_sigma: float = 0.0007
    beacon_position_sigma_m: float = 0.5
    range_sigma_floor_m: float = 0.3
    range_gate: float = 6.63
    max_range_m: float = 4000.0
    max_range_age_s: float = 10.0
    # DVL
    dvl_sigma_m_s: float = 0.02
    water_velocity_sigma_m_s: float = 0.04
    dvl_gate: float = 13.8
    dvl_reset_count: int = 25
    # position fixes (USBL)
    position_gate: float = 13.8
    # initialisation by trilateration
    init_window_s: float = 4.0
    init_w_max: float = 4.0
    init_max_outliers: int = 1
    init_max_sigma_m: float = 10.0
    reinit_window_s: float = 10.0
    reinit_min_rejected: int = 4
    reinit_max_outliers: int = 2
    reinit_gate: float = 5.99
    # health
    health_window_s: float = 10.0
    max_silence_s: float = 30.0
    max_sigma_m: float = 10.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"EkfParams.{f.name} must be a finite number >= 0, got {v!r}")
        for name in ("init_max_outliers", "reinit_min_rejected", "reinit_max_outliers", "dvl_reset_count"):
            if not isinstance(getattr(self, name), int):
                raise ValueError(f"EkfParams.{name} must be an integer")
        for name in ("sound_speed_m_s", "range_gate", "dvl_gate", "position_gate", "init_window_s",
                     "health_window_s", "max_range_m", "max_range_age_s", "init_w_max", "range_sigma_floor_m",
                     "reinit_window_s", "reinit_gate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"EkfParams.{name} must be > 0")


@dataclass(frozen=True)
class RangeResult:
    """Outcome of one range. accepted: used to correct the state (or in the initialising fit). reason:
    "ok", "init" (used by the initialising trilateration), "pending" (buffered before initialisation),
    "gate", "invalid", "stale", "init_outlier", "reinit"."""

    accepted: bool
    reason: str
    innovation_m: float = math.nan
    d2: float = math.nan  # normalised innovation squared y^2 / S


@dataclass(frozen=True)
class NavHealth:
    initialised: bool
    position_sigma_m: float  # sqrt of the largest eigenvalue of the position covariance (inf before init)
    current_sigma_m_s: float
    accepted_range_rate_hz: float  # accepted ranges per second over the health window
    time_since_range_s: float  # since the last accepted range (inf if none)
    ranges_accepted: int
    ranges_rejected: int  # every rejection: gated, invalid, stale, init outliers
    rejected_by_reason: dict[str, int]
    dvl_accepted: int
    dvl_rejected: int
    fixes_accepted: int
    fixes_rejected: int
    reinits: int
    current_resets: int  # current covariance resets (dvl_reset_count gated DVL samples in a row)
    input_faults: int  # predict() calls with a non-finite heading or speed, or time going backwards


@dataclass
class _Buffered:
    key: object
    range_m: float
    sigma_m: float
    beacon: np.ndarray  # (3,)
    depth_m: float
    t_mid: float
    m_mid: np.ndarray  # (2,) the dead-reckoned position at t_mid: the filter's less the corrections so far
    rx_time_s: float
    used: bool = False  # accepted by the filter or consumed by a fit
    gated: bool = False  # counted as a gate rejection
    outlier: bool = False  # dropped by a fit


class LblEkf:
    """The navigation EKF. Call `predict` every tick (it also advances the filter's time), then the updates
    for the measurements that arrived in the tick."""

    def __init__(self, params: EkfParams | None = None, **overrides: Any) -> None:
        if params is None:
            params = EkfParams(**overrides)
        elif overrides:
            params = EkfParams(**{**{f.name: getattr(params, f.name) for f in fields(params)}, **overrides})
        self.params = params
        self.x = np.zeros(4)
        s2 = params.initial_current_sigma_m_s ** 2
        self.P = np.diag([0.0, 0.0, s2, s2])
        self.t: float | None = None
        self.initialised = False
        self._vw = np.zeros(2)  # water velocity from the latest predict
        self._have_vw = False
        self._heading = 0.0
        self._speed = 0.0
        self._buffer: deque[_Buffered] = deque(maxlen=64)
        self._accepted_times: deque[float] = deque()
        self.last_range_time_s: float | None = None
        self.last_fix_time_s: float | None = None
        self.ranges_accepted = 0
        self.ranges_rejected = 0
        self.rejected_by_reason: dict[str, int] = {}
        self.dvl_accepted = 0
        self.dvl_rejected = 0
        self.fixes_accepted = 0
        self.fixes_rejected = 0
        self.reinits = 0
        self.current_resets = 0
        self._dvl_consecutive_rejected = 0
        self.input_faults = 0
        self._gate_log: deque[tuple[float, bool]] = deque()  # (reception time, passed) of gated ranges
        self._corr = np.zeros(2)  # sum of the position corrections by ranges, fixes and (re)initialisations
        self.range_seq = 0  # number of update_range calls; recent_ranges holds the latest ones
        self.recent_ranges: deque = deque(maxlen=256)
        self.last_fit: TrilaterationResult | None = None

    # ------------------------------------------------------------------------------------------ views

    @property
    def position(self) -> np.ndarray:
        """(north, east) m; meaningful only when initialised."""
        return self.x[:2].copy()

    @property
    def current(self) -> np.ndarray:
        return self.x[2:].copy()

    @property
    def water_velocity(self) -> np.ndarray:
        return self._vw.copy()

    @property
    def ground_velocity(self) -> np.ndarray:
        """Water velocity along the heading plus the estimated current (m/s, NED)."""
        return self._vw + self.x[2:]

    @property
    def covariance(self) -> np.ndarray:
        return self.P.copy()

    def position_sigma(self) -> float:
        if not self.initialised:
            return math.inf
        item = self.P.item  # P is 4 x 4: flat 0, 4, 5 are [0, 0], [1, 0], [1, 1]
        return math.sqrt(max(0.0, _eigvalsh2_max(item(0), item(4), item(5))))

    # ------------------------------------------------------------------------------------------ predict

    def predict(self, t: float, heading_rad: float, water_speed_m_s: float) -> None:
        """Advance to time t with the vehicle moving at water_speed_m_s along heading_rad (AHRS yaw) plus the
        current. Non-finite inputs hold the previous ones (counted); a time before the filter's is ignored."""
        t = float(t)
        if not math.isfinite(t):
            self.input_faults += 1
            return
        if math.isfinite(heading_rad):
            self._heading = float(heading_rad)
        else:
            self.input_faults += 1
        if math.isfinite(water_speed_m_s):
            self._speed = float(water_speed_m_s)
        else:
            self.input_faults += 1
        # element by element on Python floats: the same IEEE operations, in the same order, as the array form
        # (vw = speed [cos, sin]; x[:2] += (vw_mean + x[2:]) dt; P <- F P F^T + Q), without ~20 small numpy calls
        sp = self._speed
        vn, ve = sp * math.cos(self._heading), sp * math.sin(self._heading)
        vw_new = np.array((vn, ve))
        if self.t is None:
            self.t, self._vw, self._have_vw = t, vw_new, True
            return
        dt = t - self.t
        if dt < 0.0:
            self.input_faults += 1
            return
        if self._have_vw:
            v0, v1 = self._vw.tolist()
            mn, me = 0.5 * (v0 + vn), 0.5 * (v1 + ve)
        else:
            mn, me = vn, ve
        self._vw, self._have_vw = vw_new, True
        self.t = t
        if dt == 0.0:
            return
        x, P, p = self.x, self.P, self.params
        x0, x1, x2, x3 = x.tolist()
        x[0] = x0 + (mn + x2) * dt
        x[1] = x1 + (me + x3) * dt
        # P <- F P F^T + Q with F = [[I, dt I], [0, I]], written out on the blocks:
        # P_pp += dt (P_pc + P_cp) + dt^2 P_cc, P_pc = P_cp^T = P_pc + dt P_cc, diagonal + Q
        (p00, p01, p02, p03), (p10, p11, p12, p13), (p20, p21, p22, p23), (p30, p31, p32, p33) = P.tolist()
        dd = dt * dt
        a02, a03, a12, a13 = p02 + dt * p22, p03 + dt * p23, p12 + dt * p32, p13 + dt * p33
        qp = p.position_noise_m2_s * dt
        qc = p.current_walk_m_s_sqrt_s ** 2 * dt
        P[:] = ((p00 + (dt * (p02 + p20) + dd * p22) + qp, p01 + (dt * (p03 + p21) + dd * p23), a02, a03),
                (p10 + (dt * (p12 + p30) + dd * p32), p11 + (dt * (p13 + p31) + dd * p33) + qp, a12, a13),
                (a02, a12, p22 + qc, p23),
                (a03, a13, p32, p33 + qc))

    # ------------------------------------------------------------------------------------------ updates

    def _reject(self, reason: str) -> None:
        self.ranges_rejected += 1
        self.rejected_by_reason[reason] = self.rejected_by_reason.get(reason, 0) + 1

    def _accept_range(self, t: float) -> None:
        self.ranges_accepted += 1
        self.last_range_time_s = t
        acc = self._accepted_times
        acc.append(t)
        while acc and acc[0] < t - self.params.health_window_s:
            acc.popleft()

    def _log_gate(self, t: float, passed: bool) -> tuple[int, int]:
        """Record one gate outcome; (passed, failed) within reinit_window_s before t."""
        log = self._gate_log
        log.append((t, passed))
        while log and log[0][0] < t - self.params.reinit_window_s:
            log.popleft()
        n_pass = sum(1 for _, ok in log if ok)
        return n_pass, len(log) - n_pass

    def _kalman(self, h: np.ndarray, y: np.ndarray, r: np.ndarray, *, correction: bool = False) -> None:
        """Joseph-form update with H (m, 4), innovation y (m,), R (m, m). correction: a position measurement
        (range, fix), whose position change is added to the corrections (not motion, for the dead reckoning)."""
        P = self.P
        s = h @ P @ h.T + r
        k = np.linalg.solve(s, h @ P).T  # P H^T S^-1 (S symmetric)
        dx = k @ y
        self.x += dx
        if correction:
            self._corr += dx[:2]
        a = np.eye(4) - k @ h
        P = a @ P @ a.T + k @ r @ k.T
        self.P = 0.5 * (P + P.T)

    def update_range(self, range_m: float, sigma_m: float, beacon_ned: Sequence[float], vehicle_depth_m: float,
                     ping_time_s: float, rx_time_s: float, *, beacon_id: object = None,
                     sound_speed_m_s: float | None = None) -> RangeResult:
        """One LBL reply (see _update_range); every outcome is also appended to `recent_ranges` as
        (range_seq, rx_time_s, beacon_id, RangeResult), a read-only record for logging."""
        res = self._update_range(range_m, sigma_m, beacon_ned, vehicle_depth_m, ping_time_s, rx_time_s,
                                 beacon_id=beacon_id, sound_speed_m_s=sound_speed_m_s)
        self.range_seq += 1
        self.recent_ranges.append((self.range_seq, rx_time_s, beacon_id, res))
        return res

    def _update_range(
        self,
        range_m: float,
        sigma_m: float,
        beacon_ned: Sequence[float],
        vehicle_depth_m: float,
        ping_time_s: float,
        rx_time_s: float,
        *,
        beacon_id: object = None,
        sound_speed_m_s: float | None = None,
    ) -> RangeResult:
        """One LBL reply: the one-way slant range (c TWTT / 2) to the beacon at beacon_ned (its published
        position), the vehicle at vehicle_depth_m, pinged at ping_time_s and received at rx_time_s. Returns
        what happened; never raises on bad data."""
        p = self.params
        try:
            rng = float(range_m)
            b = np.asarray(beacon_ned, dtype=float).reshape(3)
            depth, tp, tr = float(vehicle_depth_m), float(ping_time_s), float(rx_time_s)
            sig = float(sigma_m) if sigma_m is not None else math.nan
            c_msg = float(sound_speed_m_s) if sound_speed_m_s is not None else math.nan
        except (TypeError, ValueError):
            self._reject("invalid")
            return RangeResult(False, "invalid")
        if not (math.isfinite(rng) and rng > 0.0 and rng <= p.max_range_m and np.all(np.isfinite(b))
                and math.isfinite(depth) and math.isfinite(tp) and math.isfinite(tr) and tr >= tp - 1e-6
                and tr - tp <= 2.0 * p.max_range_m / p.sound_speed_m_s + 1.0):
            self._reject("invalid")
            return RangeResult(False, "invalid")
        if math.isfinite(c_msg) and c_msg > 0.0:
            rng *= p.sound_speed_m_s / c_msg
        if not (math.isfinite(sig) and sig > 0.0):
            sig = p.range_sigma_floor_m
        sig = max(sig, p.range_sigma_floor_m)
        if self.t is None:
            self.t = tr
        t_mid = 0.5 * (tp + tr)
        back = self.t - t_mid
        if back > p.max_range_age_s or back < -p.max_range_age_s:
            self._reject("stale")
            return RangeResult(False, "stale")
        key = beacon_id if beacon_id is not None else tuple(np.round(b, 2))
        v = self._vw + self.x[2:]
        p_mid = self.x[:2] - v * back
        self._buffer.append(_Buffered(key, rng, sig, b, depth, t_mid, (self.x[:2] - self._corr) - v * back, tr))
        self._prune(self.t)
        if not self.initialised:
            return self._try_init(tr, self._buffer[-1])

        d = p_mid - b[:2]
        dz = depth - b[2]
        rhat = math.sqrt(float(d @ d) + dz * dz)
        if rhat < 1e-6:
            self._reject("invalid")
            return RangeResult(False, "invalid")
        u = d / rhat
        h = np.array([[u[0], u[1], -back * u[0], -back * u[1]]])
        r = sig * sig + p.beacon_position_sigma_m ** 2 + (p.sound_speed_rel_sigma * rng) ** 2
        y = rng - rhat
        s = float((h @ self.P @ h.T)[0, 0]) + r
        d2 = y * y / s
        if d2 > p.range_gate:
            self._reject("gate")
            self._buffer[-1].gated = True
            n_pass, n_fail = self._log_gate(tr, False)
            if n_fail >= p.reinit_min_rejected and n_fail > n_pass:
                used = self._reinit(tr, self._buffer[-1])
                if used is not None:
                    return RangeResult(used, "reinit", y, d2)
            return RangeResult(False, "gate", y, d2)
        self._kalman(h, np.array([y]), np.array([[r]]), correction=True)
        self._buffer[-1].used = True
        self._accept_range(tr)
        self._log_gate(tr, True)
        return RangeResult(True, "ok", y, d2)

    def update_dvl(self, velocity_ned: Sequence[float] | np.ndarray, sigma_m_s: float | None = None) -> bool:
        """A valid DVL ground velocity in NED (north, east[, down]) m/s, e.g. body_to_ned(DVL body velocity,
        AHRS attitude): it measures the water velocity plus the current, so it observes the current.
        sigma_m_s: the DVL's figure of merit (default dvl_sigma_m_s). NaN or implausible values (> 10 m/s)
        are rejected and counted, as are values failing the 2-dof gate. Returns whether it was used."""
        p = self.params
        try:
            v = np.asarray(velocity_ned, dtype=float).reshape(-1)[:2]
            sig = float(sigma_m_s) if sigma_m_s is not None else math.nan
        except (TypeError, ValueError):
            self.dvl_rejected += 1
            return False
        if v.size != 2 or not np.all(np.isfinite(v)) or float(np.hypot(*v)) > 10.0 or not self._have_vw:
            self.dvl_rejected += 1
            return False
        if not (math.isfinite(sig) and sig > 0.0):
            sig = p.dvl_sigma_m_s
        h = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
        r = (sig * sig + p.water_velocity_sigma_m_s ** 2) * np.eye(2)
        y = v - (self._vw + self.x[2:])
        s = self.P[2:, 2:] + r
        d2 = float(y @ np.linalg.solve(s, y))
        if d2 > p.dvl_gate:
            self.dvl_rejected += 1
            self._dvl_consecutive_rejected += 1
            if p.dvl_reset_count > 0 and self._dvl_consecutive_rejected >= p.dvl_reset_count:
                # the current (or the speed map) has changed beyond the model: learn the current afresh
                s2 = p.initial_current_sigma_m_s ** 2
                self.P[2:, 2:] = s2 * np.eye(2)
                self.P[:2, 2:] = 0.0
                self.P[2:, :2] = 0.0
                self.current_resets += 1
                self._dvl_consecutive_rejected = 0
            return False
        self._kalman(h, y, r)
        self.dvl_accepted += 1
        self._dvl_consecutive_rejected = 0
        return True

    def update_position(self, ned: Sequence[float] | np.ndarray, cov: Sequence[Sequence[float]] | np.ndarray,
                        time_s: float | None = None) -> bool:
        """A position fix (e.g. from the USBL via DockEstimator.vehicle_from_usbl): ned (2 or 3 entries; the
        horizontal part is used) with its covariance (2x2 or 3x3), valid at time_s (default: the filter's
        time; an older fix is compared with the position carried back to its time). Gated with position_gate
        (2 dof); initialises the filter if it is not yet. Never raises on bad data."""
        p = self.params
        try:
            z = np.asarray(ned, dtype=float).reshape(-1)[:2]
            c = np.asarray(cov, dtype=float)
            c = c.reshape(int(round(math.sqrt(c.size))), -1)[:2, :2]
            ts = float(time_s) if time_s is not None else math.nan
        except (TypeError, ValueError):
            self.fixes_rejected += 1
            return False
        if (z.size != 2 or c.shape != (2, 2) or not np.all(np.isfinite(z)) or not np.all(np.isfinite(c))
                or c[0, 0] <= 0.0 or c[1, 1] <= 0.0 or np.linalg.det(c) <= 0.0):
            self.fixes_rejected += 1
            return False
        c = 0.5 * (c + c.T)
        if self.t is None:
            self.t = ts if math.isfinite(ts) else 0.0
        back = self.t - ts if math.isfinite(ts) else 0.0
        if abs(back) > p.max_range_age_s:
            self.fixes_rejected += 1
            return False
        v = self._vw + self.x[2:]
        if not self.initialised:
            self._set_position(z + v * back, c + back * back * self.P[2:, 2:])
            self.fixes_accepted += 1
            self.last_fix_time_s = self.t
            return True
        h = np.hstack([np.eye(2), -back * np.eye(2)])
        y = z - (self.x[:2] - v * back)
        s = h @ self.P @ h.T + c
        d2 = float(y @ np.linalg.solve(s, y))
        if d2 > p.position_gate:
            self.fixes_rejected += 1
            return False
        self._kalman(h, y, c, correction=True)
        self.fixes_accepted += 1
        self.last_fix_time_s = self.t
        return True

    # ------------------------------------------------------------------------------------------ init

    def _prune(self, t: float) -> None:
        horizon = max(self.params.init_window_s, self.params.reinit_window_s, 1.0) + self.params.max_range_age_s
        buf = self._buffer
        while buf and buf[0].t_mid < t - horizon:
            buf.popleft()

    def _set_position(self, pos: np.ndarray, cov: np.ndarray) -> None:
        self._corr += pos - self.x[:2]
        self.x[:2] = pos
        self.P[:2, :2] = cov
        self.P[:2, 2:] = 0.0
        self.P[2:, :2] = 0.0
        self.initialised = True

    def _fit_window(self, reinit: bool = False) -> tuple[TrilaterationResult | None, list[_Buffered], float]:
        """Trilaterate the buffered ranges for the position now. For the start: the ranges of init_window_s
        not yet used; for a re-initialisation: every range of reinit_window_s but an earlier fit's outliers."""
        p = self.params
        t_now = self.t
        assert t_now is not None  # ranges are buffered by update_range, which sets the filter's time
        if reinit:
            entries = [e for e in self._buffer if e.t_mid >= t_now - p.reinit_window_s and not e.outlier]
        else:
            entries = [e for e in self._buffer if e.t_mid >= t_now - p.init_window_s and not e.used]
        if len({e.key for e in entries}) < 3:
            return None, entries, 0.0
        now = self.x[:2] - self._corr
        # each beacon shifted by the dead-reckoned motion from the range's midpoint to now
        beacons = np.array([np.r_[e.beacon[:2] + (now - e.m_mid), e.beacon[2]] for e in entries])
        # one depth for the fit: each range's own vertical offset is kept by adjusting the beacon depth
        depth = entries[-1].depth_m
        beacons[:, 2] += depth - np.array([e.depth_m for e in entries])
        sigmas = np.sqrt(np.array([e.sigma_m for e in entries]) ** 2 + p.beacon_position_sigma_m ** 2)
        fit = trilaterate([e.range_m for e in entries], beacons, depth, sigmas, beacon_ids=[e.key for e in entries],
                          w_max=p.init_w_max, max_outliers=p.reinit_max_outliers if reinit else p.init_max_outliers)
        span = t_now - min(e.t_mid for e in entries)
        return fit, entries, span

    def _fit_covariance(self, fit: TrilaterationResult, span: float) -> np.ndarray:
        """The fit's covariance inflated by the dead reckoning's uncertainty over the span of its ranges."""
        p = self.params
        return fit.covariance + (p.position_noise_m2_s * span) * np.eye(2) + span * span * self.P[2:, 2:]

    def _adopt_fit(self, fit: TrilaterationResult, entries: list[_Buffered], span: float, t_rx: float) -> None:
        self._set_position(fit.position, self._fit_covariance(fit, span))
        self.last_fit = fit
        for i, e in enumerate(entries):
            if fit.used[i]:
                if e.gated:  # re-initialisation: a range the gate refused is the fit's now (gated: never used)
                    self.ranges_rejected -= 1
                    self.rejected_by_reason["gate"] -= 1
                    e.gated = False
                if not e.used:  # accepted ranges were counted when they passed the gate
                    self._accept_range(t_rx)
                e.used = True
            elif i in fit.outliers:
                if not e.gated and not e.used:
                    self._reject("init_outlier")
                e.used = e.outlier = True

    def _try_init(self, t_rx: float, new: _Buffered) -> RangeResult:
        fit, entries, span = self._fit_window()
        if fit is None or not fit.ok or fit.sigma_m > self.params.init_max_sigma_m:
            return RangeResult(False, "pending")
        self._adopt_fit(fit, entries, span, t_rx)
        i = next((k for k, e in enumerate(entries) if e is new), None)
        if i is None:  # the new range was outside the window: it waits for a later fit
            return RangeResult(False, "pending")
        used = bool(fit.used[i])
        return RangeResult(used, "init" if used else "init_outlier", float(fit.residuals[i]), math.nan)

    def _reinit(self, t_rx: float, new: _Buffered) -> bool | None:
        """Re-trilaterate the window: None if there is no good fit or it agrees with the filter, else (the
        position reset to the fit) whether the new range is in it."""
        p = self.params
        fit, entries, span = self._fit_window(reinit=True)
        if (fit is None or not fit.ok or fit.sigma_m > p.init_max_sigma_m or int(np.count_nonzero(fit.used)) < 4):
            return None
        diff = fit.position - self.x[:2]
        d2 = float(diff @ np.linalg.solve(self.P[:2, :2] + self._fit_covariance(fit, span), diff))
        if d2 <= p.reinit_gate:
            return None
        self._adopt_fit(fit, entries, span, t_rx)
        self.reinits += 1
        self._gate_log.clear()
        i = next((k for k, e in enumerate(entries) if e is new), None)
        return i is not None and bool(fit.used[i])

    # ------------------------------------------------------------------------------------------ health

    def health(self, t: float | None = None) -> NavHealth:
        """The navigation's health at time t (default: the filter's time)."""
        now = self.t if t is None else float(t)
        p = self.params
        acc = self._accepted_times
        if now is not None:
            while acc and acc[0] < now - p.health_window_s:
                acc.popleft()
        rate = sum(1 for a in acc if now is None or a <= now) / p.health_window_s
        since = math.inf if self.last_range_time_s is None or now is None else max(0.0, now - self.last_range_time_s)
        return NavHealth(
            initialised=self.initialised,
            position_sigma_m=self.position_sigma(),
            current_sigma_m_s=float(math.sqrt(max(0.0, _eigvalsh2_max(float(self.P[2, 2]), float(self.P[3, 2]),
                                                                     float(self.P[3, 3]))))),
            accepted_range_rate_hz=rate,
            time_since_range_s=since,
            ranges_accepted=self.ranges_accepted,
            ranges_rejected=self.ranges_rejected,
            rejected_by_reason=dict(self.rejected_by_reason),
            dvl_accepted=self.dvl_accepted,
            dvl_rejected=self.dvl_rejected,
            fixes_accepted=self.fixes_accepted,
            fixes_rejected=self.fixes_rejected,
            reinits=self.reinits,
            current_resets=self.current_resets,
            input_faults=self.input_faults,
        )

    def failsafe_inputs(self, t: float) -> tuple[bool, float, float]:
        """(initialised, time since the last accepted range or fix, position sigma) at time t: what the
        failsafes read of health(t) every tick, the same numbers, without building the whole NavHealth (the
        window of accepted range times is pruned as health does, so it stays bounded)."""
        acc, old = self._accepted_times, t - self.params.health_window_s
        while acc and acc[0] < old:
            acc.popleft()
        last = self.last_range_time_s
        fix = self.last_fix_time_s  # a position fix counts as a range for the silence, as in lost()
        if fix is not None and (last is None or fix > last):
            last = fix
        since = math.inf if last is None else max(0.0, t - last)
        return self.initialised, since, self.position_sigma()

    def lost(self, t: float | None = None, max_silence_s: float | None = None,
             max_sigma_m: float | None = None) -> bool:
        """True when the navigation cannot be trusted: not initialised, or no range accepted for more than
        max_silence_s, or the position sigma above max_sigma_m (defaults: the params'). A position fix
        counts as a range for the silence."""
        if not self.initialised:
            return True
        now = self.t if t is None else float(t)
        silence = self.params.max_silence_s if max_silence_s is None else float(max_silence_s)
        sigma = self.params.max_sigma_m if max_sigma_m is None else float(max_sigma_m)
        times = [x for x in (self.last_range_time_s, self.last_fix_time_s) if x is not None]
        last = max(times) if times else None
        if last is None or now is None or now - last > silence:
            return True
        return self.position_sigma() > sigma
