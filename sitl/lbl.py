"""Long-baseline acoustic network: the vehicle interrogates every beacon once per ping cycle and measures the
two-way travel time (TWTT) of each reply.

Timing (vehicle and beacons move while the sound travels): a ping sent at t_p from p(t_p) reaches beacon b
at t_b with c (t_b - t_p) = |b(t_b) - p(t_p)|; the beacon answers at once (zero turnaround) and the reply
reaches the vehicle at t_r with c (t_r - t_b) = |p(t_r) - b(t_b)|, so

    c (t_r - t_p) = |b(t_b) - p(t_p)| + |p(t_r) - b(t_b)|      (for a fixed beacon: b(t_b) = b).

The network is given the true vehicle position (and, via set_beacon_positions, the beacons') once per step,
so each pending reply checks at every step whether its outgoing leg, then its return leg, has arrived:
f_out(t) = c (t - t_p) - |b(t) - p(t_p)| >= 0, then f_ret(t) = c (t - t_b) - |p(t) - b(t_b)| >= 0. Each
root is interpolated linearly between the two steps that bracket it (positions too), which is exact for a
fixed beacon and a vehicle moving in straight lines between steps (f changes at about c, so the root is well
conditioned); both legs may fall within one step (ranges under c dt / 2 = 15 m at 0.02 s). The reply is
delivered in the step in which it arrives, stamped with that step's time (reception time, within one step
after the true arrival t_r), and TWTT = t_r - t_p.

Measurement: one-way range c TWTT / 2 + N(0, sigma^2), plus, in a share outlier_rate of the delivered
replies, a gross error uniform in [outlier_min_m, outlier_max_m] (DUNE style: multipath, always long);
a share dropout_rate of the replies is lost, and beacons farther than max_range_m at the ping do not answer.
Every (ping, beacon) pair draws the same four random numbers whether or not it is used, so streams stay
aligned when rates change.

Beacon positions: `set_beacon_positions` moves the true transponders (the dock's nodes move with it; call it
before `update` in each step); `publish_beacon_positions` sets the positions that measurements carry (what a
navigator is told), which start as the configured ones (for dock nodes: at the dock's mean pose) and change
only when published.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from configs.scenario import LblConfig, Scenario
from sitl.sensors import RateSchedule

__all__ = ["LblRange", "LblNetwork"]


@dataclass(frozen=True)
class LblRange:
    """One delivered LBL reply. The truth_* fields are for logs and tests only: never send them to the
    autopilot."""

    beacon_id: int
    range_m: float  # measured one-way range c TWTT / 2 (+ noise, + outlier)
    sigma_m: float  # the configured range noise
    time_s: float  # reception time: the step in which the reply arrived
    ping_time_s: float
    beacon_pos_ned: tuple[float, float, float]  # the beacon's published position
    truth_range_m: float  # c * true TWTT / 2
    truth_twtt_s: float
    truth_outlier: bool


@dataclass
class _Pending:
    beacon_id: int
    ping_time_s: float
    ping_pos: np.ndarray  # vehicle position at the ping
    noise_m: float
    outlier_m: float  # the gross error added (0 when not an outlier)
    is_outlier: bool
    f_prev: float  # the active leg's f at the previous step
    b_prev: np.ndarray  # the beacon's position at the previous step (outgoing leg)
    t_beacon: float = math.nan  # reception at the beacon (nan while the ping travels out)
    b_reply: np.ndarray | None = None  # the beacon's position when it replied


class LblNetwork:
    """`update(t, vehicle_pos_ned)` once per step (t non-decreasing) -> the replies delivered at t."""

    def __init__(self, config: LblConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._c = float(config.sound_speed_m_s)
        self._ids = tuple(b.id for b in config.beacons)
        self._true = {b.id: np.array(b.position_ned, dtype=float) for b in config.beacons}
        self._published = {b.id: tuple(float(v) for v in b.position_ned) for b in config.beacons}
        self._sched = RateSchedule(config.ping_period_s)
        self._pending: list[_Pending] = []
        self._t_last: float | None = None
        self._p_last: np.ndarray | None = None
        self.pings = 0

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "LblNetwork":
        return cls(scenario.lbl, scenario.rng("lbl"))

    @property
    def beacon_ids(self) -> tuple[int, ...]:
        return self._ids

    def beacon_positions(self) -> dict[int, np.ndarray]:
        """The true beacon positions (NED)."""
        return {i: p.copy() for i, p in self._true.items()}

    def set_beacon_positions(self, positions: Mapping[int, object]) -> None:
        """Move (some of) the true transponders: {beacon id: NED position (3,)}."""
        for bid, pos in positions.items():
            if bid not in self._true:
                raise KeyError(f"unknown beacon id {bid}; known: {self._ids}")
            p = np.asarray(pos, dtype=float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise ValueError(f"beacon {bid}: expected a finite NED position (3,), got {pos!r}")
            self._true[bid] = p.copy()

    def publish_beacon_positions(self, positions: Mapping[int, object]) -> None:
        """Set the positions that later measurements carry as the beacons' published positions."""
        for bid, pos in positions.items():
            if bid not in self._published:
                raise KeyError(f"unknown beacon id {bid}; known: {self._ids}")
            p = np.asarray(pos, dtype=float)
            if p.shape != (3,):
                raise ValueError(f"beacon {bid}: expected an NED position (3,), got {pos!r}")
            self._published[bid] = (float(p[0]), float(p[1]), float(p[2]))

    @property
    def pending(self) -> int:
        """Replies still travelling."""
        return len(self._pending)

    def update(self, t: float, vehicle_pos_ned: object) -> list[LblRange]:
        t = float(t)
        if self._t_last is not None and t < self._t_last:
            raise ValueError(f"time went backwards: {t} after {self._t_last}")
        p = np.asarray(vehicle_pos_ned, dtype=float)[:3].copy()
        t_prev = self._t_last if self._t_last is not None else t
        p_prev = self._p_last if self._p_last is not None else p
        self._t_last, self._p_last = t, p
        c, cfg = self._c, self.config
        out: list[LblRange] = []
        still: list[_Pending] = []
        for r in self._pending:
            if r.b_reply is None:  # outgoing leg
                b_now = self._true[r.beacon_id]
                f = c * (t - r.ping_time_s) - float(np.linalg.norm(b_now - r.ping_pos))
                if f < 0.0:
                    r.f_prev, r.b_prev = f, b_now
                    still.append(r)
                    continue
                frac = (-r.f_prev) / (f - r.f_prev) if f > r.f_prev else 1.0
                r.t_beacon = t_prev + frac * (t - t_prev)
                r.b_reply = r.b_prev + frac * (b_now - r.b_prev)
                # the return leg's f at the previous step (negative: the reply had not left yet)
                r.f_prev = c * (t_prev - r.t_beacon) - float(np.linalg.norm(p_prev - r.b_reply))
            g = c * (t - r.t_beacon) - float(np.linalg.norm(p - r.b_reply))
            if g < 0.0:
                r.f_prev = g
                still.append(r)
                continue
            frac = (-r.f_prev) / (g - r.f_prev) if g > r.f_prev else 1.0
            twtt = t_prev + frac * (t - t_prev) - r.ping_time_s
            true_range = 0.5 * c * twtt
            out.append(
                LblRange(
                    beacon_id=r.beacon_id,
                    range_m=true_range + r.noise_m + r.outlier_m,
                    sigma_m=cfg.range_sigma_m,
                    time_s=t,
                    ping_time_s=r.ping_time_s,
                    beacon_pos_ned=self._published[r.beacon_id],
                    truth_range_m=true_range,
                    truth_twtt_s=twtt,
                    truth_outlier=r.is_outlier,
                )
            )
        self._pending = still
        if self._sched.due(t):
            self.pings += 1
            for bid in self._ids:
                u_drop, n = self._rng.random(), self._rng.standard_normal()
                u_out, u_mag = self._rng.random(), self._rng.random()
                b = self._true[bid]
                d = float(np.linalg.norm(b - p))
                if d > cfg.max_range_m or u_drop < cfg.dropout_rate:
                    continue
                is_out = u_out < cfg.outlier_rate
                gross = cfg.outlier_min_m + u_mag * (cfg.outlier_max_m - cfg.outlier_min_m) if is_out else 0.0
                self._pending.append(_Pending(bid, t, p, cfg.range_sigma_m * n, gross, is_out, -d, b))
        return out
