"""Dubins paths: the shortest paths of bounded curvature between two poses (Dubins 1957), as three segments
(turn, straight or turn, turn) of radius R. The six words in the closed form of Shkel and Lumelsky
("Classification of the Dubins set", Robotics and Autonomous Systems 34, 2001), checked in the tests by
flying each word's segments from the start and landing on the goal pose.

Frame: x north, y east, heading psi from north towards east (the NED plane), so that a positive turn
(`+1`, to starboard) increases psi. Pure: no I/O.

(PyPI's `dubins` 1.0.1 is a 2016 Cython sdist with no wheels; this is the 60 lines of closed form instead.)"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_TWO_PI = 2.0 * math.pi
_EPS = 1e-6  # rounding (rad, or the normalised length): square roots of 1e-16 come out at 1e-8


def _mod2pi(a: float) -> float:
    """a in [0, 2 pi); within _EPS below 2 pi it is 0 (a turn of -1e-12 is none, not a full circle)."""
    m = a - _TWO_PI * math.floor(a / _TWO_PI)
    return 0.0 if m > _TWO_PI - _EPS else m


def _root(p2: float) -> float | None:
    """sqrt(p2), None where the word does not exist (p2 < 0 beyond rounding: a tangent line of length 0 comes
    out at -1e-16)."""
    return None if p2 < -_EPS else math.sqrt(max(p2, 0.0))


@dataclass(frozen=True)
class DubinsPath:
    """One word: `turns` the three segments' turn signs (+1 starboard, -1 port, 0 straight), `lengths_m` their
    lengths, flown from `start` (north, east, psi) at `radius_m`."""
    word: str
    turns: tuple[int, int, int]
    lengths_m: tuple[float, float, float]
    start: tuple[float, float, float]
    radius_m: float

    @property
    def length_m(self) -> float:
        return float(sum(self.lengths_m))


# each word as (name, turns, normalised segment lengths (t, p, q) from d, alpha, beta, or None where it
# does not exist). With psi turning to starboard positive, a "left" turn of the usual counter-clockwise
# derivation is this frame's +1.
def _lsl(d: float, a: float, b: float) -> tuple[float, float, float] | None:
    p2 = 2.0 + d * d - 2.0 * math.cos(a - b) + 2.0 * d * (math.sin(a) - math.sin(b))
    p = _root(p2)
    if p is None:
        return None
    th = math.atan2(math.cos(b) - math.cos(a), d + math.sin(a) - math.sin(b))
    return _mod2pi(th - a), p, _mod2pi(b - th)


def _rsr(d: float, a: float, b: float) -> tuple[float, float, float] | None:
    p2 = 2.0 + d * d - 2.0 * math.cos(a - b) + 2.0 * d * (math.sin(b) - math.sin(a))
    p = _root(p2)
    if p is None:
        return None
    th = math.atan2(math.cos(a) - math.cos(b), d - math.sin(a) + math.sin(b))
    return _mod2pi(a - th), p, _mod2pi(th - b)


def _lsr(d: float, a: float, b: float) -> tuple[float, float, float] | None:
    p2 = -2.0 + d * d + 2.0 * math.cos(a - b) + 2.0 * d * (math.sin(a) + math.sin(b))
    p = _root(p2)
    if p is None:
        return None
    th = math.atan2(-math.cos(a) - math.cos(b), d + math.sin(a) + math.sin(b)) - math.atan2(-2.0, p)
    return _mod2pi(th - a), p, _mod2pi(th - b)


def _rsl(d: float, a: float, b: float) -> tuple[float, float, float] | None:
    p2 = -2.0 + d * d + 2.0 * math.cos(a - b) - 2.0 * d * (math.sin(a) + math.sin(b))
    p = _root(p2)
    if p is None:
        return None
    th = math.atan2(math.cos(a) + math.cos(b), d - math.sin(a) - math.sin(b)) - math.atan2(2.0, p)
    return _mod2pi(a - th), p, _mod2pi(b - th)


def _rlr(d: float, a: float, b: float) -> tuple[float, float, float] | None:
    c = (6.0 - d * d + 2.0 * math.cos(a - b) + 2.0 * d * (math.sin(a) - math.sin(b))) / 8.0
    if abs(c) > 1.0 + _EPS:
        return None
    p = _mod2pi(_TWO_PI - math.acos(min(1.0, max(-1.0, c))))
    t = _mod2pi(a - math.atan2(math.cos(a) - math.cos(b), d - math.sin(a) + math.sin(b)) + 0.5 * p)
    return t, p, _mod2pi(a - b - t + p)


def _lrl(d: float, a: float, b: float) -> tuple[float, float, float] | None:
    c = (6.0 - d * d + 2.0 * math.cos(a - b) + 2.0 * d * (math.sin(b) - math.sin(a))) / 8.0
    if abs(c) > 1.0 + _EPS:
        return None
    p = _mod2pi(_TWO_PI - math.acos(min(1.0, max(-1.0, c))))
    t = _mod2pi(-a - math.atan2(math.cos(a) - math.cos(b), d + math.sin(a) - math.sin(b)) + 0.5 * p)
    return t, p, _mod2pi(b - a - t + p)


_WORDS = (("LSL", (1, 0, 1), _lsl), ("RSR", (-1, 0, -1), _rsr), ("LSR", (1, 0, -1), _lsr),
          ("RSL", (-1, 0, 1), _rsl), ("RLR", (-1, 1, -1), _rlr), ("LRL", (1, -1, 1), _lrl))


def dubins_paths(start_ne: tuple[float, float], start_psi_rad: float, goal_ne: tuple[float, float],
                 goal_psi_rad: float, radius_m: float) -> list[DubinsPath]:
    """Every Dubins word that joins the two poses at radius_m, shortest first (the first is the Dubins path;
    the others are for a caller that must reject some, e.g. for obstacles). Word letters: L a +1 turn (to
    starboard in this frame), R a -1 turn."""
    if not radius_m > 0.0:
        raise ValueError("radius_m must be positive")
    x0, y0 = float(start_ne[0]), float(start_ne[1])
    dx, dy = float(goal_ne[0]) - x0, float(goal_ne[1]) - y0
    d = math.hypot(dx, dy) / radius_m
    phi = math.atan2(dy, dx) if d > 0.0 else 0.0
    a, b = _mod2pi(float(start_psi_rad) - phi), _mod2pi(float(goal_psi_rad) - phi)
    out = []
    for name, turns, fn in _WORDS:
        seg = fn(d, a, b)
        if seg is not None:
            lengths = (seg[0] * radius_m, seg[1] * radius_m, seg[2] * radius_m)
            out.append(DubinsPath(name, turns, lengths, (x0, y0, float(start_psi_rad)), float(radius_m)))
    out.sort(key=lambda p: p.length_m)
    return out


def sample(path: DubinsPath, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The path's points (k, 2) about step_m apart (each segment's ends included) and the headings there."""
    if not step_m > 0.0:
        raise ValueError("step_m must be positive")
    x, y, h = path.start
    r = path.radius_m
    xs, ys, hs = [x], [y], [h]
    for turn, length in zip(path.turns, path.lengths_m):
        n = max(1, math.ceil(length / step_m)) if length > 1e-9 else 0
        x0, y0, h0 = x, y, h
        for i in range(1, n + 1):
            s = length * i / n
            if turn == 0:
                x, y = x0 + s * math.cos(h0), y0 + s * math.sin(h0)
            else:
                h = h0 + turn * s / r
                x = x0 + turn * r * (math.sin(h) - math.sin(h0))
                y = y0 - turn * r * (math.cos(h) - math.cos(h0))
            xs.append(x)
            ys.append(y)
            hs.append(h)
    return np.column_stack([xs, ys]), np.array(hs)
