"""HOLD: a circle MIS_LOITER_R in radius through the vehicle's position, along its heading, on the side the
chart leaves clear (guidance.hold), flown by guidance.los.orbit_heading in either direction; and, flown in
the default scenario, a HOLD taken while heading for an obstacle that does not touch it."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from geometry.planar import Circle
from guidance.hold import disc_clearance, hold_circle
from guidance.los import orbit_heading


def test_the_circle_is_tangent_to_the_heading_on_the_clearer_side():
    pos, psi, r = np.array([0.0, 0.0]), 0.0, 40.0  # heading north: starboard is east
    free = hold_circle(pos, psi, r, (), 20.0)
    assert free is not None and free.clockwise  # nothing charted: both clear, starboard first
    assert free.center_ne == pytest.approx([0.0, 40.0], abs=1e-9)
    east_rock = (Circle((0.0, 100.0), 30.0),)  # 100 m to starboard: the starboard disc reaches 10 m into it
    c = hold_circle(pos, psi, r, east_rock, 20.0)
    assert c is not None and not c.clockwise and c.center_ne == pytest.approx([0.0, -40.0], abs=1e-9)
    assert disc_clearance(c.center_ne, r, east_rock) == pytest.approx(140.0 - 30.0 - 40.0)
    both = (Circle((0.0, 115.0), 20.0), Circle((0.0, -115.0), 20.0))  # each disc 15 m from a rock
    assert hold_circle(pos, psi, r, both, 20.0) is None
    assert hold_circle(pos, psi, r, both, 15.0) is not None


def test_the_loiter_circle_is_about_the_point_flown_the_way_the_vehicle_goes_round_it():
    from guidance.hold import loiter_circle

    point, r = np.array([0.0, 0.0]), 40.0
    east_of_it = np.array([0.0, 5.0])  # clockwise there (north, east, south, west) is heading south
    cw = loiter_circle(point, east_of_it, math.pi, r, (), 20.0)
    assert cw is not None and cw.clockwise and cw.center_ne == pytest.approx(point) and cw.radius_m == r
    ccw = loiter_circle(point, east_of_it, 0.0, r, (), 20.0)  # heading north there: anticlockwise
    assert ccw is not None and not ccw.clockwise
    rock = (Circle((0.0, 75.0), 20.0),)  # 15 m outside the disc
    assert loiter_circle(point, east_of_it, 0.0, r, rock, 20.0) is None
    assert loiter_circle(point, east_of_it, 0.0, r, rock, 10.0) is not None


@pytest.mark.parametrize("clockwise", [True, False])
def test_orbit_heading_runs_along_the_circle_and_turns_in_from_outside(clockwise):
    center, r, look = np.array([0.0, 0.0]), 40.0, 10.0
    on_north = orbit_heading(np.array([40.0, 0.0]), center, r, look, clockwise)
    assert on_north == pytest.approx(math.pi / 2 if clockwise else -math.pi / 2)  # east (cw) or west (ccw)
    outside = orbit_heading(np.array([50.0, 0.0]), center, r, look, clockwise)
    turn_in = math.atan2(10.0, 10.0)  # 10 m out, 10 m lookahead: 45 deg towards the centre (south)
    assert outside == pytest.approx(math.pi / 2 + turn_in if clockwise else -math.pi / 2 - turn_in)


@pytest.mark.slow
def test_a_hold_taken_heading_for_an_obstacle_turns_away_then_circles_clear_of_the_chart(monkeypatch):
    """The default scenario, HOLD at 10 s: the vehicle (1.4 m/s, heading 52 deg) has obstacle 0 (r 30 m) 34 m
    ahead, and both tangent circles reach into it. HOLD's old straight course touched it at 34 s; now the
    vehicle turns away on its course until a circle is clear (by 20 m) and circles it at the hold's depth. It
    searches the chart for that turn every MIS_CLEAR_S, not every tick (a search is up to 25 turns checked)."""
    import autopilot.core
    from autopilot.core import Mode
    from configs.autopilot import load_autopilot
    from configs.scenario import DEFAULT_SCENARIO, load_scenario
    from harness.inproc import run_scenario

    searches: list[float] = []
    search = autopilot.core.keep_clear_heading

    def counted(*args, **kwargs):
        searches.append(0.0)
        return search(*args, **kwargs)

    monkeypatch.setattr(autopilot.core, "keep_clear_heading", counted)

    sc = load_scenario(DEFAULT_SCENARIO)
    sc = replace(sc, run=replace(sc.run, time_limit_s=400.0), judge=replace(sc.judge, time_limit_s=400.0))
    obstacles = sc.obstacles
    seen: dict[str, list] = {"t": [], "ne": [], "depth": [], "circle": []}

    def probe(world, ap, out):
        if world.t_s >= 10.0 and ap.mode is not Mode.HOLD:
            ap.set_mode(Mode.HOLD)
        if ap.mode is Mode.HOLD and world.step_index % 25 == 0:
            seen["t"].append(world.t_s)
            seen["ne"].append(np.array(world.x[6:8]))
            seen["depth"].append(float(world.x[8]))
            seen["circle"].append(ap.hold_circle)

    r = run_scenario(sc, probe=probe, truth=False)
    assert r["reason"] == "time_limit", r  # no contact of any kind in 390 s of HOLD
    t, ne = np.array(seen["t"]), np.array(seen["ne"])
    clearance = np.array([min(ob.distance(p) for ob in obstacles) for p in ne])
    circles = [c for c in seen["circle"] if c is not None]
    assert circles and all(c is circles[0] for c in circles)  # one circle, chosen once
    chosen_at = t[next(i for i, c in enumerate(seen["circle"]) if c is not None)]
    assert 20.0 < chosen_at < 150.0, chosen_at  # not at once (both sides blocked), but soon after turning away
    # the turn away (guidance.hold.keep_clear_heading): 13.9 m measured (13.6 searched every tick); 7.7 m with the
    # quarter turn of Mission.clear_course (a 90 deg turn at 1.4 m/s advances ~20 m), 2.4 m at control.toml's 3 deg/s
    assert clearance[t < chosen_at].min() > 5.0, clearance[t < chosen_at].min()
    # searched once a MIS_CLEAR_S (1 s) while no circle was clear: 50 searches in the 50.5 s to the circle, not
    # one a tick (2525); each took up to 9 ms, which made the real-time loop late
    recheck_s = load_autopilot().mission.clear_recheck_s
    assert 0.5 * (chosen_at - 10.0) / recheck_s < len(searches) <= (chosen_at - 10.0) / recheck_s + 2, len(searches)
    # on the circle: the homing safety radius and more (the disc was chosen 20 m clear)
    assert clearance[t >= chosen_at].min() > 15.0, clearance[t >= chosen_at].min()
    settled = t > chosen_at + 90.0
    ring = np.hypot(*(ne[settled] - circles[0].center_ne).T)
    assert 30.0 < ring.min() and ring.max() < 50.0, (ring.min(), ring.max())  # on the 40 m circle
    assert np.abs(np.array(seen["depth"])[settled] - 8.0).max() < 1.0  # the hold's depth


def test_keep_course_holds_a_clear_course_and_turns_off_a_blocked_one_by_the_least_clear_turn():
    from guidance.hold import _turn_clearance, keep_course

    pos, r, look, safety = np.array([0.0, 0.0]), 25.0, 40.0, 10.0
    rock = (Circle((64.0, 0.0), 30.0),)  # 34 m ahead of a vehicle heading north
    assert keep_course(pos, 0.0, math.pi / 2, rock, r, look, safety) == pytest.approx(math.pi / 2)  # east: clear
    assert keep_course(pos, 0.0, 0.0, (), r, look, safety) == 0.0  # nothing charted
    h = keep_course(pos, 0.0, 0.0, rock, r, look, safety)  # north, into the rock: turned off it
    assert _turn_clearance(pos, 0.0, h, rock, r, look) >= safety
    assert math.radians(30.0) <= abs(h) <= math.radians(90.0), math.degrees(h)  # the least turn (15 deg steps)
    less = abs(h) - math.radians(15.0)  # one step less, either way, does not keep clear
    assert max(_turn_clearance(pos, 0.0, sd * less, rock, r, look) for sd in (1.0, -1.0)) < safety
    # a course a vehicle already 6 m off the chart is held if it keeps what the vehicle has, less 0.5 m
    near = np.array([28.0, 0.0])  # 6 m short of the rock, heading away from it
    assert keep_course(near, math.pi, math.pi, rock, r, look, safety) == pytest.approx(math.pi)


@pytest.mark.slow
def test_surface_taken_heading_for_an_obstacle_rises_clear_of_the_chart():
    """The default scenario, SURFACE at 10 s, 34 m short of obstacle 0 and heading for it: the course it was
    entered on is blocked, so it takes the least turn that keeps the homing safety radius and holds that while it
    rises (guidance.hold.keep_course): 18.7 m measured at the closest. Mission.clear_course's quarter turn off
    the blocked course, held while that course stayed blocked, passed the obstacle at 7.1 m."""
    from autopilot.core import Mode
    from configs.scenario import DEFAULT_SCENARIO, load_scenario
    from harness.inproc import run_scenario

    sc = load_scenario(DEFAULT_SCENARIO)
    sc = replace(sc, run=replace(sc.run, time_limit_s=70.0), judge=replace(sc.judge, time_limit_s=70.0))
    seen: list[tuple[float, float]] = []  # (clearance m, depth m) while in SURFACE

    def probe(world, ap, out):
        if world.t_s >= 10.0 and ap.mode is not Mode.SURFACE:
            ap.set_mode(Mode.SURFACE)
        if ap.mode is Mode.SURFACE and world.step_index % 10 == 0:
            p = np.array(world.x[6:8])
            seen.append((min(ob.distance(p) for ob in sc.obstacles), float(world.x[8])))

    r = run_scenario(sc, probe=probe, truth=False)
    assert r["reason"] == "time_limit", r  # no contact
    clearance, depth = np.array(seen).T
    assert clearance.min() > 15.0, clearance.min()  # the homing safety radius (10 m) and more
    assert depth[-1] < 0.5, depth[-1]  # surfaced (FS_SURF_DEPTH)
