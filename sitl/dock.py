"""The floating docking platform: a moored dock that weathervanes into the mean current and wanders within
bounds, the nodes (LBL transponders) moored around it, its low-rate acoustic pose report and its
terminal-homing sensor (USBL-like: range, bearing and elevation of the vehicle).

Dock frame: origin at the entrance on the dock axis, x forward along the axis (the direction the vehicle
heads when it enters; the entrance faces -x), y to starboard, z down; the dock stays level, so the frame is
the NED frame rotated by the axis heading about the vertical.

Wander: the origin's horizontal offset (north and east) and the heading offset are each a sum of four slow
sinusoids with seeded periods (log-uniform in 0.5-2 wander_time_s), phases and weights (summing to 1):

    raw_n(t) = 1.5 drift_m sum_k w_k sin(2 pi t / T_k + phi_k)      (likewise east)
    yaw(t)   = yaw_rad sum_k w_k sin(2 pi t / T_k + phi_k)

so the heading offset is within +-yaw_rad by construction; the horizontal offset is the raw one squashed
radially, offset = raw * drift_m tanh(|raw| / drift_m) / |raw|, so |offset| < drift_m, smoothly (no clip
kinks; the 1.5 lets the wander use most of the bound). The pose is a smooth pure function of t (the depth
stays constant), and its time derivative is exact, so the wander's velocity is available (the judge uses it
for the entry speed relative to the dock).

Nodes: moored around the dock, they move with its drift but not with its yaw wander. Their layout (the
configured dock-frame positions) is fixed in the frame of the dock's MEAN heading (axis_heading_rad) and
travels with the dock origin:

    node_i(t) = origin(t) + R(mean heading) p_i

so every node stays within drift_m of its mean position (configs DockConfig.node_positions_ned()), moving
at the drift's speed (centimetres per second), while the entrance axis itself still yaws by +-yaw_rad. A
node at the dock origin (p_i = 0, the docking node) is the origin.

Reports: every report_period_s (first at t = 0) the dock measures its pose with noise (horizontal position
N(0, report_position_sigma_m^2) per axis, heading N(0, report_heading_sigma^2); depth exact) and sends it;
it is delivered report_latency_s later (at the first step at or after that time), with the node positions
computed from the noisy position and the mean-heading layout (so the heading noise moves no node; the
position noise moves all of them together).

USBL: at rate_hz, when enabled and the vehicle is within max_range_m of the dock origin: slant range,
bearing from north (from the dock towards the vehicle) and elevation (positive when the vehicle is above the
dock, i.e. shallower), each with Gaussian noise; lost in a share dropout_rate of the fixes.

Faults (all off by default): a share report_loss_rate of the reports never arrives; a share of the USBL
fixes outlier_rate carries a gross error (range + U(0, outlier_range_m), bearing + U(-b, b) with b =
outlier_bearing); a fix reaches the vehicle latency_s after it was measured, stamped with its measurement
time (as an acoustic modem delivers it), so a navigator can account for the delay.

Random streams: the wander parameters and the report noise from `rng` ("dock"), the USBL noise from
`usbl_rng` ("usbl"), the faults from `fault_rng` ("dock_faults": one uniform per report when reports can be
lost, three per delivered fix when fixes can be outliers); fixed numbers of draws per event (three normals
per report; three normals and one uniform, made from a normal, per USBL slot).

Speed: `update` evaluates the twelve sinusoids with plain floats (no numpy per step), builds the node
positions as float triples (BeaconPositions: numpy arrays only when read) and does report and USBL work
only when due.
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from configs.scenario import DockConfig, Scenario
from geometry.angles import wrap_pi
from geometry.frames import dock_to_ned, ned_to_dock
from sitl.lbl import BeaconPositions
from sitl.sensors import NormalBlock, RateSchedule, fast_frozen_init

__all__ = ["DockPose", "DockReport", "UsblFix", "DockStep", "DockPlatform"]

_N_SINES = 4
_EPS_S = 1e-9
_HALF_PI = 0.5 * math.pi


@fast_frozen_init
@dataclass(frozen=True)
class DockPose:
    """True pose of the dock at time_s: origin (NED), axis heading, and their rates."""

    time_s: float
    north_m: float
    east_m: float
    down_m: float
    heading_rad: float
    north_rate_m_s: float = 0.0
    east_rate_m_s: float = 0.0
    heading_rate_rad_s: float = 0.0

    @property
    def position_ned(self) -> np.ndarray:
        return np.array([self.north_m, self.east_m, self.down_m])

    @property
    def velocity_ned(self) -> np.ndarray:
        return np.array([self.north_rate_m_s, self.east_rate_m_s, 0.0])

    @property
    def axis_ned(self) -> np.ndarray:
        """Unit vector of the dock axis (+x of the dock frame) in NED."""
        return np.array([math.cos(self.heading_rad), math.sin(self.heading_rad), 0.0])

    def to_ned(self, points_dock: object) -> np.ndarray:
        return dock_to_ned(points_dock, self.position_ned, self.heading_rad)

    def to_dock(self, points_ned: object) -> np.ndarray:
        return ned_to_dock(points_ned, self.position_ned, self.heading_rad)


@fast_frozen_init
@dataclass(frozen=True)
class DockReport:
    """The dock's acoustic report of its (noisy) pose and node positions, measured at measured_time_s and
    delivered at time_s."""

    time_s: float
    measured_time_s: float
    position_ned: tuple[float, float, float]
    heading_rad: float
    nodes: tuple[tuple[int, tuple[float, float, float]], ...]  # (id, NED position), in the configured order
    docking_node_id: int
    position_sigma_m: float
    heading_sigma_rad: float


@fast_frozen_init
@dataclass(frozen=True)
class UsblFix:
    """The vehicle as seen from the dock's origin. bearing: from north towards east, of the vehicle from
    the dock; elevation: positive when the vehicle is above (shallower than) the dock."""

    time_s: float
    range_m: float
    bearing_rad: float
    elevation_rad: float
    range_sigma_m: float
    bearing_sigma_rad: float
    elevation_sigma_rad: float
    dock_heading_rad: float = 0.0  # the dock's compass at the fix (it makes the bearing absolute)
    dock_heading_sigma_rad: float = 0.0  # 0: no heading sent


@fast_frozen_init
@dataclass(frozen=True)
class DockStep:
    pose: DockPose
    beacons_ned: Mapping[int, np.ndarray]  # true node positions (feed LblNetwork.set_beacon_positions)
    report: DockReport | None  # delivered in this step
    usbl: UsblFix | None  # delivered in this step


def _wander_function(terms: tuple) -> Callable[[float], tuple[float, ...]]:
    """t -> (value, rate) of each channel's sum of sinusoids, sum_k w_k sin(om_k t + ph_k) and
    sum_k w_k om_k cos(om_k t + ph_k), as one generated function with the seeded constants written in
    (repr round-trips floats exactly; the same sums, in the same order, as a loop over the terms)."""
    lines, outs = [], []
    for c, channel in enumerate(terms):
        val, rate = [], []
        for k, (om, ph, w, wo) in enumerate(channel):
            lines.append(f"    a{c}_{k} = {om!r} * t + {ph!r}")
            val.append(f"{w!r} * sin(a{c}_{k})")
            rate.append(f"{wo!r} * cos(a{c}_{k})")
        outs += [" + ".join(val) or "0.0", " + ".join(rate) or "0.0"]
    src = "def wander(t, sin=sin, cos=cos):\n" + "\n".join(lines) + "\n    return (" + ", ".join(outs) + ")\n"
    ns: dict = {"sin": math.sin, "cos": math.cos}
    exec(src, ns)  # noqa: S102 - generated from numbers only
    return ns["wander"]


class DockPlatform:
    """`update(t, vehicle_pos_ned)` once per step (t non-decreasing); `pose(t)` is a pure function."""

    def __init__(
        self, config: DockConfig, rng: np.random.Generator, usbl_rng: np.random.Generator | None = None,
        fault_rng: np.random.Generator | None = None,
    ) -> None:
        self.config = config
        self._rng = rng
        self._fault_rng = fault_rng if fault_rng is not None else np.random.default_rng(0)
        self._usbl_delayed: deque[UsblFix] = deque()
        self.reports_lost = 0
        self.usbl_outliers = 0
        self._usbl_rng = usbl_rng if usbl_rng is not None else rng
        T = float(config.wander_time_s)
        # three channels (north, east, yaw) x four sinusoids
        self._omega = 2.0 * math.pi / (T * np.exp(rng.uniform(math.log(0.5), math.log(2.0), (3, _N_SINES))))
        self._phase = rng.uniform(0.0, 2.0 * math.pi, (3, _N_SINES))
        w = rng.uniform(0.5, 1.0, (3, _N_SINES))
        self._weight = w / w.sum(axis=1, keepdims=True)
        # per channel: (omega, phase, weight, weight * omega) of each sinusoid, as floats; the position
        # channels carry the 1.5 drift_m and the yaw channel yaw_rad
        scale = (1.5 * config.drift_m, 1.5 * config.drift_m, config.yaw_rad)
        self._terms = tuple(
            tuple((float(om), float(ph), float(s * wt), float(s * wt * om))
                  for om, ph, wt in zip(self._omega[c], self._phase[c], self._weight[c]))
            for c, s in enumerate(scale)
        )
        self._wander = _wander_function(self._terms)
        self._noise = NormalBlock(rng, 64)
        self._usbl_noise = NormalBlock(self._usbl_rng, 256) if self._usbl_rng is not rng else self._noise
        self._nodes = tuple(config.nodes)
        # the layout in the mean heading's frame, as NED offsets from the dock origin
        ch, sh = math.cos(config.axis_heading_rad), math.sin(config.axis_heading_rad)
        self._node_off = tuple(
            (n.id, ch * float(x) - sh * float(y), sh * float(x) + ch * float(y), float(z))
            for n, (x, y, z) in ((n, n.position_dock) for n in config.nodes)
        )
        self._node_ids = tuple(n.id for n in config.nodes)
        self._n0, self._e0, self._d0 = float(config.north_m), float(config.east_m), float(config.depth_m)
        self._h0, self._drift = float(config.axis_heading_rad), float(config.drift_m)
        self._report_sched = RateSchedule(config.report_period_s)
        self._reports: deque[DockReport] = deque()
        self._usbl_sched = RateSchedule(1.0 / config.usbl.rate_hz)
        self._t_last: float | None = None

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> DockPlatform:
        return cls(scenario.dock, scenario.rng("dock"), scenario.rng("usbl"), scenario.rng("dock_faults"))

    # -------------------------------------------------------------------------------------------- pose

    def pose(self, t: float) -> DockPose:
        t = float(t)
        rn, vn, re, ve, ry, vy = self._wander(t)
        # raw offset (rn, re) with rate (vn, ve); yaw offset ry with rate vy
        D = self._drift
        r = math.sqrt(rn * rn + re * re)
        if D > 0.0 and r > 1e-9 * D:
            # offset = raw f(r), f(r) = D tanh(r / D) / r; d/dt = raw' f + raw f'(r) (raw . raw') / r
            th = math.tanh(r / D)
            f = D * th / r
            k = ((1.0 - th * th) * r - D * th) / (r * r) * (rn * vn + re * ve) / r
            on, oe = rn * f, re * f
            dn, de = vn * f + rn * k, ve * f + re * k
        else:
            on, oe, dn, de = rn, re, vn, ve
        heading = wrap_pi(self._h0 + ry)
        return DockPose(t, self._n0 + on, self._e0 + oe, self._d0, heading, dn, de, vy)

    def _node_triples(self, north: float, east: float, down: float) -> dict[int, tuple[float, float, float]]:
        return BeaconPositions((north, east, down), self._node_off, self._node_ids).triples()

    def node_positions(self, pose: DockPose) -> dict[int, np.ndarray]:
        """True NED positions of the nodes for a pose: the mean-heading layout at the pose's origin (the
        pose's heading does not enter)."""
        return {i: np.array(p) for i, p in self._node_triples(pose.north_m, pose.east_m, pose.down_m).items()}

    # -------------------------------------------------------------------------------------------- step

    def _measure_report(self, pose: DockPose) -> DockReport:
        c = self.config
        z = self._noise.take(3)
        s = c.report_position_sigma_m
        pos = (pose.north_m + s * z[0], pose.east_m + s * z[1], pose.down_m)
        heading = wrap_pi(pose.heading_rad + c.report_heading_sigma_rad * z[2])
        nodes = self._node_triples(*pos)
        return DockReport(
            time_s=pose.time_s + c.report_latency_s,  # replaced by the delivery step's time
            measured_time_s=pose.time_s,
            position_ned=pos,
            heading_rad=heading,
            nodes=tuple((node.id, nodes[node.id]) for node in self._nodes),
            docking_node_id=c.docking_node_id,
            position_sigma_m=s,
            heading_sigma_rad=c.report_heading_sigma_rad,
        )

    def _usbl(self, t: float, pose: DockPose, vehicle_pos_ned: object) -> UsblFix | None:
        u = self.config.usbl
        z = self._usbl_noise.take(5)  # three noises, the dropout draw and the compass's noise
        if type(vehicle_pos_ned) is np.ndarray:
            v = vehicle_pos_ned[:3].tolist()  # type: ignore[index]
        else:
            v = [float(vehicle_pos_ned[i]) for i in range(3)]  # type: ignore[index]
        dn, de, dd = v[0] - pose.north_m, v[1] - pose.east_m, v[2] - pose.down_m
        horiz = math.hypot(dn, de)
        rng = math.hypot(horiz, dd)
        if rng > u.max_range_m or (u.dropout_rate > 0.0 and NormalBlock.uniform(z[3]) < u.dropout_rate):
            return None
        bearing = math.atan2(de, dn) + u.bearing_sigma_rad * z[1]
        elevation = math.atan2(-dd, horiz) + u.elevation_sigma_rad * z[2]
        measured = rng + u.range_sigma_m * z[0]
        if u.outlier_rate > 0.0:
            f = self._fault_rng.random(3)
            if f[0] < u.outlier_rate:
                self.usbl_outliers += 1
                measured += f[1] * u.outlier_range_m
                bearing += (2.0 * f[2] - 1.0) * u.outlier_bearing_rad
        return UsblFix(
            t,
            max(0.0, measured),
            wrap_pi(bearing),
            min(_HALF_PI, max(-_HALF_PI, elevation)),
            u.range_sigma_m,
            u.bearing_sigma_rad,
            u.elevation_sigma_rad,
            wrap_pi(pose.heading_rad + self.config.report_heading_sigma_rad * z[4]),
            self.config.report_heading_sigma_rad,
        )

    def update(self, t: float, vehicle_pos_ned: object) -> DockStep:
        t = float(t)
        if self._t_last is not None and t < self._t_last:
            raise ValueError(f"time went backwards: {t} after {self._t_last}")
        self._t_last = t
        pose = self.pose(t)
        rs = self._report_sched
        if t >= rs._skip_below and rs.due(t):
            rep = self._measure_report(pose)
            loss = self.config.report_loss_rate
            if loss > 0.0 and self._fault_rng.random() < loss:
                self.reports_lost += 1
            else:
                self._reports.append(rep)
        report = None
        reps = self._reports
        if reps and reps[0].time_s <= t + _EPS_S:
            r = reps.popleft()
            report = DockReport(t, r.measured_time_s, r.position_ned, r.heading_rad, r.nodes, r.docking_node_id,
                                r.position_sigma_m, r.heading_sigma_rad)
        usbl = None
        us = self._usbl_sched
        if self.config.usbl.enabled and t >= us._skip_below and us.due(t):
            usbl = self._usbl(t, pose, vehicle_pos_ned)
        latency = self.config.usbl.latency_s
        if latency > 0.0:  # measured now, delivered later (one fix per step at most)
            q = self._usbl_delayed
            if usbl is not None:
                q.append(usbl)
            usbl = q.popleft() if q and q[0].time_s + latency <= t + _EPS_S else None
        nodes = BeaconPositions((pose.north_m, pose.east_m, pose.down_m), self._node_off, self._node_ids)
        return DockStep(pose, nodes, report, usbl)
