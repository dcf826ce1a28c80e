"""Vehicle sensors of the simulator: AHRS, depth (pressure) sensor and DVL. Truth in, measurement out.

Each sensor has a rate; `update(t, x)` is called once per simulation step with the step time and the true
state x (the 6-DOF layout: nu = x[0:6] = u v w p q r, body velocity over ground; eta = x[6:12] = north,
east, down, phi, theta, psi) and returns a measurement stamped with t when one is due, else None.
A sensor of rate f is due at the first step at or after each k / f (k = 0, 1, ...): with a step that
divides 1 / f it delivers exactly f samples per second; a sensor faster than the step delivers one sample
per step (the loader refuses such rates).

Pure and deterministic: the noise comes from the Generator handed in (one stream per sensor), drawn in a
fixed number per sample whatever the settings, so changing one noise level never shifts another stream.

Speed (the whole environment runs once per 0.02 s step and must cost a few microseconds): the per-step path
uses plain Python floats and `math`, never small numpy arrays. Random numbers come from `NormalBlock`, which
draws standard normals from a stream's Generator in blocks and hands them out one by one (uniform numbers are
made from normals, u = Phi(z), so one block buffer serves a stream); the numbers a stream hands out are its
Generator's standard-normal sequence in order, whatever the block size. The helpers shared by the
environment modules (RateSchedule, wrap_pi, NormalBlock, fast_frozen_init) live here.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from configs.scenario import AhrsConfig, DepthSensorConfig, DvlConfig, Scenario, SensorsConfig
from geometry.angles import wrap_pi
from sitl.vehicle.kinematics import rotation_body_to_ned

__all__ = [
    "RateSchedule",
    "NormalBlock",
    "fast_frozen_init",
    "state_list",
    "AhrsSample",
    "DepthSample",
    "DvlSample",
    "Ahrs",
    "DepthSensor",
    "Dvl",
    "SensorReadings",
    "SensorSuite",
]

_EPS_S = 1e-9
_INV_SQRT2 = 1.0 / math.sqrt(2.0)


def fast_frozen_init(cls: type[Any]) -> type:
    """Class decorator for a frozen dataclass (put it above @dataclass(frozen=True)): replaces the generated
    __init__, which sets each field through object.__setattr__ (about 0.15 us a field), by one that sets the
    instance __dict__ at once. Same signature, defaults, equality, hash, repr and immutability; for the
    result objects built in every simulation step."""
    fields = dataclasses.fields(cls)
    ns: dict = {"__sa": object.__setattr__}
    params = []
    for f in fields:
        if f.default_factory is not dataclasses.MISSING or not f.init:
            raise TypeError(f"{cls.__name__}.{f.name}: fast_frozen_init supports plain fields with plain defaults")
        if f.default is dataclasses.MISSING:
            params.append(f.name)
        else:
            ns[f"__default_{f.name}"] = f.default
            params.append(f"{f.name}=__default_{f.name}")
    body = ", ".join(f"{f.name!r}: {f.name}" for f in fields)
    src = f"def __init__(self, {', '.join(params)}):\n    __sa(self, '__dict__', {{{body}}})\n"
    exec(src, ns)  # noqa: S102 - generated from the dataclass' own field names, as dataclasses does
    init = ns["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    cls.__init__ = init
    return cls


def state_list(x: object, n: int = 12) -> list:
    """The first entries of a state vector as a list of Python floats (one C call for a numpy array)."""
    xs = x.tolist() if type(x) is np.ndarray else [float(v) for v in x]  # type: ignore[attr-defined, union-attr]
    if len(xs) < n:
        raise ValueError(f"the state needs at least {n} entries, got {len(xs)}")
    return xs


class RateSchedule:
    """Due at the first step at or after each k * period + offset (k = 0, 1, ...); missed slots are skipped
    (at most one event per call). A call before the next slot costs one comparison."""

    __slots__ = ("period_s", "offset_s", "_k", "_skip_below")

    def __init__(self, period_s: float, offset_s: float = 0.0) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period must be > 0, got {period_s}")
        self.period_s = float(period_s)
        self.offset_s = float(offset_s)
        self._k = 0
        self._skip_below = self._threshold()

    def _threshold(self) -> float:
        # below this t the exact test floor((t - offset + eps) / period) >= k cannot hold (margin far above
        # the rounding of the division)
        base = self.offset_s + self._k * self.period_s
        return base - _EPS_S - 1e-6 * self.period_s - 1e-12 * abs(base) - 1e-12

    def due(self, t: float) -> bool:
        if t < self._skip_below:
            return False
        n = math.floor((t - self.offset_s + _EPS_S) / self.period_s)
        if n >= self._k:
            self._k = n + 1
            self._skip_below = self._threshold()
            return True
        return False


class NormalBlock:
    """Standard normal numbers from one Generator, drawn `size` at a time and handed out in order (the
    sequence is the Generator's standard_normal stream whatever the block size). `take(k)` returns the next
    k as a list of floats; `uniform(z)` maps a standard normal to a uniform number in (0, 1)."""

    __slots__ = ("_rng", "_size", "_buf", "_i")

    def __init__(self, rng: np.random.Generator, size: int = 1024) -> None:
        if size < 1:
            raise ValueError(f"block size must be >= 1, got {size}")
        self._rng = rng
        self._size = int(size)
        self._buf: list[float] = []
        self._i = 0

    def take(self, k: int) -> list[float]:
        i = self._i
        j = i + k
        buf = self._buf
        if j > len(buf):
            buf = self._buf = buf[i:] + self._rng.standard_normal(max(self._size, k)).tolist()
            i, j = 0, k
        self._i = j
        return buf[i:j]

    def one(self) -> float:
        i = self._i
        if i >= len(self._buf):
            self._buf = self._rng.standard_normal(self._size).tolist()
            i = 0
        self._i = i + 1
        return self._buf[i]

    @staticmethod
    def uniform(z: float) -> float:
        """Phi(z): uniform in (0, 1) for a standard normal z (erfc keeps the lower tail accurate)."""
        return 0.5 * math.erfc(-z * _INV_SQRT2)


# ------------------------------------------------------------------------------------------------ AHRS


@fast_frozen_init
@dataclass(frozen=True)
class AhrsSample:
    time_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float  # wrapped to [-pi, pi)
    p_rad_s: float
    q_rad_s: float
    r_rad_s: float


class Ahrs:
    """Roll, pitch, yaw and body rates with white noise plus a bias per axis: constant (config value plus a
    turn-on draw N(0, bias_sigma)) and, if configured, a random walk (std walk * sqrt(elapsed s)). Twelve
    normals per sample (angle noise, rate noise, angle walk, rate walk) whatever the settings."""

    def __init__(self, config: AhrsConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._noise = NormalBlock(rng, 4096)
        self._sched = RateSchedule(1.0 / config.rate_hz)
        self._angle_sigma = tuple(float(v) for v in config.angle_sigma_rad)
        self._rate_sigma = tuple(float(v) for v in config.rate_sigma_rad_s)
        self._angle_walk = tuple(float(v) for v in config.angle_bias_walk_rad_sqrt_s)
        self._rate_walk = tuple(float(v) for v in config.rate_bias_walk_rad_s_sqrt_s)
        # the random walks that are on: (bias list, axis, walk intensity, index of its normal in a sample)
        self._walks: tuple = ()
        z = self._noise.take(6)
        # constant bias plus the turn-on draw
        self._ab = [b + s * n for b, s, n in zip(config.angle_bias_rad, config.angle_bias_sigma_rad, z[:3])]
        self._rb = [b + s * n for b, s, n in zip(config.rate_bias_rad_s, config.rate_bias_sigma_rad_s, z[3:])]
        self._walks = tuple((self._ab, k, w, 6 + k) for k, w in enumerate(self._angle_walk) if w != 0.0) + tuple(
            (self._rb, k, w, 9 + k) for k, w in enumerate(self._rate_walk) if w != 0.0)
        self._t_last: float | None = None

    @property
    def angle_bias(self) -> np.ndarray:
        """The current roll, pitch, yaw bias (rad)."""
        return np.array(self._ab)

    @property
    def rate_bias(self) -> np.ndarray:
        """The current p, q, r bias (rad/s)."""
        return np.array(self._rb)

    def update(self, t: float, x: np.ndarray) -> AhrsSample | None:
        if t < self._sched._skip_below or not self._sched.due(t):
            return None
        return self._sample(float(t), state_list(x))

    def _sample(self, t: float, xs: list) -> AhrsSample:
        n = self._noise.take(12)
        ab, rb = self._ab, self._rb
        if self._walks and self._t_last is not None:
            root = math.sqrt(max(0.0, t - self._t_last))
            for bias, k, w, j in self._walks:
                bias[k] += w * root * n[j]
        self._t_last = t
        sa, sr = self._angle_sigma, self._rate_sigma
        return AhrsSample(
            t,
            wrap_pi(xs[9] + ab[0] + sa[0] * n[0]),
            wrap_pi(xs[10] + ab[1] + sa[1] * n[1]),
            wrap_pi(xs[11] + ab[2] + sa[2] * n[2]),
            xs[3] + rb[0] + sr[0] * n[3],
            xs[4] + rb[1] + sr[1] * n[4],
            xs[5] + rb[2] + sr[2] * n[5],
        )


# ------------------------------------------------------------------------------------------------ depth


@fast_frozen_init
@dataclass(frozen=True)
class DepthSample:
    time_s: float
    pressure_hpa: float  # absolute: atmosphere + rho g depth / 100, with noise
    depth_m: float  # the depth that pressure implies with the sensor's rho and g
    sigma_hpa: float
    sigma_m: float


class DepthSensor:
    """Absolute pressure p = p_atm + rho g max(depth, 0) / 100 hPa plus white noise, and the implied depth.
    One normal per sample."""

    def __init__(self, config: DepthSensorConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._noise = NormalBlock(rng, 256)
        self._sched = RateSchedule(1.0 / config.rate_hz)
        self._hpa_per_m = config.rho_kg_m3 * config.g_m_s2 / 100.0
        self._p_atm = float(config.atmosphere_hpa)
        self._sigma = float(config.sigma_hpa)
        self._sigma_m = self._sigma / self._hpa_per_m

    def update(self, t: float, x: np.ndarray) -> DepthSample | None:
        if t < self._sched._skip_below or not self._sched.due(t):
            return None
        return self._sample(float(t), state_list(x))

    def _sample(self, t: float, xs: list) -> DepthSample:
        k = self._hpa_per_m
        d = xs[8]
        p = self._p_atm + k * (d if d > 0.0 else 0.0) + self._sigma * self._noise.one()
        return DepthSample(t, p, (p - self._p_atm) / k, self._sigma, self._sigma_m)


# ------------------------------------------------------------------------------------------------ DVL


@fast_frozen_init
@dataclass(frozen=True)
class DvlSample:
    time_s: float
    velocity_body_m_s: tuple[float, float, float]  # u v w over ground, body axes; NaN when not valid
    valid: bool  # bottom lock
    altitude_m: float  # above the flat sea floor; NaN when not valid
    sigma_m_s: float


_NAN3 = (math.nan, math.nan, math.nan)


class Dvl:
    """Body-frame velocity over ground plus white noise per axis. Bottom lock needs an altitude (water depth
    minus vehicle depth) within [min_altitude_m, max_altitude_m]; it is also lost at random in a share
    lock_loss_rate of the samples. Without lock the sample has valid=False and NaN velocity and altitude.
    Four normals per sample (three velocity noises, one made uniform for the lock loss).

    With water_track, every sample also has a water-track one: the velocity through the water (the body
    velocity less the current in body axes, the layer a water-track ping measures against) plus white noise
    water_sigma_m_s, from its own random stream (`water_rng`), so that turning it on leaves every other sample
    as it was. It needs no bottom: it is valid whatever the altitude."""

    def __init__(self, config: DvlConfig, rng: np.random.Generator,
                 water_rng: np.random.Generator | None = None) -> None:
        self.config = config
        self._rng = rng
        self._noise = NormalBlock(rng, 256)
        self._water_noise = NormalBlock(water_rng, 256) if config.water_track and water_rng is not None else None
        self._sched = RateSchedule(1.0 / config.rate_hz)

    def update(self, t: float, x: np.ndarray) -> DvlSample | None:
        if t < self._sched._skip_below or not self._sched.due(t):
            return None
        return self._sample(float(t), state_list(x))

    def _sample(self, t: float, xs: list) -> DvlSample:
        c = self.config
        n = self._noise.take(4)
        alt = c.water_depth_m - xs[8]
        valid = c.min_altitude_m <= alt <= c.max_altitude_m and NormalBlock.uniform(n[3]) >= c.lock_loss_rate
        if not valid:
            return DvlSample(t, _NAN3, False, math.nan, c.sigma_m_s)
        s = c.sigma_m_s
        return DvlSample(t, (xs[0] + s * n[0], xs[1] + s * n[1], xs[2] + s * n[2]), True, alt, s)

    def water_sample(self, t: float, xs: list, current_ned: np.ndarray) -> DvlSample | None:
        """The water-track sample at t (None without water_track): nu_r = nu - R^T c, plus noise."""
        if self._water_noise is None:
            return None
        n = self._water_noise.take(3)
        c_body = rotation_body_to_ned(xs[9], xs[10], xs[11]).T @ np.asarray(current_ned, dtype=float)
        s = self.config.water_sigma_m_s
        return DvlSample(t, (xs[0] - float(c_body[0]) + s * n[0], xs[1] - float(c_body[1]) + s * n[1],
                             xs[2] - float(c_body[2]) + s * n[2]), True, math.nan, s)


# ------------------------------------------------------------------------------------------------ suite


@fast_frozen_init
@dataclass(frozen=True)
class SensorReadings:
    ahrs: AhrsSample | None
    depth: DepthSample | None
    dvl: DvlSample | None
    dvl_water: DvlSample | None = None  # water track, taken with each DVL sample when the DVL has it


class SensorSuite:
    """The three vehicle sensors, each with its own random stream."""

    def __init__(
        self,
        config: SensorsConfig,
        ahrs_rng: np.random.Generator,
        depth_rng: np.random.Generator,
        dvl_rng: np.random.Generator,
        dvl_water_rng: np.random.Generator | None = None,
    ) -> None:
        self.ahrs = Ahrs(config.ahrs, ahrs_rng)
        self.depth = DepthSensor(config.depth, depth_rng)
        self.dvl = Dvl(config.dvl, dvl_rng, dvl_water_rng)
        self._sa, self._sd, self._sv = self.ahrs._sched, self.depth._sched, self.dvl._sched

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> SensorSuite:
        return cls(scenario.sensors, scenario.rng("ahrs"), scenario.rng("depth"), scenario.rng("dvl"),
                   scenario.rng("dvl_water"))

    def update(self, t: float, x: np.ndarray, current_ned: np.ndarray | None = None) -> SensorReadings:
        """The samples due at t; `current_ned` (the water's velocity) for the DVL's water track."""
        t = float(t)
        xs = None
        a = d = v = w = None
        if t >= self._sa._skip_below and self._sa.due(t):
            xs = state_list(x)
            a = self.ahrs._sample(t, xs)
        if t >= self._sd._skip_below and self._sd.due(t):
            xs = xs if xs is not None else state_list(x)
            d = self.depth._sample(t, xs)
        if t >= self._sv._skip_below and self._sv.due(t):
            xs = xs if xs is not None else state_list(x)
            v = self.dvl._sample(t, xs)
            if current_ned is not None:
                w = self.dvl.water_sample(t, xs, current_ned)
        return SensorReadings(a, d, v, w)
