"""The floating docking platform: a moored dock that weathervanes into the mean current and wanders within
bounds, its rigidly attached nodes (LBL transponders), its low-rate acoustic pose report and its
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
for the entry speed relative to the dock). The nodes turn with the dock: with +-20 deg of yaw a node 300 m
away swings by up to +-100 m, at up to about yaw_rad * 300 m * 2 pi / (0.5 wander_time_s).

Reports: every report_period_s (first at t = 0) the dock measures its pose with noise (horizontal position
N(0, report_position_sigma_m^2) per axis, heading N(0, report_heading_sigma^2); depth exact) and sends it;
it is delivered report_latency_s later (at the first step at or after that time), with the node positions
computed rigidly from the noisy pose (so a heading error of 0.5 deg moves the 300 m-away nodes by 2.6 m).

USBL: at rate_hz, when enabled and the vehicle is within max_range_m of the dock origin: slant range,
bearing from north (from the dock towards the vehicle) and elevation (positive when the vehicle is above the
dock, i.e. shallower), each with Gaussian noise; lost in a share dropout_rate of the fixes.

Random streams: the wander parameters and the report noise from `rng` ("dock"), the USBL noise from
`usbl_rng` ("usbl"); fixed numbers of draws per event.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from configs.scenario import DockConfig, Scenario, dock_to_ned, ned_to_dock
from sitl.sensors import RateSchedule, wrap_pi

__all__ = ["DockPose", "DockReport", "UsblFix", "DockStep", "DockPlatform"]

_N_SINES = 4
_EPS_S = 1e-9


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


@dataclass(frozen=True)
class DockStep:
    pose: DockPose
    beacons_ned: dict[int, np.ndarray]  # true node positions (feed LblNetwork.set_beacon_positions)
    report: DockReport | None  # delivered in this step
    usbl: UsblFix | None  # delivered in this step


class DockPlatform:
    """`update(t, vehicle_pos_ned)` once per step (t non-decreasing); `pose(t)` is a pure function."""

    def __init__(
        self, config: DockConfig, rng: np.random.Generator, usbl_rng: np.random.Generator | None = None
    ) -> None:
        self.config = config
        self._rng = rng
        self._usbl_rng = usbl_rng if usbl_rng is not None else rng
        T = float(config.wander_time_s)
        # three channels (north, east, yaw) x four sinusoids
        self._omega = 2.0 * math.pi / (T * np.exp(rng.uniform(math.log(0.5), math.log(2.0), (3, _N_SINES))))
        self._phase = rng.uniform(0.0, 2.0 * math.pi, (3, _N_SINES))
        w = rng.uniform(0.5, 1.0, (3, _N_SINES))
        self._weight = w / w.sum(axis=1, keepdims=True)
        self._nodes = tuple(config.nodes)
        self._node_xyz = np.array([n.position_dock for n in config.nodes], dtype=float)
        self._report_sched = RateSchedule(config.report_period_s)
        self._reports: deque[DockReport] = deque()
        self._usbl_sched = RateSchedule(1.0 / config.usbl.rate_hz)
        self._t_last: float | None = None

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "DockPlatform":
        return cls(scenario.dock, scenario.rng("dock"), scenario.rng("usbl"))

    # -------------------------------------------------------------------------------------------- pose

    def _channels(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        arg = self._omega * t + self._phase
        val = np.sum(self._weight * np.sin(arg), axis=1)
        rate = np.sum(self._weight * self._omega * np.cos(arg), axis=1)
        return val, rate

    def pose(self, t: float) -> DockPose:
        c = self.config
        val, rate = self._channels(float(t))
        raw = 1.5 * c.drift_m * val[:2]
        draw = 1.5 * c.drift_m * rate[:2]
        r = float(np.hypot(*raw))
        if c.drift_m > 0.0 and r > 1e-9 * c.drift_m:
            # offset = raw f(r), f(r) = D tanh(r / D) / r; d/dt = raw' f + raw f'(r) (raw . raw') / r
            th = math.tanh(r / c.drift_m)
            f = c.drift_m * th / r
            df = ((1.0 - th * th) * r - c.drift_m * th) / (r * r)
            off = raw * f
            doff = draw * f + raw * df * float(raw @ draw) / r
        else:
            off, doff = raw, draw
        heading = wrap_pi(c.axis_heading_rad + c.yaw_rad * val[2])
        return DockPose(
            time_s=float(t),
            north_m=c.north_m + float(off[0]),
            east_m=c.east_m + float(off[1]),
            down_m=c.depth_m,
            heading_rad=float(heading),
            north_rate_m_s=float(doff[0]),
            east_rate_m_s=float(doff[1]),
            heading_rate_rad_s=float(c.yaw_rad * rate[2]),
        )

    def node_positions(self, pose: DockPose) -> dict[int, np.ndarray]:
        """True NED positions of the nodes for a pose."""
        pts = pose.to_ned(self._node_xyz)
        return {n.id: pts[i] for i, n in enumerate(self._nodes)}

    # -------------------------------------------------------------------------------------------- step

    def _measure_report(self, pose: DockPose) -> DockReport:
        c = self.config
        n = self._rng.standard_normal(3)
        pos = pose.position_ned + np.array([c.report_position_sigma_m * n[0], c.report_position_sigma_m * n[1], 0.0])
        heading = float(wrap_pi(pose.heading_rad + c.report_heading_sigma_rad * n[2]))
        pts = dock_to_ned(self._node_xyz, pos, heading)
        return DockReport(
            time_s=pose.time_s + c.report_latency_s,  # replaced by the delivery step's time
            measured_time_s=pose.time_s,
            position_ned=(float(pos[0]), float(pos[1]), float(pos[2])),
            heading_rad=heading,
            nodes=tuple((node.id, tuple(float(v) for v in pts[i])) for i, node in enumerate(self._nodes)),
            docking_node_id=c.docking_node_id,
            position_sigma_m=c.report_position_sigma_m,
            heading_sigma_rad=c.report_heading_sigma_rad,
        )

    def _usbl(self, t: float, pose: DockPose, vehicle_pos_ned: np.ndarray) -> UsblFix | None:
        u = self.config.usbl
        if not u.enabled or not self._usbl_sched.due(t):
            return None
        n = self._usbl_rng.standard_normal(3)
        u_drop = self._usbl_rng.random()
        d = vehicle_pos_ned - pose.position_ned
        rng = float(np.linalg.norm(d))
        if rng > u.max_range_m or u_drop < u.dropout_rate:
            return None
        bearing = math.atan2(d[1], d[0])
        elevation = math.atan2(-d[2], math.hypot(d[0], d[1]))
        return UsblFix(
            time_s=t,
            range_m=max(0.0, rng + u.range_sigma_m * n[0]),
            bearing_rad=float(wrap_pi(bearing + u.bearing_sigma_rad * n[1])),
            elevation_rad=float(np.clip(elevation + u.elevation_sigma_rad * n[2], -math.pi / 2, math.pi / 2)),
            range_sigma_m=u.range_sigma_m,
            bearing_sigma_rad=u.bearing_sigma_rad,
            elevation_sigma_rad=u.elevation_sigma_rad,
        )

    def update(self, t: float, vehicle_pos_ned: object) -> DockStep:
        t = float(t)
        if self._t_last is not None and t < self._t_last:
            raise ValueError(f"time went backwards: {t} after {self._t_last}")
        self._t_last = t
        pose = self.pose(t)
        if self._report_sched.due(t):
            self._reports.append(self._measure_report(pose))
        report = None
        if self._reports and self._reports[0].time_s <= t + _EPS_S:
            r = self._reports.popleft()
            report = replace(r, time_s=t)
        vpos = np.asarray(vehicle_pos_ned, dtype=float)[:3]
        return DockStep(pose, self.node_positions(pose), report, self._usbl(t, pose, vpos))
