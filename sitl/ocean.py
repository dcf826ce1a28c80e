"""Ocean current: a constant part plus a first-order Gauss-Markov (Ornstein-Uhlenbeck) part per horizontal
axis, discretised exactly for any step.

    b_dot = -b / tau + w,   stationary std sigma
    b(t + dt) = a b(t) + sigma sqrt(1 - a^2) n,   a = exp(-dt / tau),   n ~ N(0, 1)

so the variance stays sigma^2 and the autocorrelation is exp(-|lag| / tau) whatever the step. The process
starts from its stationary distribution (b(0) ~ N(0, sigma^2)), so there is no transient. Pure: time is an
argument, randomness comes from the Generator handed in (two normals per advancing step, drawn in blocks);
no I/O, no clock. The per-step path is plain floats; a and sqrt(1 - a^2) are kept for the last step size.
"""
from __future__ import annotations

import math

import numpy as np

from configs.scenario import CurrentConfig, Scenario
from sitl.sensors import NormalBlock

__all__ = ["OceanCurrent"]


class OceanCurrent:
    """The current over time. `update(t)` with non-decreasing t returns the NED water velocity (3,) at t
    (vertical component 0)."""

    def __init__(self, config: CurrentConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._noise = NormalBlock(rng, 1024)
        self.mean_ned = config.mean_ned
        self._mean = tuple(float(v) for v in self.mean_ned)
        self._sigma = float(config.gm_sigma_m_s)
        self._tau = float(config.gm_tau_s)
        if self._sigma > 0.0:
            z = self._noise.take(2)
            self._b0, self._b1 = self._sigma * z[0], self._sigma * z[1]
        else:
            self._b0 = self._b1 = 0.0
        self._t: float | None = None
        self._dt = math.nan  # the step size a and k belong to
        self._a = self._k = 0.0

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> OceanCurrent:
        return cls(scenario.current, scenario.rng("current"))

    @property
    def gauss_markov_part(self) -> np.ndarray:
        """The current Gauss-Markov part (north, east), m/s."""
        return np.array([self._b0, self._b1])

    def update(self, t: float) -> np.ndarray:
        """Advance the Gauss-Markov part to time t (s) and return the current (north, east, 0) in m/s."""
        t = float(t)
        if self._t is None:
            self._t = t
        dt = t - self._t
        if dt < 0.0:
            raise ValueError(f"time went backwards: {t} after {self._t}")
        if dt > 0.0 and self._sigma > 0.0:
            if dt != self._dt:
                a = math.exp(-dt / self._tau)
                self._dt, self._a, self._k = dt, a, self._sigma * math.sqrt(max(0.0, 1.0 - a * a))
            a, k = self._a, self._k
            z = self._noise.take(2)
            self._b0 = a * self._b0 + k * z[0]
            self._b1 = a * self._b1 + k * z[1]
        self._t = t
        m = self._mean
        return np.array((m[0] + self._b0, m[1] + self._b1, m[2]))
