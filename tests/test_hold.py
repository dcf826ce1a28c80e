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


@pytest.mark.parametrize("clockwise", [True, False])
def test_orbit_heading_runs_along_the_circle_and_turns_in_from_outside(clockwise):
    center, r, look = np.array([0.0, 0.0]), 40.0, 10.0
    on_north = orbit_heading(np.array([40.0, 0.0]), center, r, look, clockwise)
    assert on_north == pytest.approx(math.pi / 2 if clockwise else -math.pi / 2)  # east (cw) or west (ccw)
    outside = orbit_heading(np.array([50.0, 0.0]), center, r, look, clockwise)
    turn_in = math.atan2(10.0, 10.0)  # 10 m out, 10 m lookahead: 45 deg towards the centre (south)
    assert outside == pytest.approx(math.pi / 2 + turn_in if clockwise else -math.pi / 2 - turn_in)


@pytest.mark.slow
def test_a_hold_taken_heading_for_an_obstacle_turns_away_then_circles_clear_of_the_chart():
    """The default scenario, HOLD at 10 s: the vehicle (1.4 m/s, heading 52 deg) has obstacle 0 (r 30 m) 34 m
    ahead, and both tangent circles reach into it. HOLD's old straight course touched it at 34 s; now the
    vehicle turns away on its course until a circle is clear (by 20 m) and circles it at the hold's depth."""
    from autopilot.core import Mode
    from configs.scenario import DEFAULT_SCENARIO, load_scenario
    from harness.inproc import run_scenario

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
    # the turn away (guidance.hold.keep_clear_heading): 13.6 m measured; 7.7 m with the quarter turn of
    # Mission.clear_course (a 90 deg turn at 1.4 m/s advances ~20 m), 2.4 m at control.toml's 3 deg/s
    assert clearance[t < chosen_at].min() > 5.0, clearance[t < chosen_at].min()
    # on the circle: the homing safety radius and more (the disc was chosen 20 m clear)
    assert clearance[t >= chosen_at].min() > 15.0, clearance[t >= chosen_at].min()
    settled = t > chosen_at + 90.0
    ring = np.hypot(*(ne[settled] - circles[0].center_ne).T)
    assert 30.0 < ring.min() and ring.max() < 50.0, (ring.min(), ring.max())  # on the 40 m circle
    assert np.abs(np.array(seen["depth"])[settled] - 8.0).max() < 1.0  # the hold's depth
