"""The dock's pose from its acoustic reports, and the vehicle's position from a USBL fix. Pure, numpy only.

Reports (AUV_DOCK_BEACONS): every ~10 s the dock sends its own noisy position fix (sigma ~0.3 m per axis),
compass heading (sigma ~0.5 deg) and node positions, valid at the time it measured them (the message arrives
about 1 s later). The dock wanders slowly (the simulator: +-1 m and +-20 deg, periods 150-600 s, i.e. up to
~0.8 deg/s of heading change: 8 deg between two reports), so the estimator offers two modes:

- "latest": the latest report as it is; its sigma grows with the age of the report as
  sigma^2 = sigma_report^2 + (rate * age)^2 with rate = position_rate_m_s / heading_rate_rad_s (the assumed
  bound of the dock's motion).
- "filter": per channel (north, east, heading) a constant-velocity Kalman filter [value, rate] with a white
  acceleration of density q (position_accel / heading_accel), updated at each report's time of validity and
  extrapolated to the asked time. It follows the heading wander between reports with its estimated rate. The
  heading's rate is a first-order Gauss-Markov process with time constant heading_rate_tau_s (0: constant):
  F = [[1, tau (1 - a)], [0, a]], a = exp(-dt / tau), with the constant-velocity process noise. A wander that
  swings back and forth (the simulator: sinusoids of 150-600 s) does not keep its rate, and a rate carried on
  unchanged over lost reports takes the axis far off: over sweep seeds 1-3 with 30 % of the reports lost, the
  heading error is 1.62 deg rms (16.6 deg at most) with tau = 30 s against 1.85 (26.4) with a constant rate;
  0.89 against 0.93 deg rms with no report lost. The heading channel is an interacting multiple model
  (_ImmHeading) of that wandering dock and of one that stands still (heading_still_accel_rad_s2_sqrt_s, 0:
  off): a seabed or moored dock does not turn, and the wandering model alone made a rate out of the reports'
  noise (0.72 deg rms of heading error on a fixed dock, up to 2-3 deg between two reports; 0.21 with the
  still model). Within the USBL's range the dock's compass comes with each fix (update_heading, 1 Hz) and
  updates the heading channel between reports.

The node positions reported with the latest report are moved by the estimated position change since that
report (the nodes follow the dock's drift, not its yaw).

USBL (AUV_DOCK_USBL): the vehicle seen from the dock's origin, range r, bearing b from north (towards east),
elevation el positive when the vehicle is shallower than the dock:
    vehicle = dock + r (cos el cos b, cos el sin b, -sin el)   (NED)
with the covariance J diag(sigma_r^2, sigma_b^2, sigma_el^2) J^T of that map plus the dock position's
covariance (the bearing is absolute, so the dock's heading does not enter). `vehicle_from_usbl` returns it
for LblEkf.update_position; `usbl_relative` is the relative vector alone (what terminal homing needs: it is
free of the dock's position error).
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from geometry.angles import wrap_pi
from geometry.frames import dock_point_to_ned, ned_point_to_dock

__all__ = ["DockParams", "DockEstimate", "UsblPosition", "DockEstimator", "RelativeFixParams", "RelativeFixFilter",
           "usbl_relative", "wrap_pi"]

_PI = math.pi




@dataclass(frozen=True)
class DockParams:
    """configs/navigation.toml [dock] via configs.navigation.load_navigation().dock (the defaults are the
    shipped file's values)."""

    mode: str = "filter"  # "latest" or "filter"
    position_accel_m_s2_sqrt_s: float = 0.003  # filter: white acceleration density of the drift
    heading_accel_rad_s2_sqrt_s: float = math.radians(0.06)  # filter: of the heading wander
    heading_rate_tau_s: float = 30.0  # filter: correlation time of the heading rate (0: a constant rate)
    # filter: an interacting multiple model of the heading: the wandering model above and a still one (a moored
    # or seabed dock that does not turn) with this white acceleration; 0 = the wandering model alone
    heading_still_accel_rad_s2_sqrt_s: float = math.radians(0.0005)
    heading_switch_prob: float = 0.02  # filter: probability per report that the dock changes model
    initial_position_rate_sigma_m_s: float = 0.02  # filter: rate sigma at the first report
    initial_heading_rate_sigma_rad_s: float = math.radians(0.5)
    position_rate_m_s: float = 0.03  # latest: assumed bound of the drift speed
    heading_rate_rad_s: float = math.radians(0.5)  # latest: assumed bound of the heading rate
    max_report_age_s: float = 60.0  # older: the estimate is reported as stale
    depth_sigma_m: float = 0.1
    default_position_sigma_m: float = 0.5  # when a report gives no usable sigma
    default_heading_sigma_rad: float = math.radians(1.0)

    def __post_init__(self) -> None:
        if self.mode not in ("latest", "filter"):
            raise ValueError(f"DockParams.mode must be 'latest' or 'filter', got {self.mode!r}")
        for f in fields(self):
            if f.name == "mode":
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"DockParams.{f.name} must be a finite number >= 0, got {v!r}")
        if not 0.0 < self.heading_switch_prob < 1.0:
            raise ValueError(f"DockParams.heading_switch_prob must be in (0, 1), got {self.heading_switch_prob!r}")


@dataclass(frozen=True)
class DockEstimate:
    time_s: float
    position_ned: np.ndarray  # (3,) dock origin (the entrance, on the axis)
    heading_rad: float  # entry axis heading
    position_cov: np.ndarray  # (3, 3)
    heading_sigma_rad: float
    rate_ned: np.ndarray  # (3,) estimated drift velocity (zeros in "latest" mode)
    heading_rate_rad_s: float
    age_s: float  # time since the latest report's time of validity
    stale: bool  # age_s > max_report_age_s
    nodes: dict[int, np.ndarray]  # node id -> NED position
    docking_node_id: int | None
    reports: int

    @property
    def position_sigma_m(self) -> float:
        return float(math.sqrt(max(0.0, float(np.linalg.eigvalsh(self.position_cov[:2, :2])[-1]))))

    def to_dock(self, ned: Sequence[float]) -> np.ndarray:
        """A NED point in the dock frame (x along the axis, y starboard, z down, origin at the entrance)."""
        return ned_point_to_dock(np.asarray(ned, dtype=float).reshape(3) - self.position_ned, self.heading_rad)

    def to_ned(self, dock_xyz: Sequence[float]) -> np.ndarray:
        return self.position_ned + dock_point_to_ned(np.asarray(dock_xyz, dtype=float).reshape(3), self.heading_rad)


@dataclass(frozen=True)
class UsblPosition:
    time_s: float
    position_ned: np.ndarray  # (3,) vehicle
    covariance: np.ndarray  # (3, 3)
    relative_ned: np.ndarray  # (3,) vehicle minus dock origin
    relative_cov: np.ndarray  # (3, 3) of the relative vector alone


def usbl_relative(range_m: float, bearing_rad: float, elevation_rad: float, range_sigma_m: float,
                  bearing_sigma_rad: float, elevation_sigma_rad: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The vehicle relative to the dock origin in NED, r (cos el cos b, cos el sin b, -sin el), and its
    first-order covariance; None for a non-finite or impossible fix (r < 0, |el| > pi/2, negative sigmas)."""
    vals = (range_m, bearing_rad, elevation_rad, range_sigma_m, bearing_sigma_rad, elevation_sigma_rad)
    try:
        r, b, el, sr, sb, se = (float(v) for v in vals)
    except (TypeError, ValueError):
        return None
    if not all(math.isfinite(v) for v in (r, b, el, sr, sb, se)):
        return None
    if r < 0.0 or abs(el) > 0.5 * _PI + 1e-9 or sr < 0.0 or sb < 0.0 or se < 0.0:
        return None
    ce, s_e, cb, s_b = math.cos(el), math.sin(el), math.cos(b), math.sin(b)
    rel = np.array([r * ce * cb, r * ce * s_b, -r * s_e])
    jac = np.array([
        [ce * cb, -r * ce * s_b, -r * s_e * cb],
        [ce * s_b, r * ce * cb, -r * s_e * s_b],
        [-s_e, 0.0, -r * ce],
    ])
    cov = jac @ np.diag([sr * sr, sb * sb, se * se]) @ jac.T
    return rel, 0.5 * (cov + cov.T)


class _CvChannel:
    """Kalman filter of one scalar (value, rate): constant velocity, or with tau > 0 a rate that is a first-order
    Gauss-Markov process of that time constant; angle=True wraps innovations."""

    __slots__ = ("x", "P", "t", "q", "angle", "tau")

    def __init__(self, value: float, sigma: float, rate_sigma: float, t: float, q: float, angle: bool,
                 tau: float = 0.0) -> None:
        self.x = np.array([value, 0.0])
        self.P = np.diag([sigma * sigma, rate_sigma * rate_sigma])
        self.t = t
        self.q = q
        self.angle = angle
        self.tau = tau

    def transition(self, dt: float) -> tuple[float, float]:
        """(g, a): value += g * rate, rate *= a over dt (g = dt, a = 1 for a constant rate)."""
        if self.tau <= 0.0:
            return dt, 1.0
        a = math.exp(-dt / self.tau)
        return self.tau * (1.0 - a), a

    def predicted(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        dt = t - self.t
        g, a = self.transition(dt)
        f = np.array([[1.0, g], [0.0, a]])
        q2 = self.q * self.q
        adt = abs(dt)
        qm = q2 * np.array([[adt ** 3 / 3.0, dt * adt / 2.0], [dt * adt / 2.0, adt]])
        return f @ self.x, f @ self.P @ f.T + qm

    def mean_at(self, t: float) -> tuple[float, float]:
        """(value, rate) predicted at t on floats: f @ x as OpenBLAS's fused 2x2 product rounds it (x0 + g x1; the
        second row adds 0 * x0), wrapped for an angle."""
        x0, x1 = self.x.tolist()
        g, a = self.transition(t - self.t)
        v = x0 + g * x1
        return wrap_pi(v) if self.angle else v, a * x1 + 0.0 * x0

    def update(self, t: float, z: float, sigma: float) -> tuple[float, float]:
        """The measurement z (sigma) at t; returns the innovation and its variance (y, S)."""
        x, P = self.predicted(t)
        y = z - x[0]
        if self.angle:
            y = wrap_pi(y)
        s = P[0, 0] + sigma * sigma
        k = P[:, 0] / s
        x = x + k * y
        P = P - np.outer(k, P[0, :])
        if self.angle:
            x[0] = wrap_pi(x[0])
        self.x, self.P, self.t = x, 0.5 * (P + P.T), t
        return float(y), float(s)


_STILL_TAU_S = 1e-3  # the still model's rate decays at once: its heading does not integrate a rate


class _ImmHeading:
    """The dock's heading as an interacting multiple model (Blom and Bar-Shalom 1988; Bar-Shalom, Li and
    Kirubarajan 2001, ch. 11.6) of two angular _CvChannel: models[0] wanders (the Gauss-Markov rate), models[1]
    stands still (tiny process noise, no rate). At each report: the models' estimates mixed by the switch
    probabilities, each updated, their probabilities weighted by the report's likelihood under each. The
    estimate is the probability-weighted mixture. A dock that does not turn is soon the still model's (its
    heading then averages the reports' noise down instead of chasing it with a rate: over sweep seeds 1-3 of
    the fixed-dock family 0.21 deg rms against 0.72 with the wandering model alone); a wandering one stays the
    wandering model's (0.87 against 0.88)."""

    __slots__ = ("models", "mu", "p_switch")

    def __init__(self, models: tuple[_CvChannel, _CvChannel], p_switch: float) -> None:
        self.models = models
        self.mu = [0.5, 0.5]
        self.p_switch = p_switch

    @property
    def t(self) -> float:
        return self.models[0].t

    def update(self, t: float, z: float, sigma: float) -> None:
        ps, (m0, m1), mu = self.p_switch, self.models, self.mu
        # mixing: model j starts from the mixture of both, weighted by P(i before | j now)
        c = [(1.0 - ps) * mu[0] + ps * mu[1], ps * mu[0] + (1.0 - ps) * mu[1]]
        xs, covs = (m0.x.copy(), m1.x.copy()), (m0.P.copy(), m1.P.copy())
        for j, mj in enumerate(self.models):
            w = [((1.0 - ps) if i == j else ps) * mu[i] / c[j] for i in range(2)]
            ref = float(xs[j][0])
            d = [np.array([wrap_pi(float(x[0]) - ref), float(x[1])]) for x in xs]
            x0 = w[0] * d[0] + w[1] * d[1]
            mj.P = (w[0] * (covs[0] + np.outer(d[0] - x0, d[0] - x0))
                    + w[1] * (covs[1] + np.outer(d[1] - x0, d[1] - x0)))
            mj.x = np.array([wrap_pi(ref + float(x0[0])), float(x0[1])])
        like = []
        for mj in self.models:
            y, sv = mj.update(t, z, sigma)
            like.append(math.exp(-0.5 * y * y / sv) / math.sqrt(sv))
        w = [like[0] * c[0], like[1] * c[1]]
        tot = w[0] + w[1]
        # a report both models find impossible (a gross error) leaves the probabilities as mixed
        self.mu = [w[0] / tot, w[1] / tot] if tot > 0.0 and math.isfinite(tot) else c

    def predicted(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The mixture's [heading, rate] and covariance at t."""
        preds = [m.predicted(t) for m in self.models]
        ref = float(preds[0][0][0])
        d = [np.array([wrap_pi(float(x[0]) - ref), float(x[1])]) for x, _ in preds]
        x = self.mu[0] * d[0] + self.mu[1] * d[1]
        mu = self.mu
        p = (mu[0] * (preds[0][1] + np.outer(d[0] - x, d[0] - x))
             + mu[1] * (preds[1][1] + np.outer(d[1] - x, d[1] - x)))
        return np.array([wrap_pi(ref + float(x[0])), float(x[1])]), p

    def mean_at(self, t: float) -> tuple[float, float]:
        """The mixture's (heading, rate) at t on floats (pose() and estimate() take the mean from here,
        predicted() gives estimate() the covariance)."""
        (h0, r0), (h1, r1) = self.models[0].mean_at(t), self.models[1].mean_at(t)
        return wrap_pi(h0 + self.mu[1] * wrap_pi(h1 - h0)), self.mu[0] * r0 + self.mu[1] * r1


@dataclass
class _Report:
    t_valid: float
    position: np.ndarray
    heading: float
    position_sigma: float
    heading_sigma: float
    nodes: dict[int, np.ndarray]
    docking_node_id: int | None
    pos_f: tuple[float, float, float] = (0.0, 0.0, 0.0)  # position as floats
    nodes_ne: np.ndarray | None = None  # (n, 2): the nodes by id, the docking node last (DockPose.nodes_ne)

    def __post_init__(self) -> None:
        self.pos_f = tuple(self.position.tolist())
        dock_id = self.docking_node_id
        if dock_id is not None and dock_id in self.nodes and len(self.nodes) >= 3:
            ids = [i for i in sorted(self.nodes) if i != dock_id] + [dock_id]
            self.nodes_ne = np.array([self.nodes[i][:2] for i in ids])


class DockPose(NamedTuple):
    """The dock's pose at a time, as guidance uses it every tick (DockEstimator.pose)."""

    time_valid_s: float  # the latest report's time of validity (as t - age_s)
    age_s: float
    position_ned: tuple[float, float, float]
    heading_rad: float
    rate_ne: tuple[float, float]  # drift velocity (zeros in "latest" mode)
    heading_rate_rad_s: float
    nodes_ne: np.ndarray | None  # (n, 2) node positions, the docking node last; None: no docking node or < 3


class DockEstimator:
    """Feed `update_report` with each dock report; ask `estimate(t)` for the pose at t (None before the first
    report); `vehicle_from_usbl(...)` turns a USBL fix into a vehicle position for LblEkf.update_position."""

    def __init__(self, params: DockParams | None = None, **overrides: object) -> None:
        if params is None:
            params = DockParams(**overrides)  # type: ignore[arg-type]
        elif overrides:
            params = DockParams(**{**{f.name: getattr(params, f.name) for f in fields(params)}, **overrides})
        self.params = params
        self._latest: _Report | None = None
        self._ch: list | None = None  # north, east (_CvChannel), heading (_CvChannel or _ImmHeading)
        self.reports = 0
        self.rejected = 0
        self.heading_fixes = 0  # update_heading: used / not used
        self.heading_rejected = 0

    def update_report(
        self,
        measured_time_s: float,
        position_ned: Sequence[float],
        heading_rad: float,
        position_sigma_m: float | None = None,
        heading_sigma_rad: float | None = None,
        nodes: Iterable[tuple[int, Sequence[float]]] | Mapping[int, Sequence[float]] | None = None,
        docking_node_id: int | None = None,
    ) -> bool:
        """One dock report, valid at measured_time_s (the dock's time of validity, not the reception time).
        Non-finite data, or a report older than the latest one, is rejected and counted (returns False)."""
        p = self.params
        try:
            t = float(measured_time_s)
            pos = np.asarray(position_ned, dtype=float).reshape(3)
            h = float(heading_rad)
            sp = float(position_sigma_m) if position_sigma_m is not None else math.nan
            sh = float(heading_sigma_rad) if heading_sigma_rad is not None else math.nan
            items = nodes.items() if isinstance(nodes, Mapping) else (nodes or ())
            node_map = {int(i): np.asarray(v, dtype=float).reshape(3) for i, v in items}
        except (TypeError, ValueError):
            self.rejected += 1
            return False
        if not (math.isfinite(t) and np.all(np.isfinite(pos)) and math.isfinite(h)):
            self.rejected += 1
            return False
        if self._latest is not None and t <= self._latest.t_valid:
            self.rejected += 1
            return False
        node_map = {i: v for i, v in node_map.items() if np.all(np.isfinite(v))}
        sp = sp if math.isfinite(sp) and sp > 0.0 else p.default_position_sigma_m
        sh = sh if math.isfinite(sh) and sh > 0.0 else p.default_heading_sigma_rad
        h = wrap_pi(h)
        self._latest = _Report(t, pos, h, sp, sh, node_map, docking_node_id)
        if self._ch is None:
            self._ch = [
                _CvChannel(pos[0], sp, p.initial_position_rate_sigma_m_s, t, p.position_accel_m_s2_sqrt_s, False),
                _CvChannel(pos[1], sp, p.initial_position_rate_sigma_m_s, t, p.position_accel_m_s2_sqrt_s, False),
                self._heading_channel(h, sh, t),
            ]
        else:
            self._ch[0].update(t, pos[0], sp)
            self._ch[1].update(t, pos[1], sp)
            if t > self._ch[2].t:  # (a heading fix of a USBL message may be newer than the report)
                self._ch[2].update(t, h, sh)
        self.reports += 1
        return True

    def update_heading(self, measured_time_s: float, heading_rad: float, heading_sigma_rad: float) -> bool:
        """A fix of the dock's heading alone, valid at measured_time_s: the dock's compass, sent with each USBL
        fix (1 Hz within the USBL's range, where the 10 s reports leave the axis of a turning dock degrees off).
        It updates the filter's heading channel between reports. Not used (False) before the first report, in
        "latest" mode, out of order, or non-finite / a sigma <= 0 (counted in heading_rejected)."""
        ch = self._ch
        if ch is None or self.params.mode != "filter":
            return False
        try:
            t, h, sh = float(measured_time_s), float(heading_rad), float(heading_sigma_rad)
        except (TypeError, ValueError):
            self.heading_rejected += 1
            return False
        if not (math.isfinite(t) and math.isfinite(h) and math.isfinite(sh) and sh > 0.0) or t <= ch[2].t:
            self.heading_rejected += 1
            return False
        ch[2].update(t, wrap_pi(h), sh)
        self.heading_fixes += 1
        return True

    def _heading_channel(self, h: float, sigma: float, t: float) -> _CvChannel | _ImmHeading:
        p = self.params
        wander = _CvChannel(h, sigma, p.initial_heading_rate_sigma_rad_s, t, p.heading_accel_rad_s2_sqrt_s, True,
                            p.heading_rate_tau_s)
        if p.heading_still_accel_rad_s2_sqrt_s <= 0.0:
            return wander
        still = _CvChannel(h, sigma, 0.0, t, p.heading_still_accel_rad_s2_sqrt_s, True, _STILL_TAU_S)
        return _ImmHeading((wander, still), p.heading_switch_prob)

    def estimate(self, t: float) -> DockEstimate | None:
        """The dock's pose at time t (None before the first report)."""
        rep = self._latest
        if rep is None or self._ch is None:
            return None
        p = self.params
        t = float(t)
        age = t - rep.t_valid
        if p.mode == "latest":
            a = max(0.0, age)
            pos = rep.position.copy()
            var = rep.position_sigma ** 2 + (p.position_rate_m_s * a) ** 2
            cov2 = var * np.eye(2)
            heading = rep.heading
            hs = math.sqrt(rep.heading_sigma ** 2 + (p.heading_rate_rad_s * a) ** 2)
            rate = np.zeros(3)
            hrate = 0.0
        else:
            (xn, pn), (xe, pe), (_, ph) = (c.predicted(t) for c in self._ch)
            pos = np.array([xn[0], xe[0], rep.position[2]])
            cov2 = np.diag([pn[0, 0], pe[0, 0]])
            heading, hrate = self._ch[2].mean_at(t)  # as pose() takes it (the same floats)
            hs = math.sqrt(max(0.0, float(ph[0, 0])))
            rate = np.array([xn[1], xe[1], 0.0])
        cov = np.zeros((3, 3))
        cov[:2, :2] = cov2
        cov[2, 2] = p.depth_sigma_m ** 2
        shift = pos - rep.position
        nodes = {i: v + shift for i, v in rep.nodes.items()}
        return DockEstimate(t, pos, heading, cov, hs, rate, hrate, age, age > p.max_report_age_s, nodes,
                            rep.docking_node_id, self.reports)

    def pose(self, t: float) -> DockPose | None:
        """What guidance needs of estimate(t) every tick, without the covariance prediction and the arrays; None
        before the first report. The same numbers: the filter channels' f @ x on floats as OpenBLAS's fused
        2x2 product rounds it (x0 + dt x1; the second row adds 0 * x0), bit for bit where numpy's products are
        those (sdre_hosmc.numpy_products_as_kernel), to the last bit or so elsewhere."""
        rep = self._latest
        if rep is None or self._ch is None:
            return None
        t = float(t)
        age = t - rep.t_valid
        rp0, rp1, rp2 = rep.pos_f
        if self.params.mode == "latest":
            n0, e0, heading, rn, re, hrate = rp0, rp1, rep.heading, 0.0, 0.0, 0.0
        else:
            cn, ce, chh = self._ch
            (n0, rn), (e0, re), (heading, hrate) = cn.mean_at(t), ce.mean_at(t), chh.mean_at(t)
        nodes_ne = None if rep.nodes_ne is None else rep.nodes_ne + np.array((n0 - rp0, e0 - rp1))
        return DockPose(t - age, age, (n0, e0, rp2), heading, (rn, re), hrate, nodes_ne)

    def vehicle_from_usbl(self, time_s: float, range_m: float, bearing_rad: float, elevation_rad: float,
                          range_sigma_m: float, bearing_sigma_rad: float,
                          elevation_sigma_rad: float) -> UsblPosition | None:
        """The vehicle's NED position from a USBL fix valid at time_s and the dock's estimated pose then:
        dock + r (cos el cos b, cos el sin b, -sin el), covariance from the fix's sigmas plus the dock's
        position covariance. None without a dock estimate, with a stale one, or for an invalid fix."""
        est = self.estimate(time_s)
        if est is None or est.stale:
            return None
        rel = usbl_relative(range_m, bearing_rad, elevation_rad, range_sigma_m, bearing_sigma_rad,
                            elevation_sigma_rad)
        if rel is None:
            return None
        v, c = rel
        return UsblPosition(float(time_s), est.position_ned + v, c + est.position_cov, v, c)


@dataclass(frozen=True)
class RelativeFixParams:
    """Settings of RelativeFixFilter (configs/autopilot.toml [mission] terminal_fix_*)."""

    velocity_noise_m_s_sqrt_s: float = 0.05  # white error of the relative-velocity input (position random walk)
    bias_walk_m_s_sqrt_s: float = 0.005  # random walk of its slowly varying part (the estimated bias)
    initial_bias_sigma_m_s: float = 0.05
    gate: float = 13.8  # chi-square gate of a fix (2 dof)
    max_age_s: float = 5.0  # no accepted fix for this long: the estimate is stale and the next fix restarts it
    sigma_floor_m: float = 0.05  # a fix is never taken as more precise than this per axis
    coast_sigma_m: float = 0.5  # stale, the dead-reckoned estimate is still given while its sigma is within this


class RelativeFixFilter:
    """The vehicle relative to the dock origin (north, east) from the terminal-homing sensor's fixes (USBL,
    ~1 Hz, bearing noise ~1 deg: 0.35 m sideways at 20 m), dead-reckoned between them on the vehicle's ground
    velocity (the DVL's bottom track, or the navigation filter's) plus a bias state that takes up the dock's
    drift and the slowly varying error of that velocity. (The drift rate from the dock's 10 s reports was
    0.06-0.1 m/s off in the terminal phase of sweep seed 104 #10, more than the drift itself, and stepped by up
    to 0.04 m/s at a report; subtracted from the navigation filter's velocity, which lacks the hull's
    sideslip, it left the estimate 0.3-0.6 m off across the axis in the last 20 m, against 0.1-0.3 m on the
    bottom track with the drift as the bias.) A Kalman filter on x = [r_n, r_e, b_n, b_e]:
    r_dot = v + b, b a random walk; a fix measures r with the fix's own covariance (usbl_relative), gated at
    `gate`; rejections are counted. It starts, and restarts when stale, from two fixes that agree (_start), not
    from one that may be an outlier. Pure numpy, times in seconds."""

    def __init__(self, params: RelativeFixParams | None = None) -> None:
        self.params = params if params is not None else RelativeFixParams()
        self.x = np.zeros(4)
        self.P = np.eye(4)
        self.t: float | None = None  # time of the state
        self.t_fix: float | None = None  # time of the last accepted fix
        self.v_rel = np.zeros(2)  # the last relative-velocity input
        self.accepted = 0
        self.rejected = 0
        self.held = 0  # fixes held as the candidate of a start (_start) and not used
        self._candidate: tuple[float, np.ndarray, np.ndarray] | None = None  # (time, fix, covariance)

    @property
    def initialised(self) -> bool:
        return self.t is not None

    def reset(self) -> None:
        self.t = self.t_fix = None
        self._candidate = None

    def predict(self, t: float, v_rel_ne: Sequence[float] | np.ndarray | None = None,
                velocity_noise_m_s_sqrt_s: float | None = None) -> None:
        """Carry the estimate to time t on v_rel_ne (the last velocity given when None); a time going back is
        ignored. velocity_noise_m_s_sqrt_s: that velocity's white error, when not the params' (a measured
        velocity is better than a modelled one)."""
        if v_rel_ne is not None:
            v = np.asarray(v_rel_ne, dtype=float).reshape(2)
            v0, v1 = v.tolist()
            if math.isfinite(v0) and math.isfinite(v1):
                self.v_rel = v
        if self.t is None or not math.isfinite(t) or t <= self.t:
            return
        dt = t - self.t
        p = self.params
        self.x[:2] += (self.v_rel + self.x[2:]) * dt
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        vn = p.velocity_noise_m_s_sqrt_s if velocity_noise_m_s_sqrt_s is None else velocity_noise_m_s_sqrt_s
        q = np.diag([vn ** 2 * dt] * 2 + [p.bias_walk_m_s_sqrt_s ** 2 * dt] * 2)
        self.P = f @ self.P @ f.T + q
        self.t = t

    def update(self, t: float, rel_ne: Sequence[float], cov: np.ndarray) -> bool:
        """One fix valid at t (relative position and its 2x2 covariance); True when accepted. A stale or
        uninitialised filter starts from it when it agrees with the fix before (_start)."""
        p = self.params
        try:
            z = np.asarray(rel_ne, dtype=float).reshape(2)
            r = np.asarray(cov, dtype=float).reshape(2, 2) + p.sigma_floor_m ** 2 * np.eye(2)
        except (TypeError, ValueError):
            self.rejected += 1
            return False
        if not (math.isfinite(t) and np.all(np.isfinite(z)) and np.all(np.isfinite(r))):
            self.rejected += 1
            return False
        if self.t is None or self.t_fix is None or t - self.t_fix > p.max_age_s:
            return self._start(float(t), z, r)
        self.predict(t)
        # a fix older than the state (the sensor's latency: measured on the dock, delivered over its modem up to
        # 0.5 s later) is compared with the position carried back to its time, r(t_fix) = r - lag (v_rel + b),
        # as LblEkf.update_position does; taken as current it lagged the vehicle by its speed times the latency
        # (0.5 m at the docking speed)
        lag = max(0.0, self.t - float(t))
        h = np.hstack([np.eye(2), -lag * np.eye(2)])
        y = z - (self.x[:2] - lag * (self.v_rel + self.x[2:]))
        r = r + p.velocity_noise_m_s_sqrt_s ** 2 * lag * np.eye(2)  # the velocity's white error over the lag
        s = h @ self.P @ h.T + r
        try:
            s_inv = np.linalg.inv(s)
        except np.linalg.LinAlgError:
            self.rejected += 1
            return False
        if float(y @ s_inv @ y) > p.gate:
            self.rejected += 1
            return False
        k = self.P @ h.T @ s_inv
        self.x = self.x + k @ y
        a = np.eye(4) - k @ h
        P = a @ self.P @ a.T + k @ r @ k.T  # Joseph form
        self.P = 0.5 * (P + P.T)
        self.t_fix = max(self.t_fix, float(t))
        self.accepted += 1
        return True

    def _start(self, t: float, z: np.ndarray, r: np.ndarray) -> bool:
        """Start (or restart) from the fix z at t when it agrees with the candidate, the fix before it carried
        on the last velocity: within `gate` of it, with both fixes' covariances, the velocity's white error and
        the unknown drift (initial_bias_sigma) over the time between them; else z becomes the candidate.
        Started from any one fix, the filter of sweep seed 223 all #26 (acoustics with outliers) restarted on an
        outlier 4 m off after a 5 s gap, gated out the good fixes after it for 6 s, and the nose entered 1.4 m
        off the axis."""
        p = self.params
        cand, self._candidate = self._candidate, (t, z, r)
        if cand is not None and 0.0 < t - cand[0] <= p.max_age_s:
            tc, zc, rc = cand
            dt = t - tc
            y = z - (zc + self.v_rel * dt)
            s = r + rc + (p.velocity_noise_m_s_sqrt_s ** 2 * dt + (p.initial_bias_sigma_m_s * dt) ** 2) * np.eye(2)
            try:
                agree = float(y @ np.linalg.solve(s, y)) <= p.gate
            except np.linalg.LinAlgError:
                agree = False
            if agree:
                self.x = np.concatenate([z, np.zeros(2)])
                self.P = np.zeros((4, 4))
                self.P[:2, :2] = r
                self.P[2, 2] = self.P[3, 3] = p.initial_bias_sigma_m_s ** 2
                self.t = self.t_fix = t
                self._candidate = None
                self.accepted += 1
                return True
        self.held += 1
        return False

    def position(self, t: float) -> np.ndarray | None:
        """The relative position at t (carried on from the state's time on the last velocity), or None when
        never started, or stale (no accepted fix within max_age_s) with its position sigma (the larger axis of
        P's) past coast_sigma_m. A stale filter coasts on its dead reckoning (it restarts only from two fixes
        that agree, _start) rather than hand terminal homing a raw fix: in sweep seed 1259 acoustics #6 it went
        stale 15 m out after 5 s of dropouts, at the tick an outlier 6 m off arrived (gated out by the filter
        itself), and that raw fix, carried 2 s, swung the set-point 26 deg and the nose entered 0.52 m across.
        Coasting there on the bottom track, its sigma grew 0.26 -> 0.41 m in the 8 s to the next fix (docked at
        +0.17 m)."""
        if self.t is None or self.t_fix is None:
            return None
        if t - self.t_fix > self.params.max_age_s:
            p = self.P
            var = 0.5 * (p[0, 0] + p[1, 1]) + math.hypot(0.5 * (p[0, 0] - p[1, 1]), p[0, 1])
            if not var <= self.params.coast_sigma_m ** 2:
                return None
        dt = max(0.0, t - self.t)
        return self.x[:2] + (self.v_rel + self.x[2:]) * dt
