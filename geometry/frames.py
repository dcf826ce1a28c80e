"""The dock frame: x forward along the dock axis (the heading the vehicle enters on), y to starboard, z down;
its origin is the entrance, and the dock stays level, so the frame is NED turned by the axis heading.

Two forms, as in `geometry.planar`: arrays of points through a rotation matrix (the simulator places the dock's
nodes with it), and one point in plain floats (the autopilot's dock estimate converts one fix at a time). A
matrix product and the written-out sums round differently in the last bit, and the simulator's truth is
reproduced bit for bit, so each caller keeps its form; `tests/test_geometry.py` checks that they agree.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["dock_point_to_ned", "dock_to_ned", "ned_point_to_dock", "ned_to_dock", "rotation_z"]


def rotation_z(heading_rad: float) -> np.ndarray:
    """The rotation from the dock frame to NED: a turn by the heading about the vertical."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def dock_to_ned(points_dock: Any, origin_ned: Any, heading_rad: float) -> np.ndarray:
    """Dock-frame points (..., 3) to NED: rotate by the axis heading, add the origin."""
    p = np.asarray(points_dock, dtype=float)
    return np.asarray(p @ rotation_z(heading_rad).T + np.asarray(origin_ned, dtype=float))


def ned_to_dock(points_ned: Any, origin_ned: Any, heading_rad: float) -> np.ndarray:
    """NED points (..., 3) to the dock frame (inverse of dock_to_ned)."""
    p = np.asarray(points_ned, dtype=float) - np.asarray(origin_ned, dtype=float)
    return np.asarray(p @ rotation_z(heading_rad))


def ned_point_to_dock(d_ned: Any, heading_rad: float) -> np.ndarray:
    """One offset from the dock's origin (NED, 3) in the dock frame."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return np.array([c * d_ned[0] + s * d_ned[1], -s * d_ned[0] + c * d_ned[1], d_ned[2]])


def dock_point_to_ned(p_dock: Any, heading_rad: float) -> np.ndarray:
    """One dock-frame point as an offset from the dock's origin in NED (inverse of ned_point_to_dock)."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return np.array([c * p_dock[0] - s * p_dock[1], s * p_dock[0] + c * p_dock[1], p_dock[2]])
