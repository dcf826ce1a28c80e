"""Vehicle sensors of the simulator: AHRS, depth (pressure) sensor and DVL. Truth in, measurement out.

Each sensor has a rate; `update(t, x)` is called once per simulation step with the step time and the true
state x (the 6-DOF layout: nu = x[0:6] = u v w p q r, body velocity over ground; eta = x[6:12] = north,
east, down, phi, theta, psi) and returns a measurement stamped with t when one is due, else None.
A sensor of rate f is due at the first step at or after each k / f (k = 0, 1, ...): with a step that
divides 1 / f it delivers exactly f samples per second; a sensor faster than the step delivers one sample
per step (the loader refuses such rates).

Pure and deterministic: the noise comes from the Generator handed in (one stream per sensor), drawn in a
fixed number per sample whatever the settings, so changing one noise level never shifts another stream.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from configs.scenario import AhrsConfig, DepthSensorConfig, DvlConfig, Scenario, SensorsConfig

__all__ = [
    "RateSchedule",
    "wrap_pi",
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


def wrap_pi(a: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class RateSchedule:
    """Due at the first step at or after each k * period + offset (k = 0, 1, ...); missed slots are skipped
    (at most one event per call)."""

    def __init__(self, period_s: float, offset_s: float = 0.0) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period must be > 0, got {period_s}")
        self.period_s = float(period_s)
        self.offset_s = float(offset_s)
        self._k = 0

    def due(self, t: float) -> bool:
        n = math.floor((t - self.offset_s + _EPS_S) / self.period_s)
        if n >= self._k:
            self._k = n + 1
            return True
        return False


def _state(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=float)
    if x.shape[0] < 12:
        raise ValueError(f"the state needs at least 12 entries (nu, eta), got {x.shape}")
    return x[0:6], x[6:12]


# ------------------------------------------------------------------------------------------------ AHRS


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
    turn-on draw N(0, bias_sigma)) and, if configured, a random walk (std walk * sqrt(elapsed s))."""

    def __init__(self, config: AhrsConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._sched = RateSchedule(1.0 / config.rate_hz)
        self._angle_sigma = np.array(config.angle_sigma_rad)
        self._rate_sigma = np.array(config.rate_sigma_rad_s)
        self._angle_walk = np.array(config.angle_bias_walk_rad_sqrt_s)
        self._rate_walk = np.array(config.rate_bias_walk_rad_s_sqrt_s)
        turn_on = rng.standard_normal(6)
        self.angle_bias = np.array(config.angle_bias_rad) + np.array(config.angle_bias_sigma_rad) * turn_on[:3]
        self.rate_bias = np.array(config.rate_bias_rad_s) + np.array(config.rate_bias_sigma_rad_s) * turn_on[3:]
        self._t_last: float | None = None

    def update(self, t: float, x: np.ndarray) -> AhrsSample | None:
        if not self._sched.due(t):
            return None
        nu, eta = _state(x)
        n = self._rng.standard_normal(12)  # angle noise, rate noise, angle walk, rate walk
        if self._t_last is not None:
            root = math.sqrt(max(0.0, t - self._t_last))
            self.angle_bias = self.angle_bias + self._angle_walk * root * n[6:9]
            self.rate_bias = self.rate_bias + self._rate_walk * root * n[9:12]
        self._t_last = float(t)
        ang = eta[3:6] + self.angle_bias + self._angle_sigma * n[0:3]
        rate = nu[3:6] + self.rate_bias + self._rate_sigma * n[3:6]
        ang = wrap_pi(ang)
        a, w = (float(v) for v in ang), (float(v) for v in rate)
        return AhrsSample(float(t), *a, *w)


# ------------------------------------------------------------------------------------------------ depth


@dataclass(frozen=True)
class DepthSample:
    time_s: float
    pressure_hpa: float  # absolute: atmosphere + rho g depth / 100, with noise
    depth_m: float  # the depth that pressure implies with the sensor's rho and g
    sigma_hpa: float
    sigma_m: float


class DepthSensor:
    """Absolute pressure p = p_atm + rho g max(depth, 0) / 100 hPa plus white noise, and the implied depth."""

    def __init__(self, config: DepthSensorConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._sched = RateSchedule(1.0 / config.rate_hz)
        self._hpa_per_m = config.rho_kg_m3 * config.g_m_s2 / 100.0

    def update(self, t: float, x: np.ndarray) -> DepthSample | None:
        if not self._sched.due(t):
            return None
        _, eta = _state(x)
        c = self.config
        p = c.atmosphere_hpa + self._hpa_per_m * max(float(eta[2]), 0.0) + c.sigma_hpa * self._rng.standard_normal()
        k = self._hpa_per_m
        return DepthSample(float(t), p, (p - c.atmosphere_hpa) / k, c.sigma_hpa, c.sigma_hpa / k)


# ------------------------------------------------------------------------------------------------ DVL


@dataclass(frozen=True)
class DvlSample:
    time_s: float
    velocity_body_m_s: tuple[float, float, float]  # u v w over ground, body axes; NaN when not valid
    valid: bool  # bottom lock
    altitude_m: float  # above the flat sea floor; NaN when not valid
    sigma_m_s: float


class Dvl:
    """Body-frame velocity over ground plus white noise per axis. Bottom lock needs an altitude (water depth
    minus vehicle depth) within [min_altitude_m, max_altitude_m]; it is also lost at random in a share
    lock_loss_rate of the samples. Without lock the sample has valid=False and NaN velocity and altitude."""

    def __init__(self, config: DvlConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._sched = RateSchedule(1.0 / config.rate_hz)

    def update(self, t: float, x: np.ndarray) -> DvlSample | None:
        if not self._sched.due(t):
            return None
        nu, eta = _state(x)
        c = self.config
        n = self._rng.standard_normal(3)
        u_loss = self._rng.random()
        alt = c.water_depth_m - float(eta[2])
        valid = c.min_altitude_m <= alt <= c.max_altitude_m and u_loss >= c.lock_loss_rate
        if not valid:
            return DvlSample(float(t), (math.nan, math.nan, math.nan), False, math.nan, c.sigma_m_s)
        v = nu[0:3] + c.sigma_m_s * n
        return DvlSample(float(t), (float(v[0]), float(v[1]), float(v[2])), True, alt, c.sigma_m_s)


# ------------------------------------------------------------------------------------------------ suite


@dataclass(frozen=True)
class SensorReadings:
    ahrs: AhrsSample | None
    depth: DepthSample | None
    dvl: DvlSample | None


class SensorSuite:
    """The three vehicle sensors, each with its own random stream."""

    def __init__(
        self,
        config: SensorsConfig,
        ahrs_rng: np.random.Generator,
        depth_rng: np.random.Generator,
        dvl_rng: np.random.Generator,
    ) -> None:
        self.ahrs = Ahrs(config.ahrs, ahrs_rng)
        self.depth = DepthSensor(config.depth, depth_rng)
        self.dvl = Dvl(config.dvl, dvl_rng)

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "SensorSuite":
        return cls(scenario.sensors, scenario.rng("ahrs"), scenario.rng("depth"), scenario.rng("dvl"))

    def update(self, t: float, x: np.ndarray) -> SensorReadings:
        return SensorReadings(self.ahrs.update(t, x), self.depth.update(t, x), self.dvl.update(t, x))
