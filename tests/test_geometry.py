"""The shared geometry: one formula per quantity, and the plain-float forms (one point per call, for the
simulator's step) agreeing with the numpy forms (many at once, for the planner and the fence)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from geometry.angles import wrap_2pi, wrap_180, wrap_pi
from geometry.frames import dock_point_to_ned, dock_to_ned, ned_point_to_dock, ned_to_dock
from geometry.planar import (
    Circle,
    Polygon,
    distance_to_obstacle,
    inside_polygon,
    point_segment_distance,
    polygon_problem,
    segment_segment_distance,
    segments_clearance,
)

L_SHAPE = Polygon(((0.0, 0.0), (40.0, 0.0), (40.0, 10.0), (10.0, 10.0), (10.0, 30.0), (0.0, 30.0)))
CIRCLE = Circle((25.0, 40.0), 8.0)


def test_wrap_ranges_and_values():
    a = np.linspace(-20.0, 20.0, 4001)
    w = wrap_pi(a)
    assert np.all((w >= -math.pi) & (w < math.pi))
    assert np.allclose(np.sin(w), np.sin(a), atol=1e-12) and np.allclose(np.cos(w), np.cos(a), atol=1e-12)
    assert wrap_pi(math.pi) == -math.pi and wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_pi(float(a[7])) == w[7]  # the float and the array forms are one formula
    assert wrap_2pi(-0.5) == pytest.approx(2 * math.pi - 0.5) and wrap_2pi(7.0) == pytest.approx(7.0 - 2 * math.pi)
    assert wrap_180(190.0) == pytest.approx(-170.0) and wrap_180(-180.0) == -180.0 and wrap_180(180.0) == -180.0


def test_known_distances():
    assert CIRCLE.distance((25.0, 60.0)) == pytest.approx(12.0)
    assert CIRCLE.distance((25.0, 41.0)) == 0.0
    assert L_SHAPE.distance((20.0, 20.0)) == pytest.approx(10.0)  # in the inner corner, 10 m from both arms
    assert L_SHAPE.distance((50.0, 20.0)) == pytest.approx(math.hypot(10.0, 10.0))  # off the outer corner
    assert L_SHAPE.distance((5.0, 25.0)) == 0.0 and not L_SHAPE.contains((20.0, 20.0))
    assert CIRCLE.segment_distance((0.0, 40.0), (50.0, 40.0)) == 0.0  # through the centre
    assert CIRCLE.segment_distance((0.0, 52.0), (50.0, 52.0)) == pytest.approx(4.0)
    # a segment from outside to inside the L, and one that crosses its arm without an end inside
    assert L_SHAPE.segment_distance((20.0, 20.0), (5.0, 5.0)) == 0.0
    assert L_SHAPE.segment_distance((20.0, 5.0), (20.0, 50.0)) == 0.0
    assert L_SHAPE.segment_distance((20.0, 15.0), (35.0, 15.0)) == pytest.approx(5.0)


def test_scalar_and_numpy_forms_agree():
    rng = np.random.default_rng(7)
    pts = rng.uniform(-20.0, 60.0, (400, 2))
    ends = rng.uniform(-20.0, 60.0, (400, 2))
    for ob in (CIRCLE, L_SHAPE):
        vec = distance_to_obstacle(pts, ob)
        one = np.array([ob.distance(p) for p in pts])
        np.testing.assert_allclose(one, vec, rtol=0.0, atol=1e-12)
        seg = segments_clearance(pts, ends, [ob])
        one_seg = np.array([ob.segment_distance(a, b) for a, b in zip(pts, ends)])
        np.testing.assert_allclose(one_seg, seg, rtol=0.0, atol=1e-12)
        assert 50 < np.count_nonzero(seg == 0.0) < 400  # both kinds of segment were drawn
    inside = inside_polygon(pts, L_SHAPE.array)
    assert [L_SHAPE.contains(p) for p in pts] == inside.tolist() and inside.any()


def test_numpy_distances_broadcast():
    a, b = np.array([[0.0, 0.0]]), np.array([[10.0, 0.0]])
    assert point_segment_distance(np.array([[5.0, 3.0], [-4.0, 3.0]]), a, b) == pytest.approx([3.0, 5.0])
    c, d = np.array([[5.0, -1.0], [0.0, 2.0]]), np.array([[5.0, 1.0], [10.0, 2.0]])
    assert segment_segment_distance(a, b, c, d) == pytest.approx([0.0, 2.0])


@pytest.mark.parametrize(("verts", "why"), [
    ([(0, 0), (1, 0)], "at least 3"),
    ([(0, 0), (1, 1), (2, 2)], "no area"),
    ([(0, 0), (1, 0), (1, 0), (0, 1)], "repeated consecutive"),
    ([(0, 0), (4, 4), (4, 0), (0, 2)], "not simple"),
])
def test_polygon_problems_are_named(verts, why):
    _, problem = polygon_problem(verts)
    assert problem is not None and why in problem
    with pytest.raises(ValueError, match=why):
        Polygon(tuple(verts))


def test_closed_ring_is_opened_and_bad_circles_refused():
    assert len(Polygon(((0, 0), (4, 0), (4, 4), (0, 0))).vertices) == 3
    assert polygon_problem([(0, 0), (4, 0), (4, 4)])[1] is None
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="radius_m"):
            Circle((0.0, 0.0), bad)
    with pytest.raises(ValueError, match="finite"):
        Circle((math.nan, 0.0), 1.0)


def test_dock_frame_forms_agree_and_invert():
    rng = np.random.default_rng(3)
    origin = np.array([-150.0, -259.8, 12.0])
    for h in rng.uniform(-4.0, 4.0, 50):
        p = rng.normal(size=(6, 3)) * 100.0
        ned = dock_to_ned(p, origin, h)
        np.testing.assert_allclose(ned_to_dock(ned, origin, h), p, atol=1e-9)
        for q, n in zip(p, ned):
            np.testing.assert_allclose(dock_point_to_ned(q, h) + origin, n, atol=1e-9)
            np.testing.assert_allclose(ned_point_to_dock(n - origin, h), q, atol=1e-9)
    # the dock's +x is its axis: a point ahead of the entrance lies along the heading
    ahead = dock_to_ned([10.0, 0.0, 0.0], [0.0, 0.0, 0.0], math.radians(30.0))
    assert ahead == pytest.approx([10 * math.cos(math.radians(30)), 10 * math.sin(math.radians(30)), 0.0])
