"""What every heading or depth control law shares: its explicit state, its output, the error vector."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from autopilot.control.design_model import DesignModel, Subsystem
from geometry.angles import wrap_pi


@dataclass(frozen=True)
class LawState:
    """Everything a law remembers between calls (immutable; each update returns a new one)."""

    t_s: float | None = None  # time of the previous update
    nu: float = 0.0  # super-twisting integrator (rad of fin)
    e_int: float = 0.0  # integral of the output error (rad s or m s)
    fin_rad: float = 0.0  # previous command


@dataclass(frozen=True)
class LawOutput:
    fin_rad: float  # the command, within the fin limits
    sigma: float  # sliding variable
    u_eq_rad: float  # equivalent (state-feedback) part
    u_sw_rad: float  # switching / higher-order part


def tracking_error(subsystem: Subsystem, x: np.ndarray, x_d: np.ndarray) -> np.ndarray:
    """x - x_d, with the heading error wrapped to [-pi, pi)."""
    e: np.ndarray = np.asarray(x, dtype=float) - np.asarray(x_d, dtype=float)
    if subsystem is Subsystem.HEADING:
        e[2] = wrap_pi(e[2])
    return e


def elapsed(state: LawState, t_s: float) -> float:
    """Time since the previous update, 0 on the first call or if time did not advance."""
    return 0.0 if state.t_s is None else max(0.0, t_s - state.t_s)


T = TypeVar("T")


class SpeedScheduled(Generic[T]):
    """Caches a design per speed bin: the design models depend on speed, and speed changes slowly. Speeds
    below min_speed_m_s are designed at min_speed_m_s."""

    def __init__(self, model: DesignModel, min_speed_m_s: float, speed_bin_m_s: float) -> None:
        self.model = model
        self.min_speed = min_speed_m_s
        self.bin = speed_bin_m_s
        self._cache: dict[int, T] = {}

    def get(self, speed_m_s: float, build: Callable[[np.ndarray, np.ndarray], T]) -> T:
        key = int(round(max(speed_m_s, self.min_speed) / self.bin))
        if key not in self._cache:
            a, b = self.model.linear(key * self.bin)
            self._cache[key] = build(a, b)
        return self._cache[key]
