"""Switching weighted average vector field (paper V.C, eqs. 20-23): field, minimum, schedule, docking paths."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from configs.docking import DEFAULT_DOCKING, load_docking
from configs.schema import ConfigError
from geometry.angles import wrap_pi
from guidance.vector_field import (
    WeightSchedule,
    constant_schedule,
    decimate,
    field,
    field_minimum,
    generate_docking_path,
    level_set_grid,
    potential,
    transform_nodes,
    weights_at,
    weiszfeld,
)

# Project geometry: x north, y east (m); the docking node N3 is third; angle N1-N3-N2 = 120 deg.
NODES = np.array([[0.0, -86.6], [0.0, 86.6], [50.0, 0.0]])
DOCK = 2
FIRST = (0.8, 0.8, 0.5)
SECOND = (1.0, 1.0, 1.3)
FINAL_HEADING = 0.0  # the flow arrives along the valley axis, from the valley minimum towards N3: due north
SPEED = 1.5
STEP = 0.5
TURN_R = 20.0
ARRIVE = 1.0
MAX_T = 1200.0
SCHEDULE = WeightSchedule(FIRST, SECOND, valley_radius_m=30.0, blend_time_s=30.0)
# starts 150-300 m from the nodes, outside the hull: SW, W, SE, S, E (one heading away from the dock)
STARTS = [
    ((-120.0, -160.0), math.radians(45.0)),
    ((10.0, -230.0), math.radians(90.0)),
    ((-130.0, 170.0), math.radians(-45.0)),
    ((-240.0, 20.0), math.radians(180.0)),
    ((20.0, 200.0), math.radians(0.0)),
]


def plan(start, heading, nodes=NODES, schedule=SCHEDULE, final_heading=FINAL_HEADING, **kw):
    return generate_docking_path(start, heading, nodes, schedule, DOCK, final_heading, SPEED, STEP, TURN_R,
                                 MAX_T, ARRIVE, **kw)


# ---------------------------------------------------------------- field and potential (eqs. 20, 21)

def test_field_is_the_negative_gradient_of_the_potential():
    rng = np.random.default_rng(1)
    nodes = rng.uniform(-100, 100, (4, 2))
    weights = rng.uniform(0.3, 2.0, 4)
    q = rng.uniform(-150, 150, (50, 2))
    q = q[np.min(np.linalg.norm(q[:, None] - nodes[None], axis=2), axis=1) > 5.0]
    h = 1e-5
    grad = np.column_stack([
        (potential(q + [h, 0], nodes, weights) - potential(q - [h, 0], nodes, weights)) / (2 * h),
        (potential(q + [0, h], nodes, weights) - potential(q - [0, h], nodes, weights)) / (2 * h),
    ])
    np.testing.assert_allclose(field(q, nodes, weights), -grad, atol=1e-6)
    # the single-point forms agree with the vectorised ones
    np.testing.assert_allclose(field(q[0], nodes, weights), field(q, nodes, weights)[0])
    assert potential(q[0], nodes, weights) == pytest.approx(potential(q, nodes, weights)[0])
    # |Q| is a weighted sum of unit vectors
    assert np.all(np.linalg.norm(field(q, nodes, weights), axis=1) <= weights.sum() + 1e-12)


def test_field_at_a_node_drops_that_nodes_own_term():
    q = field(NODES[2], NODES, SECOND)
    assert np.all(np.isfinite(q))
    np.testing.assert_allclose(q, [-1.0, 0.0], atol=2e-4)  # unit vectors to N1, N2 at +-120 deg sum to (-1, 0)
    assert np.all(np.isfinite(field(NODES, NODES, SECOND)))


# ---------------------------------------------------------------- the minimum (eq. 23)

def fermat_geometries():
    equilateral = np.array([[0.0, 0.0], [100.0, 0.0], [50.0, 50.0 * math.sqrt(3)]])
    acute = np.array([[0.0, 0.0], [120.0, 10.0], [40.0, 90.0]])
    obtuse = np.array([[0.0, 0.0], [200.0, 0.0], [100.0, 20.0]])  # 157 deg at the third vertex
    square = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]])
    quad = np.array([[0.0, 0.0], [150.0, -20.0], [130.0, 90.0], [-10.0, 60.0]])  # convex
    inner = np.array([[0.0, 0.0], [200.0, 0.0], [100.0, 160.0], [100.0, 50.0]])  # one node inside the others
    return {"equilateral": equilateral, "acute": acute, "obtuse": obtuse, "square": square, "quad": quad,
            "inner": inner}


def test_weiszfeld_started_on_a_node_that_is_not_the_minimum():
    # the weighted centroid (Weiszfeld's start) is node 0, which fails the vertex condition: |(-1, 0)| > 0.5
    nodes = np.array([[0.0, 0.0], [100.0, 0.0], [-50.0, 0.0], [0.0, 80.0], [0.0, -80.0]])
    w = np.array([0.5, 1.0, 2.0, 1.0, 1.0])
    wz, fm = weiszfeld(nodes, w), field_minimum(nodes, w)
    assert np.linalg.norm(wz - nodes[0]) > 1.0
    assert np.linalg.norm(wz - fm) <= 1e-3
    assert np.linalg.norm(field(wz, nodes, w)) < 1e-6


def diagonal_intersection(p: np.ndarray) -> np.ndarray:
    a, b, c, d = p
    t = np.linalg.solve(np.column_stack([c - a, b - d]), b - a)[0]
    return a + t * (c - a)


@pytest.mark.parametrize("name", list(fermat_geometries()))
def test_field_minimum_agrees_with_weiszfeld_equal_weights(name):
    nodes = fermat_geometries()[name]
    w = np.ones(len(nodes))
    wz, fm = weiszfeld(nodes, w), field_minimum(nodes, w)
    assert np.linalg.norm(wz - fm) <= 1e-3, f"{name}: {np.linalg.norm(wz - fm):.2e} m"
    # known answers
    if name == "equilateral":
        np.testing.assert_allclose(wz, nodes.mean(axis=0), atol=1e-6)
    elif name in ("square", "quad"):
        np.testing.assert_allclose(wz, diagonal_intersection(nodes), atol=1e-6)
    elif name == "obtuse":
        np.testing.assert_array_equal(wz, nodes[2])
        np.testing.assert_allclose(fm, nodes[2], atol=1e-9)
    elif name == "inner":
        np.testing.assert_array_equal(wz, nodes[3])
        np.testing.assert_allclose(fm, nodes[3], atol=1e-9)
    elif name == "acute":  # Fermat point: the three unit vectors meet at 120 deg, Q = 0
        assert np.linalg.norm(field(wz, nodes, w)) < 1e-8
    assert potential(wz, nodes, w) <= potential(wz + [0.01, 0.0], nodes, w)


def test_docking_weights_put_the_minimum_on_the_dock_and_the_first_set_in_the_valley():
    for fn in (weiszfeld, field_minimum):
        assert np.linalg.norm(fn(NODES, SECOND) - NODES[DOCK]) <= 0.5
        valley = fn(NODES, FIRST)
        assert np.min(np.linalg.norm(NODES - valley, axis=1)) > 10.0
        # inside the triangle: same side of every edge as the centroid
        c = NODES.mean(axis=0)
        for i in range(3):
            a, b = NODES[i], NODES[(i + 1) % 3]
            def cross(p, a=a, b=b):
                return (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])

            assert cross(valley) * cross(c) > 0
    # the symmetric first set puts the valley on the axis: 1.6 x / sqrt(x^2 + 86.6^2) = 0.5
    x = 86.6 * 0.3125 / math.sqrt(1 - 0.3125**2)
    np.testing.assert_allclose(weiszfeld(NODES, FIRST), [x, 0.0], atol=1e-6)
    np.testing.assert_allclose(field_minimum(NODES, FIRST), [x, 0.0], atol=1e-3)


def test_level_set_grid_for_three_and_four_nodes():
    # three nodes with the first set, four with equal weights (minimum at the diagonals' crossing, (0, 0))
    for nodes, w in ((NODES, np.array(FIRST)), (np.vstack([NODES, [[-60.0, 0.0]]]), np.ones(4))):
        g = level_set_grid(nodes, w, (-150.0, 150.0), (-150.0, 150.0), 61)
        assert g.x.shape == g.y.shape == g.q_norm.shape == g.u.shape == (61, 61)
        assert np.all(np.isfinite(g.q_norm)) and np.all(g.q_norm <= w.sum() + 1e-12)
        i = np.unravel_index(np.argmin(g.u), g.u.shape)
        # the grid's lowest U is within a cell of the true minimum, and |Q| is small there (the valley)
        assert np.hypot(g.x[i] - weiszfeld(nodes, w)[0], g.y[i] - weiszfeld(nodes, w)[1]) <= 5.0 * math.sqrt(2)
        assert g.q_norm[i] < 0.2 * w.sum()


# ---------------------------------------------------------------- weight schedule (eq. 22)

def test_schedule_is_continuous_and_reaches_the_second_set():
    s = SCHEDULE
    np.testing.assert_array_equal(weights_at(s, None), FIRST)
    np.testing.assert_allclose(weights_at(s, 0.0), FIRST)
    np.testing.assert_allclose(weights_at(s, s.blend_time_s), SECOND)
    np.testing.assert_allclose(weights_at(s, 5 * s.blend_time_s), SECOND)
    ts = np.linspace(-1.0, s.blend_time_s + 1.0, 2001)
    w = np.array([weights_at(s, t) for t in ts])
    assert np.max(np.abs(np.diff(w, axis=0))) < 1e-3  # no jump anywhere
    h = 1e-4  # C1: zero slope at both ends of the blend
    for t in (0.0, s.blend_time_s):
        slope = (weights_at(s, t + h) - weights_at(s, t - h)) / (2 * h)
        assert np.max(np.abs(slope)) < 1e-3
    mid = weights_at(s, s.blend_time_s / 2)
    np.testing.assert_allclose(mid, (np.array(FIRST) + SECOND) / 2)
    with pytest.raises(ValueError):
        WeightSchedule((1.0, 1.0), SECOND, 10.0, 10.0)
    with pytest.raises(ValueError):
        WeightSchedule((1.0, -1.0, 1.0), SECOND, 10.0, 10.0)


def test_switch_happens_once_at_the_first_entry_into_the_valley():
    sched = WeightSchedule(FIRST, SECOND, valley_radius_m=10.0, blend_time_s=30.0)
    p = plan((-260.0, 0.0), 0.0, schedule=sched)
    valley = weiszfeld(NODES, FIRST)
    d = np.linalg.norm(p.points - valley, axis=1)
    k = p.switch_index
    assert k is not None and d[k] <= 10.0 and np.all(d[:k] > 10.0)
    # after the switch the path leaves the valley radius (the dock is 21.5 m away) without switching back:
    # it could only reach the dock with the docking weights
    assert np.any(d[k:] > 10.0) and p.reached
    # from behind the dock the first set's flow crosses the dock heading south on its way into the valley:
    # that pass, before the switch, is not an arrival
    q = plan((200.0, 0.0), math.pi, schedule=sched)
    assert q.switch_index is not None and np.min(q.points[:, 0]) < 40.0
    # a constant schedule never switches
    assert plan((-260.0, 0.0), 0.0, schedule=constant_schedule(SECOND)).switch_index is None


# ---------------------------------------------------------------- docking paths

def check_path(p, final_heading=FINAL_HEADING, dock=NODES[DOCK]):
    ds = SPEED * STEP
    assert p.reached
    assert p.final_dist_m <= ARRIVE
    assert np.linalg.norm(p.points[-1] - dock) == pytest.approx(p.final_dist_m)
    assert abs(p.final_heading_err_rad) <= math.radians(5.0)
    assert p.final_heading_err_rad == pytest.approx(wrap_pi(p.headings[-1] - final_heading))
    # bounded curvature: heading increments <= ds / turn radius
    dpsi = np.abs((np.diff(p.headings) + math.pi) % (2 * math.pi) - math.pi)
    assert np.max(dpsi) <= ds / TURN_R + 1e-12
    # regular spacing (the last segment ends at the closest approach), headings are the segment directions
    seg = np.diff(p.points, axis=0)
    np.testing.assert_allclose(np.linalg.norm(seg[:-1], axis=1), ds, rtol=1e-9)
    assert np.linalg.norm(seg[-1]) <= ds + 1e-9
    np.testing.assert_allclose(np.arctan2(seg[:, 1], seg[:, 0]), p.headings[1:], atol=1e-9)
    assert p.times.shape == p.headings.shape == (len(p.points),)
    assert np.all(np.diff(p.times) > 0)


@pytest.mark.parametrize("start, heading", STARTS)
def test_switched_docking_path_arrives_aligned(start, heading):
    p = plan(start, heading)
    check_path(p)
    assert p.switch_index is not None
    assert 150.0 <= np.linalg.norm(NODES[DOCK] - start) <= 300.0


def test_path_follows_the_scheduled_field_with_the_turn_rate_limit():
    """Each step the heading turns towards Q(q_k, rho(t_k)) by at most speed * step / turn_radius."""
    p = plan(*STARTS[1])
    k_sw = p.switch_index
    dmax = SPEED * STEP / TURN_R
    for k in range(len(p.points) - 1):
        rho = weights_at(SCHEDULE, None if k < k_sw else (k - k_sw) * STEP)
        f = field(p.points[k], NODES, rho)
        e = wrap_pi(math.atan2(f[1], f[0]) - p.headings[k])
        expected = p.headings[k] + max(-dmax, min(dmax, e))
        assert abs(wrap_pi(p.headings[k + 1] - expected)) < 1e-9, k


@pytest.mark.parametrize("start, heading", STARTS[:3])
def test_constant_weights_also_reach_the_dock(start, heading):
    p = plan(start, heading, schedule=constant_schedule(SECOND))
    assert p.reached and p.final_dist_m <= ARRIVE and p.switch_index is None
    assert abs(p.final_heading_err_rad) < math.radians(15.0)  # reaches, but without the alignment guarantee


def test_replanned_path_reaches_the_moved_dock():
    dyaw = math.radians(15.0)
    moved = transform_nodes(NODES, 12.0, -8.0, dyaw, about=NODES[DOCK])
    np.testing.assert_allclose(moved[DOCK], NODES[DOCK] + [12.0, -8.0])
    np.testing.assert_allclose(np.linalg.norm(moved - moved[DOCK], axis=1),
                               np.linalg.norm(NODES - NODES[DOCK], axis=1))
    for start, heading in STARTS[:3]:
        first = plan(start, heading)
        k = len(first.points) // 3  # a third of the way along, the dock has drifted and yawed: replan
        p = plan(first.points[k], first.headings[k], nodes=moved, final_heading=FINAL_HEADING + dyaw)
        check_path(p, final_heading=FINAL_HEADING + dyaw, dock=moved[DOCK])
        assert abs(wrap_pi(p.headings[-1] - dyaw)) <= math.radians(5.0)
    # a replan after the switch continues the blend rather than restarting it
    q = plan(first.points[-40], first.headings[-40], t_since_switch_s=1e3)
    assert q.switch_index == 0 and q.reached


def test_transform_nodes_default_pivot_is_the_centroid():
    moved = transform_nodes(NODES, 0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(moved.mean(axis=0), NODES.mean(axis=0), atol=1e-12)
    c = NODES.mean(axis=0)
    np.testing.assert_allclose(moved[2] - c, [-(NODES[2] - c)[1], (NODES[2] - c)[0]], atol=1e-12)  # north -> east


def test_decimate_keeps_the_ends_and_the_spacing():
    p = plan(*STARTS[0])
    wp = decimate(p.points, 10.0)
    np.testing.assert_array_equal(wp[0], p.points[0])
    np.testing.assert_array_equal(wp[-1], p.points[-1])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p.points, axis=0), axis=1))])
    rows = [int(np.flatnonzero(np.all(p.points == w, axis=1))[0]) for w in wp]
    gaps = np.diff(arc[rows])
    assert np.all(gaps[:-1] >= 10.0 - 1e-9) and np.all(gaps[:-1] < 10.0 + SPEED * STEP + 1e-9)
    assert 5.0 <= gaps[-1] < 15.0 + SPEED * STEP
    assert len(wp) == pytest.approx(arc[-1] / 10.0, abs=2)
    # a short stub before the end is merged into the last leg: 0, 10, ..., 90, 103 (not 100, 103)
    line = np.column_stack([np.arange(0.0, 103.5, 0.5), np.zeros(207)])
    np.testing.assert_allclose(decimate(line, 10.0)[:, 0], [0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 103])


# ---------------------------------------------------------------- config

def test_docking_config_loads():
    c = load_docking()
    assert c.first_weights == FIRST and c.second_weights == SECOND
    assert c.turn_radius_m == 35.0 and c.arrive_radius_m == ARRIVE
    s = WeightSchedule(**c.schedule_args())
    assert s.first == FIRST and s.second == SECOND and s.valley_radius_m == c.valley_radius_m


def write_variant(tmp_path: Path, old: str, new: str) -> Path:
    text = DEFAULT_DOCKING.read_text()
    assert re.search(old, text, flags=re.M), old
    p = tmp_path / "docking.toml"
    p.write_text(re.sub(old, new, text, count=1, flags=re.M))
    return p


@pytest.mark.parametrize(
    "old, new, key, problem",
    [
        (r"^first = \[0.8, 0.8, 0.5\]", "first = [0.8, -0.8, 0.5]", "weights.first[1]", "not a number in"),
        (r"^second = \[1.0, 1.0, 1.3\]", "second = [1.0, 1.3]", "weights.second", "list of 3"),
        (r"^first = \[0.8, 0.8, 0.5\]", "first = [0.8, 0.8]", "weights.first", "expected 3..16"),
        (r"^turn_radius_m = 35.0", "turn_radius_m = 0.0", "path.turn_radius_m", "out of range"),
        (r"^step_s = 0.5", "step_s = 0.5\nstep_size = 1", "path.step_size", "unknown key"),
        (r"^blend_time_s = 40.0", "blend_tim_s = 40.0", "switch.blend_time_s", "missing"),
        (r"^valley_radius_m = 30.0", "valley_radius_m = 0.8", "switch.valley_radius_m", "arrive_radius_m"),
        (r"^arrive_radius_m = 1.0", 'arrive_radius_m = "1 m"', "path.arrive_radius_m", "expected a number"),
    ],
)
def test_bad_docking_entry_names_key_and_file(tmp_path, old, new, key, problem):
    p = write_variant(tmp_path, old, new)
    with pytest.raises(ConfigError) as e:
        load_docking(p)
    assert e.value.key == key and problem in e.value.problem and str(p) in str(e.value)


def test_missing_docking_file_names_the_file(tmp_path):
    with pytest.raises(ConfigError, match="file not found") as e:
        load_docking(tmp_path / "nope.toml")
    assert "nope.toml" in str(e.value)


def test_final_docking_orientation_is_a_requirement_not_a_coincidence():
    """An asymmetric node set brings the flow in at another angle; with the axis capture the path still
    arrives along the required dock heading (here 12 deg off the geometry's own approach direction)."""
    nodes = np.array([[0.0, -300.0], [60.0, 200.0], [150.0, 0.0]])
    sched = WeightSchedule((0.8, 0.8, 0.5), (1.0, 1.0, 1.3), valley_radius_m=30.0, blend_time_s=40.0)
    free = generate_docking_path((-500.0, -300.0), 0.5, nodes, sched, 2, 0.0, 1.6, 0.5, 35.0, 3000.0, 1.0)
    natural = free.headings[-1]
    want = natural - math.radians(12.0)
    capt = generate_docking_path((-500.0, -300.0), 0.5, nodes, sched, 2, want, 1.6, 0.5, 35.0, 3000.0, 1.0,
                                 capture_radius_m=80.0)
    assert capt.reached and capt.final_dist_m <= 1.0
    assert abs(math.degrees(capt.final_heading_err_rad)) <= 5.0
    assert abs(math.degrees(wrap_pi(free.headings[-1] - want))) > 10.0  # without the capture it misses
    steps = np.abs(np.diff(np.unwrap(capt.headings)))
    assert steps.max() <= 1.6 * 0.5 / 35.0 + 1e-9  # still a flyable path
