"""Obstacles in the horizontal plane (x north, y east, m): circles and simple polygons, vertical columns in
the water, and the exact distances between them and points or segments.

Two forms of each distance, one arithmetic: the numpy functions take many points or segments at once (the
homing planner's grid, the fence), the obstacles' own methods take one point or segment in plain floats (the
simulator's judge and the sweep's start rule call them at every step, where numpy's per-call cost is ten times
the arithmetic). The two forms do the same operations in the same order (math.hypot and numpy's hypot may
round the last bit apart); `tests/test_geometry.py` checks that they agree.
"""
from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "Circle",
    "Obstacle",
    "Polygon",
    "distance_to_obstacle",
    "finite_pair",
    "inside_polygon",
    "point_segment_distance",
    "points_clearance",
    "polygon_problem",
    "segment_clearance",
    "segment_segment_distance",
    "segments_clearance",
]


def finite_pair(p: object, what: str) -> tuple[float, float]:
    """p as a pair of finite floats, or ValueError naming `what`."""
    try:
        a, b = (float(v) for v in p)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a pair of numbers, got {p!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"{what} must be finite, got {p!r}")
    return a, b


# ------------------------------------------------------------------------------ numpy: many at once


def _orient(ax: Any, ay: Any, bx: Any, by: Any, cx: Any, cy: Any) -> Any:
    """Twice the signed area of triangle abc (numpy-broadcasting, or plain floats)."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points p to segments ab (all (..., 2), broadcasting)."""
    abx, aby = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    apx, apy = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    den = abx * abx + aby * aby
    safe = np.where(den > 0.0, den, 1.0)
    t = np.clip(np.where(den > 0.0, (apx * abx + apy * aby) / safe, 0.0), 0.0, 1.0)
    d: np.ndarray = np.hypot(apx - t * abx, apy - t * aby)
    return d


def segment_segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Exact distance between segments ab and cd (broadcasting over leading axes): 0 if they meet."""
    o1 = _orient(a[..., 0], a[..., 1], b[..., 0], b[..., 1], c[..., 0], c[..., 1])
    o2 = _orient(a[..., 0], a[..., 1], b[..., 0], b[..., 1], d[..., 0], d[..., 1])
    o3 = _orient(c[..., 0], c[..., 1], d[..., 0], d[..., 1], a[..., 0], a[..., 1])
    o4 = _orient(c[..., 0], c[..., 1], d[..., 0], d[..., 1], b[..., 0], b[..., 1])
    crossing = (o1 * o2 < 0.0) & (o3 * o4 < 0.0)
    dist = np.minimum(
        np.minimum(point_segment_distance(a, c, d), point_segment_distance(b, c, d)),
        np.minimum(point_segment_distance(c, a, b), point_segment_distance(d, a, b)),
    )  # touching / collinear-overlap cases make one of these exactly 0
    return np.where(crossing, 0.0, dist)


def inside_polygon(points: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test for points (N, 2)."""
    px, py = points[:, 0:1], points[:, 1:2]
    x0, y0 = verts[:, 0][None], verts[:, 1][None]
    x1, y1 = np.roll(verts[:, 0], -1)[None], np.roll(verts[:, 1], -1)[None]
    straddle = (y0 > py) != (y1 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    hits = straddle & (px < x_cross)
    return np.asarray((np.count_nonzero(hits, axis=1) % 2) == 1)


def polygon_problem(vertices: Sequence[Sequence[float]]) -> tuple[tuple[tuple[float, float], ...], str | None]:
    """The vertices as float pairs (an explicitly closed ring opened) and what makes them no simple polygon
    (None if nothing): fewer than 3 distinct vertices, no area, repeated consecutive vertices, or two
    non-adjacent edges that touch or cross."""
    verts = tuple(finite_pair(v, "a polygon vertex") for v in vertices)
    if len(verts) >= 2 and verts[0] == verts[-1]:
        verts = verts[:-1]
    if len(verts) < 3:
        return verts, f"a polygon needs at least 3 distinct vertices, got {len(verts)}"
    v = np.asarray(verts)
    area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    scale = float(np.ptp(v, axis=0).max()) ** 2
    if abs(area2) <= 1e-12 * max(scale, 1e-300):
        return verts, "the polygon encloses no area (its vertices are collinear)"
    n = len(verts)
    for i in range(n):
        if np.allclose(v[i], v[(i + 1) % n]):
            return verts, f"repeated consecutive vertices at index {i}"
    for i in range(n):
        a, b = v[i], v[(i + 1) % n]
        for k in range(i + 2, n):
            if i == 0 and k == n - 1:
                continue  # adjacent through the closing edge
            if segment_segment_distance(a[None], b[None], v[k][None], v[(k + 1) % n][None])[0] <= 0.0:
                return verts, f"the polygon is not simple: edges {i} and {k} meet"
    return verts, None


# ----------------------------------------------------------------------- plain floats: one at a time


def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    """point_segment_distance for one point and one segment, in the same operations."""
    abx, aby = bx - ax, by - ay
    apx, apy = px - ax, py - ay
    den = abx * abx + aby * aby
    t = min(1.0, max(0.0, (apx * abx + apy * aby) / den)) if den > 0.0 else 0.0
    return math.hypot(apx - t * abx, apy - t * aby)


def _segment_segment(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float],
                     d: tuple[float, float]) -> float:
    """segment_segment_distance for one pair of segments, in the same operations."""
    (ax, ay), (bx, by), (cx, cy), (dx, dy) = a, b, c, d
    if (_orient(ax, ay, bx, by, cx, cy) * _orient(ax, ay, bx, by, dx, dy) < 0.0
            and _orient(cx, cy, dx, dy, ax, ay) * _orient(cx, cy, dx, dy, bx, by) < 0.0):
        return 0.0
    return min(min(_point_segment(ax, ay, cx, cy, dx, dy), _point_segment(bx, by, cx, cy, dx, dy)),
               min(_point_segment(cx, cy, ax, ay, bx, by), _point_segment(dx, dy, ax, ay, bx, by)))


def _xy(p: Any) -> tuple[float, float]:
    return float(p[0]), float(p[1])


# ---------------------------------------------------------------------------------------- obstacles


@dataclass(frozen=True)
class Circle:
    """A circular column: centre (x, y) in m, radius in m (> 0)."""

    center: tuple[float, float]
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", finite_pair(self.center, "Circle.center"))
        r = float(self.radius_m)
        if not (math.isfinite(r) and r > 0.0):
            raise ValueError(f"Circle.radius_m must be finite and > 0, got {self.radius_m!r}")
        object.__setattr__(self, "radius_m", r)

    def distance(self, p: Any) -> float:
        """Horizontal distance from point (x, y[, z]) to the obstacle; 0 inside."""
        x, y = _xy(p)
        return max(0.0, math.hypot(x - self.center[0], y - self.center[1]) - self.radius_m)

    def segment_distance(self, a: Any, b: Any) -> float:
        """Horizontal distance from segment ab to the obstacle; 0 if they meet."""
        (ax, ay), (bx, by) = _xy(a), _xy(b)
        return max(0.0, _point_segment(self.center[0], self.center[1], ax, ay, bx, by) - self.radius_m)


@dataclass(frozen=True)
class Polygon:
    """A column with a simple polygonal section: vertices (x, y) in m in either orientation, >= 3 of them."""

    vertices: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        try:
            verts, problem = polygon_problem(self.vertices)
        except TypeError:
            raise ValueError(f"Polygon.vertices must be a sequence of (x, y) pairs, got {self.vertices!r}") from None
        if problem is not None:
            raise ValueError(problem)
        object.__setattr__(self, "vertices", verts)

    @property
    def array(self) -> np.ndarray:
        return np.asarray(self.vertices, dtype=float)

    def _edges(self) -> Iterator[tuple[tuple[float, float], tuple[float, float]]]:
        v = self.vertices
        return zip(v, v[1:] + v[:1])

    def contains(self, p: Any) -> bool:
        """inside_polygon for one point (x, y[, z]), in the same operations."""
        x, y = _xy(p)
        inside = False
        for (x0, y0), (x1, y1) in self._edges():
            if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
                inside = not inside
        return inside

    def distance(self, p: Any) -> float:
        """Horizontal distance from point (x, y[, z]) to the obstacle; 0 inside."""
        if self.contains(p):
            return 0.0
        x, y = _xy(p)
        return min(_point_segment(x, y, a[0], a[1], b[0], b[1]) for a, b in self._edges())

    def segment_distance(self, a: Any, b: Any) -> float:
        """Horizontal distance from segment ab to the obstacle; 0 if they meet or ab lies inside."""
        if self.contains(a) or self.contains(b):
            return 0.0
        pa, pb = _xy(a), _xy(b)
        return min(_segment_segment(pa, pb, c, d) for c, d in self._edges())


Obstacle = Circle | Polygon


def distance_to_obstacle(points: np.ndarray, obstacle: Obstacle) -> np.ndarray:
    """Exact Euclidean distance (m) from points (N, 2) to the obstacle, clamped at 0 inside it."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if isinstance(obstacle, Circle):
        c = np.asarray(obstacle.center)
        return np.asarray(np.maximum(np.hypot(p[:, 0] - c[0], p[:, 1] - c[1]) - obstacle.radius_m, 0.0))
    if isinstance(obstacle, Polygon):
        v = obstacle.array
        w = np.roll(v, -1, axis=0)
        d = point_segment_distance(p[:, None, :], v[None], w[None]).min(axis=1)
        return np.asarray(np.where(inside_polygon(p, v), 0.0, d))
    raise TypeError(f"not an obstacle: {obstacle!r}")


def points_clearance(points: np.ndarray, obstacles: Sequence[Obstacle]) -> float:
    """Exact minimum distance (m) from points (N, 2) to any obstacle (0 inside one); inf with no points or none."""
    if not obstacles or len(points) == 0:
        return math.inf
    return float(min(distance_to_obstacle(points, ob).min() for ob in obstacles))


def segments_clearance(a: np.ndarray, b: np.ndarray, obstacles: Sequence[Obstacle]) -> np.ndarray:
    """Exact minimum distance (m) from each segment a[k]b[k] (a, b: (M, 2)) to any obstacle; inf if none.

    Circle: point-segment distance of the centre minus the radius (clamped at 0).  Polygon: 0 if the segment
    has an end inside, else the minimum segment-segment distance to its edges (0 if it crosses one).
    """
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    out = np.full(a.shape[0], np.inf)
    for ob in obstacles:
        if isinstance(ob, Circle):
            c = np.asarray(ob.center)[None]
            d = np.maximum(point_segment_distance(c, a, b) - ob.radius_m, 0.0)
        elif isinstance(ob, Polygon):
            v = ob.array
            w = np.roll(v, -1, axis=0)
            d = segment_segment_distance(a[:, None, :], b[:, None, :], v[None], w[None]).min(axis=1)
            d = np.where(inside_polygon(a, v) | inside_polygon(b, v), 0.0, d)
        else:
            raise TypeError(f"not an obstacle: {ob!r}")
        out = np.minimum(out, d)
    return out


def segment_clearance(a: Sequence[float], b: Sequence[float], obstacles: Sequence[Obstacle]) -> float:
    """Exact minimum distance (m) from segment ab to any obstacle (inf if there are none)."""
    return float(segments_clearance(np.asarray(a, float)[None], np.asarray(b, float)[None], obstacles)[0])
