"""Homing planner (paper V.B): safe, near-shortest, few-leg paths; honest failures; NF1 descent; config."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from configs.homing import DEFAULT_HOMING, load_homing
from configs.schema import ConfigError
from geometry.planar import Circle, Polygon, distance_to_obstacle, segment_clearance, segments_clearance
from guidance.homing import PotentialParams, Workspace, navigation_function, plan_home

# Fig. 4 of the paper scaled to a 5.3 m vehicle with a ~20 m turning radius: 400 m x 300 m, 2 m cells.
WS = Workspace(0.0, 400.0, 0.0, 300.0, 2.0)
SAFETY = 10.0
PARAMS = PotentialParams(k_att=1.0, k_rep=100.0, influence_m=40.0, repulsive_weight=2.0)
GOAL = (365.0, 150.0)
THREE = (
    Circle((200.0, 150.0), 40.0),
    Circle((110.0, 60.0), 30.0),
    Polygon(((270.0, 60.0), (320.0, 80.0), (305.0, 130.0), (262.0, 112.0))),
)
FOUR = THREE + (Circle((280.0, 235.0), 30.0),)
STARTS = [(20.0, 150.0), (20.0, 30.0), (40.0, 270.0), (150.0, 290.0), (330.0, 20.0)]
SCENES = {"three": THREE, "four": FOUR}


def shortest_safe_length(s, g, obstacles, safety, k=32):
    """Reference: shortest path on a visibility graph of the start, the goal and points on polygons that
    circumscribe every obstacle grown by the safety radius (k-gons around circles and around polygon
    vertices), edges kept only if their exact clearance is >= safety.  It is a feasible safe path, and
    within ~1/cos(pi/k) - 1 = 0.5 % of the true shortest path keeping the safety radius, so `ratio <= 1.3`
    bounds the planner's detour against the optimum, not against another grid path."""
    grow = 1.0 / math.cos(math.pi / k) * (1.0 + 1e-6)
    ang = 2.0 * math.pi * np.arange(k) / k
    u = np.column_stack([np.cos(ang), np.sin(ang)])
    nodes = [np.array([s, g], dtype=float)]
    for ob in obstacles:
        if isinstance(ob, Circle):
            nodes.append(np.array(ob.center) + (ob.radius_m + safety) * grow * u)
        else:
            nodes.extend(np.array(v) + safety * grow * u for v in ob.vertices)
    p = np.vstack(nodes)
    i, j = np.triu_indices(len(p), 1)
    ok = segments_clearance(p[i], p[j], obstacles) >= safety - 1e-9
    w = np.zeros((len(p), len(p)))
    w[i[ok], j[ok]] = np.hypot(*(p[i[ok]] - p[j[ok]]).T)
    return float(dijkstra(w, directed=False, indices=0)[1])


def sampled_clearance(wps, obstacles, step=0.25):
    """Clearance by dense sampling with distance_to_obstacle: an independent check of segments_clearance."""
    pts = [a + (b - a) * t[:, None] for a, b in zip(wps[:-1], wps[1:])
           for t in [np.linspace(0.0, 1.0, max(2, int(np.hypot(*(b - a)) / step) + 1))]]
    pts = np.vstack(pts)
    return min(float(distance_to_obstacle(pts, ob).min()) for ob in obstacles)


def path_length(wps):
    return float(np.sum(np.hypot(*np.diff(wps, axis=0).T)))


@pytest.fixture(scope="module")
def plans():
    return {(name, s): plan_home(s, GOAL, obs, WS, SAFETY, PARAMS) for name, obs in SCENES.items() for s in STARTS}


@pytest.mark.parametrize("scene", list(SCENES))
@pytest.mark.parametrize("start", STARTS)
def test_plan_is_safe_short_and_smooth(plans, scene, start):
    obs = SCENES[scene]
    plan = plans[(scene, start)]
    assert plan.found, plan.reason
    w = plan.waypoints
    assert w.ndim == 2 and w.shape[1] == 2
    assert tuple(w[0]) == start and tuple(w[-1]) == GOAL  # exact endpoints, not cell centres
    assert np.hypot(*(plan.grid_path_xy[-1] - GOAL)) <= WS.resolution_m * math.sqrt(2) / 2  # goal cell
    assert np.all(np.hypot(*np.diff(w, axis=0).T) > 0.0)  # no repeated waypoints
    # exact clearance, reported and recomputed two independent ways
    legs = segments_clearance(w[:-1], w[1:], obs)
    assert plan.min_clearance_m == pytest.approx(legs.min(), abs=1e-12)
    assert plan.min_clearance_m >= SAFETY - 1e-9
    assert sampled_clearance(w, obs) >= SAFETY - 1e-6
    assert np.all((w[:, 0] >= WS.x_min) & (w[:, 0] <= WS.x_max) & (w[:, 1] >= WS.y_min) & (w[:, 1] <= WS.y_max))
    # near-shortest: at most 30 % longer than the shortest path that keeps the safety radius
    ref = shortest_safe_length(start, GOAL, obs, SAFETY)
    assert path_length(w) == pytest.approx(plan.length_m)
    assert path_length(w) >= ref * (1.0 - 0.01)  # sanity of the reference (it is near-optimal)
    assert path_length(w) <= 1.3 * ref
    # no staircase: a handful of straight legs out of ~100-170 grid cells
    assert plan.grid_path_cells >= 50
    assert len(w) <= 6 and len(w) <= plan.grid_path_cells / 20


def test_some_plans_actually_detour(plans):
    """Guard against a scene where every start sees the goal: at least four plans bend around obstacles."""
    assert sum(len(plan.waypoints) > 2 for plan in plans.values()) >= 4


def test_concave_trap_has_no_local_minimum():
    """A cup opening towards the start traps a plain Khatib gradient descent; NF1 descent leaves it."""
    cup = Polygon(((250.0, 60.0), (290.0, 60.0), (290.0, 240.0), (250.0, 240.0), (250.0, 220.0),
                   (270.0, 220.0), (270.0, 80.0), (250.0, 80.0)))
    start = (200.0, 150.0)  # inside the mouth of the cup, the goal straight behind its bottom
    plan = plan_home(start, GOAL, (cup,), WS, SAFETY, PARAMS)
    assert plan.found, plan.reason
    assert plan.min_clearance_m >= SAFETY - 1e-9
    assert len(plan.waypoints) >= 4  # it must go round one of the cup's ends
    assert path_length(plan.waypoints) <= 1.3 * shortest_safe_length(start, GOAL, (cup,), SAFETY)


RING = tuple(Circle((GOAL[0] - 60.0 + 45.0 * math.cos(a), GOAL[1] + 45.0 * math.sin(a)), 12.0)
             for a in np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False))  # gaps 10.4 m < 2 x 10 m safety
BOX = (  # four walls 4 m thick round the goal, 5.7 m corner gaps (the inflated walls close them)
    Polygon(((260.0, 100.0), (340.0, 100.0), (340.0, 104.0), (260.0, 104.0))),
    Polygon(((260.0, 196.0), (340.0, 196.0), (340.0, 200.0), (260.0, 200.0))),
    Polygon(((252.0, 108.0), (256.0, 108.0), (256.0, 192.0), (252.0, 192.0))),
    Polygon(((344.0, 108.0), (348.0, 108.0), (348.0, 192.0), (344.0, 192.0))),
)
BOXED = {"ring": (RING, (GOAL[0] - 60.0, GOAL[1])), "box": (BOX, (300.0, 150.0))}


@pytest.mark.parametrize("name", list(BOXED))
def test_boxed_in_goal_is_reported(name):
    obs, goal = BOXED[name]
    plan = plan_home((20.0, 30.0), goal, obs, WS, SAFETY, PARAMS)
    assert not plan.found
    assert "unreachable" in plan.reason and "not connected" in plan.reason
    assert plan.waypoints.shape == (0, 2) and math.isnan(plan.min_clearance_m)
    # one Dijkstra over the goal's pocket only: bounded by the grid, and by the pocket's area
    nf1, _, _, _ = navigation_function(goal, obs, WS, SAFETY, PARAMS)
    pocket = int(np.isfinite(nf1).sum())
    assert 0 < plan.cells_expanded == pocket <= WS.nx * WS.ny
    assert pocket * WS.resolution_m**2 <= 100.0 * 100.0
    # the failure is the closed gaps, not the geometry: open one gap and the goal is reachable
    opened = obs[1:] if name == "ring" else obs[:3]
    assert plan_home((20.0, 30.0), goal, opened, WS, SAFETY, PARAMS).found


def test_start_inside_an_obstacle_fails_with_reason():
    plan = plan_home((200.0, 160.0), GOAL, THREE, WS, SAFETY, PARAMS)
    assert not plan.found and "start" in plan.reason and "inside an obstacle" in plan.reason
    assert plan.waypoints.shape == (0, 2) and math.isnan(plan.min_clearance_m)
    plan = plan_home((20.0, 30.0), (110.0, 60.0), THREE, WS, SAFETY, PARAMS)
    assert not plan.found and "goal" in plan.reason and "inside an obstacle" in plan.reason


def test_start_in_the_margin_or_off_the_grid():
    # 3 m off the circle's edge: inside the 10 m margin and > 1 cell from any free cell
    plan = plan_home((200.0 - 43.0, 150.0), GOAL, THREE, WS, SAFETY, PARAMS)
    assert not plan.found and "inflated" in plan.reason
    plan = plan_home((-50.0, 150.0), GOAL, THREE, WS, SAFETY, PARAMS)
    assert not plan.found and "outside the workspace" in plan.reason
    # half a metre outside the workspace: snapped to the nearest free cell, waypoints still start there
    plan = plan_home((-0.5, 150.0), GOAL, THREE, WS, SAFETY, PARAMS)
    assert plan.found and "snapped" in plan.reason and tuple(plan.waypoints[0]) == (-0.5, 150.0)
    # 11 m from the edge, its cell centre is in the conservative margin (< 10 + 1.41 m): snapped one cell
    plan = plan_home((200.0 - 40.0 - 11.0, 150.0), GOAL, THREE, WS, SAFETY, PARAMS)
    assert plan.found and "snapped" in plan.reason and plan.min_clearance_m >= SAFETY - 1e-9


@pytest.mark.parametrize("scene", list(SCENES))
def test_descent_strictly_decreases_the_navigation_function(plans, scene):
    nf1, pot, xc, yc = navigation_function(GOAL, SCENES[scene], WS, SAFETY, PARAMS)
    assert nf1.shape == pot.shape == (WS.ny, WS.nx) == (len(yc), len(xc))
    assert np.isinf(nf1).any() and np.isfinite(nf1).sum() > 0.7 * nf1.size
    assert np.isinf(pot).any() and np.all(np.isinf(nf1[np.isinf(pot)]))  # occupied cells are unreachable
    for start in STARTS:
        cells = plans[(scene, start)].grid_path_xy
        i = np.rint((cells[:, 0] - xc[0]) / WS.resolution_m).astype(int)
        j = np.rint((cells[:, 1] - yc[0]) / WS.resolution_m).astype(int)
        np.testing.assert_allclose(xc[i], cells[:, 0])
        np.testing.assert_allclose(yc[j], cells[:, 1])
        steps = np.abs(np.diff(np.column_stack([i, j]), axis=0))
        assert np.all(steps.max(axis=1) == 1)  # 8-connected moves, no jumps, no standing still
        v = nf1[j, i]
        assert np.all(np.isfinite(v)) and v[-1] == 0.0
        assert np.all(np.diff(v) < 0.0)  # strictly decreasing: no local minimum, no loop
        assert v[0] >= np.hypot(*(cells[0] - cells[-1])) - 1e-9  # weighted wavefront >= straight line


def test_exact_geometry():
    sq = Polygon(((0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)))
    sq_cw = Polygon(tuple(reversed(sq.vertices)))
    c = Circle((0.0, 0.0), 5.0)
    pts = np.array([[5.0, 5.0], [13.0, 14.0], [-2.0, 3.0], [10.0, 10.0]])
    np.testing.assert_allclose(distance_to_obstacle(pts, sq), [0.0, 5.0, 2.0, 0.0])
    np.testing.assert_allclose(distance_to_obstacle(pts, sq_cw), [0.0, 5.0, 2.0, 0.0])
    np.testing.assert_allclose(distance_to_obstacle(pts, c), [math.hypot(5, 5) - 5, math.hypot(13, 14) - 5, 0.0,
                                                               math.hypot(10, 10) - 5])
    assert segment_clearance((-5.0, 13.0), (15.0, 13.0), (sq,)) == pytest.approx(3.0)
    assert segment_clearance((-5.0, -5.0), (15.0, 15.0), (sq,)) == 0.0  # crosses
    assert segment_clearance((2.0, 2.0), (8.0, 3.0), (sq,)) == 0.0  # wholly inside
    assert segment_clearance((12.0, 13.0), (20.0, 20.0), (sq,)) == pytest.approx(math.hypot(2, 3))  # vertex
    assert segment_clearance((-10.0, 8.0), (10.0, 8.0), (c,)) == pytest.approx(3.0)
    assert segment_clearance((-10.0, 8.0), (10.0, 8.0), (c, sq)) == 0.0
    assert segment_clearance((0.0, 0.0), (1.0, 1.0), ()) == math.inf
    plan = plan_home((10.0, 10.0), (390.0, 290.0), (), WS, SAFETY, PARAMS)
    assert plan.found and len(plan.waypoints) == 2 and plan.min_clearance_m == math.inf


@pytest.mark.parametrize(
    "make",
    [
        lambda: Circle((0.0, 0.0), 0.0),
        lambda: Circle((0.0, math.nan), 1.0),
        lambda: Polygon(((0.0, 0.0), (1.0, 0.0))),
        lambda: Polygon(((0.0, 0.0), (1.0, 0.0), (2.0, 0.0))),
        lambda: Polygon(((0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0))),  # bow tie
        lambda: Workspace(0.0, -1.0, 0.0, 1.0, 0.1),
        lambda: Workspace(0.0, 1.0, 0.0, 1.0, 0.0),
        lambda: PotentialParams(1.0, 1.0, 0.0, 1.0),
    ],
)
def test_invalid_inputs_raise(make):
    with pytest.raises(ValueError):
        make()


def test_config_loads_and_gives_the_params():
    cfg = load_homing()
    assert cfg.resolution_m == 2.0 and cfg.safety_radius_m == 10.0
    p = PotentialParams(**cfg.potential_kwargs())
    assert isinstance(p, PotentialParams) and p.influence_m == cfg.influence_m > cfg.resolution_m
    assert p.repulsive_weight == cfg.repulsive_weight
    ws = Workspace(0.0, 400.0, 0.0, 300.0, cfg.resolution_m)
    assert (ws.nx, ws.ny) == (200, 150)


@pytest.mark.parametrize(
    "old, new, key, problem",
    [
        (r"^safety_radius_m = 10.0", "safety_radius_m = -1.0", "safety_radius_m", "out of range"),
        (r"^k_rep = 100.0", "k_rep = \"big\"", "k_rep", "expected a number"),
        (r"^influence_m = 40.0", "influence_m = 1.0", "influence_m", "must exceed resolution_m"),
        (r"^repulsive_weight = 2.0", "repulsive_wieght = 2.0", "repulsive_weight", "missing"),
        (r"^k_att = 1.0", "k_att = 1.0\nk_at = 1.0", "k_at", "unknown key"),
    ],
)
def test_config_errors_name_key_and_file(tmp_path: Path, old, new, key, problem):
    text = DEFAULT_HOMING.read_text()
    assert re.search(old, text, flags=re.M), old
    path = tmp_path / "homing.toml"
    path.write_text(re.sub(old, new, text, count=1, flags=re.M))
    with pytest.raises(ConfigError) as err:
        load_homing(path)
    assert err.value.key == key and problem in err.value.problem
    assert str(path) in str(err.value) and f"'{key}'" in str(err.value)


# ------------------------------------------------------------------ planning from the vehicle's pose


def test_turn_arc_is_a_circle_of_the_radius_ending_at_the_turned_heading():
    from guidance.homing import turn_arc

    pts, h = turn_arc((0.0, 0.0), 0.0, math.pi / 2, 10.0, 2.0)
    assert np.allclose(pts[0], (0.0, 0.0)) and np.allclose(pts[-1], (10.0, 10.0)) and math.isclose(h, math.pi / 2)
    assert np.allclose(np.hypot(pts[:, 0] - 0.0, pts[:, 1] - 10.0), 10.0)  # centre 10 m to starboard
    assert np.max(np.hypot(*np.diff(pts, axis=0).T)) <= 2.0 + 1e-9
    pts, h = turn_arc((0.0, 0.0), 0.0, -math.pi / 2, 10.0, 2.0)  # to port
    assert np.allclose(pts[-1], (10.0, -10.0)) and math.isclose(h, -math.pi / 2)


POSE_OBS = (Circle((60.0, 50.0), 30.0),)
POSE_WS = Workspace(-60.0, 240.0, -60.0, 200.0, 2.0)


def test_plan_from_pose_avoids_a_first_turn_into_a_near_obstacle():
    from guidance.homing import plan_home_from_pose, turn_arc

    start, goal, heading, radius = (0.0, 23.0), (180.0, 20.0), math.radians(60.0), 25.0
    plain = plan_home(start, goal, POSE_OBS, POSE_WS, SAFETY, PARAMS)
    d = plain.waypoints[1] - plain.waypoints[0]
    turn = math.atan2(d[1], d[0]) - heading
    flown, _ = turn_arc(start, heading, turn, radius, 1.0)  # the plain plan's first turn, flown at the radius
    assert math.degrees(turn) < -70.0 and distance_to_obstacle(flown, POSE_OBS[0]).min() < 6.0  # 10 m needed
    plan = plan_home_from_pose(start, heading, goal, POSE_OBS, POSE_WS, SAFETY, PARAMS, radius)
    assert plan.found and "arc of +" in plan.reason  # turns away from the obstacle first
    assert plan.min_clearance_m >= SAFETY  # every leg, the arc's included
    w = plan.waypoints
    assert np.allclose(w[0], start) and np.allclose(w[-1], goal)
    first = math.atan2(w[1, 1] - w[0, 1], w[1, 0] - w[0, 0])
    assert abs(first - heading) < math.radians(10.0)  # it starts along the vehicle's heading
    assert plan.length_m < plain.length_m + 2.0 * math.pi * radius  # the detour is less than a full circle


def test_plan_from_pose_is_the_plain_plan_when_the_heading_already_fits():
    from guidance.homing import plan_home_from_pose

    start, goal = (0.0, 23.0), (180.0, 20.0)
    plain = plan_home(start, goal, POSE_OBS, POSE_WS, SAFETY, PARAMS)
    d = plain.waypoints[1] - plain.waypoints[0]
    plan = plan_home_from_pose(start, math.atan2(d[1], d[0]), goal, POSE_OBS, POSE_WS, SAFETY, PARAMS, 25.0)
    assert np.array_equal(plan.waypoints, plain.waypoints) and plan.reason == plain.reason


def test_mission_replans_homing_when_the_approach_point_moves_far_from_it_only():
    from autopilot.__main__ import mission_settings
    from autopilot.homing_docking import DockEstimate, Mission, Phase
    from configs.autopilot import load_autopilot
    from configs.docking import load_docking
    from configs.homing import load_homing as _lh
    from configs.los import load_los

    objs = {"autopilot": load_autopilot(), "homing": _lh(), "docking": load_docking(), "los": load_los()}
    m = Mission(mission_settings(objs), ())
    cfg = m.s.mission
    assert cfg.homing_replan_shift_m == 10.0 and cfg.replan_period_s == 10.0 and cfg.approach_distance_m == 100.0
    nodes = np.array([[-150.0, -260.0], [-150.0, 260.0], [0.0, 0.0]])
    pos = np.array([-400.0, 0.0])

    def dock(h_deg: float, t: float) -> DockEstimate:
        return DockEstimate((0.0, 0.0, 10.0), math.radians(h_deg), nodes, 2, t)

    m.step(0.0, pos, 0.0, 1.5, dock(0.0, 0.0))
    assert m.phase is Phase.HOMING and m.plans == 1 and np.allclose(m.homing_goal, (-100.0, 0.0))
    m.step(5.0, pos, 0.0, 1.5, dock(4.0, 5.0))  # moved 7 m: below the shift
    assert m.plans == 1
    m.step(6.0, pos, 0.0, 1.5, dock(10.0, 6.0))  # moved 17 m, but only 6 s after the plan
    assert m.plans == 1
    m.step(10.0, pos, 0.0, 1.5, dock(10.0, 10.0))  # 10 s: replanned to the moved point
    assert m.plans == 2 and np.allclose(m.homing_goal, (-100.0 * math.cos(math.radians(10.0)),
                                                       -100.0 * math.sin(math.radians(10.0))))
    near = m.homing_goal + np.array([-60.0, 0.0])  # within the approach distance of the point: no chasing
    m.step(30.0, near, 0.0, 1.5, dock(30.0, 30.0))
    assert m.plans == 2 and m.phase is Phase.HOMING


def test_plan_from_pose_marks_a_start_with_no_flyable_first_turn():
    """Heading straight at an obstacle 12 m away, no turn at 25 m keeps the 10 m safety radius: the plain plan
    comes back marked turn_feasible=False (a vehicle flying a plan keeps it rather than take this one)."""
    from guidance.homing import plan_home_from_pose

    start = (60.0 - 42.0, 50.0)  # 12 m from the surface of POSE_OBS[0], heading at its centre
    plan = plan_home_from_pose(start, 0.0, (180.0, 20.0), POSE_OBS, POSE_WS, SAFETY, PARAMS, 25.0)
    assert plan.found and not plan.turn_feasible
    away = plan_home_from_pose(start, math.pi, (180.0, 20.0), POSE_OBS, POSE_WS, SAFETY, PARAMS, 25.0)
    assert away.found and away.turn_feasible and "arc of" in away.reason


def test_mission_keeps_its_plan_when_the_replan_cannot_be_turned_onto():
    """A replan (the approach point moved with the dock's yaw) that the vehicle cannot turn onto from its pose
    near an obstacle is not taken: the vehicle keeps the plan it is flying (sweep seed 2 plant #18 switched
    sides of an obstacle 27 m from it, could not make the turn and touched it)."""
    from autopilot.__main__ import mission_settings
    from autopilot.homing_docking import DockEstimate, Mission, Phase
    from configs.autopilot import load_autopilot
    from configs.docking import load_docking
    from configs.homing import load_homing as _lh
    from configs.los import load_los

    objs = {"autopilot": load_autopilot(), "homing": _lh(), "docking": load_docking(), "los": load_los()}
    obstacles = (Circle((-250.0, 0.0), 30.0),)
    m = Mission(mission_settings(objs), obstacles)
    nodes = np.array([[-150.0, -260.0], [-150.0, 260.0], [0.0, 0.0]])

    def dock(h_deg: float, t: float) -> DockEstimate:
        return DockEstimate((0.0, 0.0, 10.0), math.radians(h_deg), nodes, 2, t)

    m.step(0.0, np.array([-400.0, 0.0]), 0.0, 1.5, dock(0.0, 0.0))
    assert m.phase is Phase.HOMING and m.plans == 1
    flown = m.path
    events: list[str] = []
    # 12 m from the obstacle's surface, heading at its centre, the approach point moved 17 m
    out = m.step(10.0, np.array([-292.0, 0.0]), 0.0, 1.5, dock(10.0, 10.0))
    events += out.events
    assert m.plans == 2 and m.path is flown
    assert any("cannot be turned onto from the pose, keeping the plan" in e for e in events)


class _HeldPlanner:
    """An executor whose jobs run only when released: a plan that takes as long as the test wants."""

    def __init__(self) -> None:
        self.jobs: list = []

    def submit(self, fn, *args):
        from concurrent.futures import Future

        fut: Future = Future()
        self.jobs.append((fut, fn, args))
        return fut

    def release(self, exc: Exception | None = None) -> None:
        for fut, fn, args in self.jobs:
            if exc is not None:
                fut.set_exception(exc)
            else:
                fut.set_result(fn(*args))
        self.jobs.clear()


def test_mission_plans_homing_in_the_background_with_a_planner():
    """With a planner (the real-time daemon's worker thread) the tick that needs a plan only asks for it: the
    vehicle holds its course until the plan is done, then flies the same plan the tick would have made; a
    result that comes after homing ended is dropped; a planner that fails fails the mission, not the loop."""
    from autopilot.__main__ import mission_settings
    from autopilot.homing_docking import DockEstimate, Mission, Phase
    from configs.autopilot import load_autopilot
    from configs.docking import load_docking
    from configs.homing import load_homing as _lh
    from configs.los import load_los

    objs = {"autopilot": load_autopilot(), "homing": _lh(), "docking": load_docking(), "los": load_los()}
    settings = mission_settings(objs)
    obstacles = (Circle((-250.0, 20.0), 30.0),)
    nodes = np.array([[-150.0, -260.0], [-150.0, 260.0], [0.0, 0.0]])
    pos = np.array([-400.0, 0.0])

    def dock(h_deg: float, t: float) -> DockEstimate:
        return DockEstimate((0.0, 0.0, 10.0), math.radians(h_deg), nodes, 2, t)

    sync = Mission(settings, obstacles)
    sync.step(0.0, pos, 0.3, 1.5, dock(0.0, 0.0))
    held = _HeldPlanner()
    m = Mission(settings, obstacles, planner=held)
    out = m.step(0.0, pos, 0.3, 1.5, dock(0.0, 0.0))
    assert m.phase is Phase.HOMING and m.plans == 1 and len(held.jobs) == 1 and m.path is None
    assert out.psi_d_rad == 0.3 and not any("waypoints" in e for e in out.events)  # holds its course
    out = m.step(0.02, pos, 0.31, 1.5, dock(0.0, 0.02))
    assert m.path is None and out.psi_d_rad == 0.31 and m.plans == 1  # still planning: no second request
    held.release()
    out = m.step(0.04, pos, 0.31, 1.5, dock(0.0, 0.04))
    assert np.array_equal(m.path, sync.path) and np.array_equal(m.homing_goal, sync.homing_goal)
    assert any(e.startswith("homing: ") and "waypoints" in e for e in out.events)
    # a replan that finishes after the vehicle has gone on to docking is not adopted
    m.step(10.0, pos, 0.3, 1.5, dock(20.0, 10.0))
    assert m.plans == 2 and len(held.jobs) == 1
    path = m.path
    m.phase = Phase.DOCKING
    held.release()
    m._collect_homing([])
    assert m.path is path and m._homing_job is None
    # the planner raises: the first plan's failure fails the mission, with the reason
    failing = Mission(settings, obstacles, planner=(bad := _HeldPlanner()))
    failing.step(0.0, pos, 0.3, 1.5, dock(0.0, 0.0))
    bad.release(RuntimeError("grid too large"))
    out = failing.step(0.02, pos, 0.3, 1.5, dock(0.0, 0.02))
    assert failing.phase is Phase.FAILED and any("planner failed" in e and "grid too large" in e for e in out.events)
