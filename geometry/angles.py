"""Angle wrapping: the one formula, used everywhere, so that every package wraps an angle to the same bits."""
from __future__ import annotations

import math
from typing import overload

import numpy as np

PI = math.pi
TWO_PI = 2.0 * math.pi


@overload
def wrap_pi(a: float) -> float: ...


@overload
def wrap_pi(a: np.ndarray) -> np.ndarray: ...


def wrap_pi(a: float | np.ndarray) -> float | np.ndarray:
    """An angle (rad; a float or an array) wrapped to [-pi, pi)."""
    return (a + PI) % TWO_PI - PI


def wrap_2pi(a: float) -> float:
    """An angle (rad) wrapped to [0, 2 pi): a compass heading."""
    return a % TWO_PI


def wrap_180(a_deg: float) -> float:
    """An angle in degrees wrapped to [-180, 180): longitudes and headings at the user boundary."""
    return (a_deg + 180.0) % 360.0 - 180.0
