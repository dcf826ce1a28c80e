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
replies, a gross error uniform in [outlier_min_m, outlier_max_m] (DUNE style: multipath, always long), or,
in a share multipath_share of those outliers, the reply's reflection off the sea surface (z = 0) or the
flat floor (z = water_depth_m), half each: the reply leg travels the image beacon's path, so the one-way
range grows by (|p - b'| - |p - b|) / 2 with b' the beacon mirrored in the surface or the floor (at the
ping's geometry). These are the outliers a gate cannot reject by size: 0.1-1 m (surface) and 2-25 m
(floor, at 50-500 m in 50 m of water), shortest at long range;
a share dropout_rate of the replies is lost, and beacons farther than max_range_m at the ping do not answer.
Every (ping, beacon) pair draws the same four random numbers whether or not it is used, so streams stay
aligned when rates change.

Beacon positions: `set_beacon_positions` moves the true transponders (the dock's nodes move with the dock's
drift; call it before `update` in each step); `publish_beacon_positions` sets the positions that
measurements carry (what a navigator is told), which start as the configured ones (for dock nodes: at the
dock's mean pose) and change only when published. `BeaconPositions` is the read-only mapping the dock hands
over each step ({id: NED array}, nothing computed until read); the network keeps it and takes its float
triples only when it needs the positions.

Speed: plain floats per step; between pings, with no reply travelling, `update` only checks the ping
schedule. The four random numbers of a (ping, beacon) pair are normals from the stream's block (the three
uniforms are Phi of a normal, see sitl.sensors.NormalBlock).
"""
from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from configs.scenario import LblConfig, Scenario
from sitl.sensors import NormalBlock, RateSchedule, fast_frozen_init

__all__ = ["LblRange", "LblNetwork", "BeaconPositions"]

_dist = math.dist


@fast_frozen_init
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


class BeaconPositions(Mapping):
    """Read-only {beacon id: NED position as a numpy array (3,)} for beacons at fixed offsets from a moving
    origin: position = origin + offset, offsets given as (id, d_north, d_east, d_down) and finite. Nothing
    is computed until read (the float triples on first use, an id's array when it is first read);
    LblNetwork.set_beacon_positions keeps the object and takes its triples only when it needs positions."""

    __slots__ = ("_origin", "_offsets", "_ids", "_xyz", "_arrays")

    def __init__(self, origin: tuple[float, float, float], offsets: tuple[tuple[int, float, float, float], ...],
                 ids: tuple[int, ...] | None = None) -> None:
        self._origin = origin
        self._offsets = offsets
        self._ids = ids if ids is not None else tuple(o[0] for o in offsets)
        self._xyz: dict[int, tuple[float, float, float]] | None = None
        self._arrays: dict[int, np.ndarray] | None = None

    def triples(self) -> dict[int, tuple[float, float, float]]:
        """{id: (north, east, down)} as floats (the same dict on every call: do not modify it)."""
        xyz = self._xyz
        if xyz is None:
            n, e, d = self._origin
            xyz = self._xyz = {i: (n + dn, e + de, d + dd) for i, dn, de, dd in self._offsets}
        return xyz

    def __getitem__(self, bid: int) -> np.ndarray:
        arrays = self._arrays
        if arrays is None:
            arrays = self._arrays = {}
        a = arrays.get(bid)
        if a is None:
            a = arrays[bid] = np.array(self.triples()[bid])
        return a

    def __iter__(self) -> Iterator[int]:
        return iter(self._ids)

    def __len__(self) -> int:
        return len(self._ids)

    def __contains__(self, bid: object) -> bool:
        return bid in self.triples()

    def __repr__(self) -> str:
        return f"BeaconPositions({self.triples()!r})"


class _Pending:
    __slots__ = ("beacon_id", "ping_time_s", "ping_pos", "noise_m", "outlier_m", "is_outlier", "f_prev", "b_prev",
                 "t_beacon", "b_reply")

    def __init__(self, beacon_id: int, ping_time_s: float, ping_pos: tuple, noise_m: float, outlier_m: float,
                 is_outlier: bool, f_prev: float, b_prev: tuple) -> None:
        self.beacon_id = beacon_id
        self.ping_time_s = ping_time_s
        self.ping_pos = ping_pos  # vehicle position at the ping
        self.noise_m = noise_m
        self.outlier_m = outlier_m  # the gross error added (0 when not an outlier)
        self.is_outlier = is_outlier
        self.f_prev = f_prev  # the active leg's f at the previous step
        self.b_prev = b_prev  # the beacon's position at the previous step (outgoing leg)
        self.t_beacon = math.nan  # reception at the beacon (nan while the ping travels out)
        self.b_reply: tuple | None = None  # the beacon's position when it replied


def _triple(pos: object, what: str, finite: bool = True) -> tuple[float, float, float]:
    v = np.asarray(pos, dtype=float)
    if v.shape != (3,):
        raise ValueError(f"{what}: expected {'a finite' if finite else 'an'} NED position (3,), got {pos!r}")
    a, b, c = v.tolist()
    if finite and not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        raise ValueError(f"{what}: expected a finite NED position (3,), got {pos!r}")
    return (a, b, c)


def _position(p: object) -> tuple[float, float, float]:
    """The first three entries of a position as floats."""
    if type(p) is np.ndarray:
        v = p[:3].tolist()  # type: ignore[index]
        return (float(v[0]), float(v[1]), float(v[2]))
    return (float(p[0]), float(p[1]), float(p[2]))  # type: ignore[index]


def _multipath(u: float, share: float, b: tuple, p: tuple, d: float, water_depth_m: float, lo: float,
               span: float) -> float:
    """The error of one outlier from its uniform draw u: u < share/2 a surface reflection of the reply,
    u < share a floor reflection, else a uniform gross error (u rescaled to [0, 1))."""
    if u >= share:
        return lo + (u - share) / (1.0 - share) * span
    mirror_z = -b[2] if u < 0.5 * share else 2.0 * water_depth_m - b[2]
    return 0.5 * (_dist((b[0], b[1], mirror_z), p) - d)


class LblNetwork:
    """`update(t, vehicle_pos_ned)` once per step (t non-decreasing) -> the replies delivered at t."""

    def __init__(self, config: LblConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._noise = NormalBlock(rng, 256)
        self._c = float(config.sound_speed_m_s)
        self._ids = tuple(b.id for b in config.beacons)
        self._true: dict[int, tuple[float, float, float]] = {
            b.id: tuple(float(v) for v in b.position_ned) for b in config.beacons  # type: ignore[misc]
        }
        self._published = dict(self._true)
        self._lazy: BeaconPositions | None = None  # handed over by set_beacon_positions, not applied yet
        self._checked_ids: tuple[int, ...] | None = None
        self._sched = RateSchedule(config.ping_period_s)
        self._pending: list[_Pending] = []
        self._t_last: float | None = None
        self._p_last: tuple[float, float, float] | None = None
        self.pings = 0

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> LblNetwork:
        return cls(scenario.lbl, scenario.rng("lbl"))

    @property
    def beacon_ids(self) -> tuple[int, ...]:
        return self._ids

    def beacon_positions(self) -> dict[int, np.ndarray]:
        """The true beacon positions (NED)."""
        return {i: np.array(p) for i, p in self._positions().items()}

    def _positions(self) -> dict[int, tuple[float, float, float]]:
        """The true positions, after applying a BeaconPositions handed over and not read yet."""
        lazy = self._lazy
        if lazy is not None:
            self._true.update(lazy.triples())
            self._lazy = None
        return self._true

    def set_beacon_positions(self, positions: Mapping[int, object]) -> None:
        """Move (some of) the true transponders: {beacon id: NED position (3,)}."""
        true = self._true
        if type(positions) is BeaconPositions:
            ids = positions._ids
            if ids is not self._checked_ids:
                for bid in ids:
                    if bid not in true:
                        raise KeyError(f"unknown beacon id {bid}; known: {self._ids}")
                self._checked_ids = ids
            if self._lazy is not None and self._lazy._ids is not ids:
                self._positions()  # an earlier hand-over for other ids
            self._lazy = positions  # read when needed (a ping, or a ping travelling out)
            return
        true = self._positions()
        for bid, pos in positions.items():
            if bid not in true:
                raise KeyError(f"unknown beacon id {bid}; known: {self._ids}")
            true[bid] = _triple(pos, f"beacon {bid}")

    def publish_beacon_positions(self, positions: Mapping[int, object]) -> None:
        """Set the positions that later measurements carry as the beacons' published positions."""
        for bid, pos in positions.items():
            if bid not in self._published:
                raise KeyError(f"unknown beacon id {bid}; known: {self._ids}")
            self._published[bid] = _triple(pos, f"beacon {bid}", finite=False)

    @property
    def pending(self) -> int:
        """Replies still travelling."""
        return len(self._pending)

    def update(self, t: float, vehicle_pos_ned: object) -> list[LblRange]:
        t = float(t)
        t_prev = self._t_last
        if t_prev is not None and t < t_prev:
            raise ValueError(f"time went backwards: {t} after {t_prev}")
        p = _position(vehicle_pos_ned)
        sched = self._sched
        due = t >= sched._skip_below and sched.due(t)
        pending = self._pending
        if not pending and not due:
            self._t_last, self._p_last = t, p
            return []
        if t_prev is None:
            t_prev = t
        p_prev = self._p_last if self._p_last is not None else p
        self._t_last, self._p_last = t, p
        c, cfg, true = self._c, self.config, self._positions()
        out: list[LblRange] = []
        if pending:
            still: list[_Pending] = []
            dt = t - t_prev
            for r in pending:
                if r.b_reply is None:  # outgoing leg
                    b_now = true[r.beacon_id]
                    f = c * (t - r.ping_time_s) - _dist(b_now, r.ping_pos)
                    if f < 0.0:
                        r.f_prev, r.b_prev = f, b_now
                        still.append(r)
                        continue
                    fp = r.f_prev
                    frac = (-fp) / (f - fp) if f > fp else 1.0
                    r.t_beacon = t_prev + frac * dt
                    bp = r.b_prev
                    r.b_reply = (bp[0] + frac * (b_now[0] - bp[0]), bp[1] + frac * (b_now[1] - bp[1]),
                                 bp[2] + frac * (b_now[2] - bp[2]))
                    # the return leg's f at the previous step (negative: the reply had not left yet)
                    r.f_prev = c * (t_prev - r.t_beacon) - _dist(p_prev, r.b_reply)
                g = c * (t - r.t_beacon) - _dist(p, r.b_reply)
                if g < 0.0:
                    r.f_prev = g
                    still.append(r)
                    continue
                fp = r.f_prev
                frac = (-fp) / (g - fp) if g > fp else 1.0
                twtt = t_prev + frac * dt - r.ping_time_s
                true_range = 0.5 * c * twtt
                out.append(LblRange(r.beacon_id, true_range + r.noise_m + r.outlier_m, cfg.range_sigma_m, t,
                                    r.ping_time_s, self._published[r.beacon_id], true_range, twtt, r.is_outlier))
            self._pending = still
        if due:
            self.pings += 1
            uniform = NormalBlock.uniform
            take = self._noise.take
            drop, out_rate, sigma = cfg.dropout_rate, cfg.outlier_rate, cfg.range_sigma_m
            lo, span = cfg.outlier_min_m, cfg.outlier_max_m - cfg.outlier_min_m
            share = cfg.multipath_share
            for bid in self._ids:
                z_drop, n, z_out, z_mag = take(4)  # four numbers per (ping, beacon), used or not
                b = true[bid]
                d = _dist(b, p)
                if d > cfg.max_range_m or (drop > 0.0 and uniform(z_drop) < drop):
                    continue
                is_out = out_rate > 0.0 and uniform(z_out) < out_rate
                if not is_out:
                    gross = 0.0
                elif share > 0.0:
                    gross = _multipath(uniform(z_mag), share, b, p, d, cfg.water_depth_m, lo, span)
                else:
                    gross = lo + uniform(z_mag) * span
                self._pending.append(_Pending(bid, t, p, sigma * n, gross, is_out, -d, b))
        return out
