"""Ocean current: a constant part plus a first-order Gauss-Markov (Ornstein-Uhlenbeck) part per horizontal
axis, discretised exactly for any step.

    b_dot = -b / tau + w,   stationary std sigma
    b(t + dt) = a b(t) + sigma sqrt(1 - a^2) n,   a = exp(-dt / tau),   n ~ N(0, 1)

so the variance stays sigma^2 and the autocorrelation is exp(-|lag| / tau) whatever the step. The process
starts from its stationary distribution (b(0) ~ N(0, sigma^2)), so there is no transient. Pure: time is an
argument, randomness comes from the Generator handed in; no I/O, no clock.
"""
from __future__ import annotations

import math

import numpy as np

from configs.scenario import CurrentConfig, Scenario

__all__ = ["OceanCurrent"]


class OceanCurrent:
    """The current over time. `update(t)` with non-decreasing t returns the NED water velocity (3,) at t
    (vertical component 0)."""

    def __init__(self, config: CurrentConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self.mean_ned = config.mean_ned
        self._sigma = float(config.gm_sigma_m_s)
        self._tau = float(config.gm_tau_s)
        self._b = self._sigma * rng.standard_normal(2) if self._sigma > 0.0 else np.zeros(2)
        self._t: float | None = None

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "OceanCurrent":
        return cls(scenario.current, scenario.rng("current"))

    @property
    def gauss_markov_part(self) -> np.ndarray:
        """The current Gauss-Markov part (north, east), m/s."""
        return self._b.copy()

    def update(self, t: float) -> np.ndarray:
        """Advance the Gauss-Markov part to time t (s) and return the current (north, east, 0) in m/s."""
        if self._t is None:
            self._t = float(t)
        dt = float(t) - self._t
        if dt < 0.0:
            raise ValueError(f"time went backwards: {t} after {self._t}")
        if dt > 0.0 and self._sigma > 0.0:
            a = math.exp(-dt / self._tau)
            self._b = a * self._b + self._sigma * math.sqrt(max(0.0, 1.0 - a * a)) * self._rng.standard_normal(2)
        self._t = float(t)
        return self.mean_ned + np.array([self._b[0], self._b[1], 0.0])
