"""GUIDED's route round the chart (autopilot.guided_route): planned when the straight line is not clear, followed
by line of sight, handed back on its last leg; a plan in the background, and no way round."""
from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from autopilot.guided_route import GuidedRoute, line_blocked, turn_blocked
from geometry.planar import Circle, segment_clearance, segments_clearance
from guidance.hold import keep_clear_heading
from guidance.homing import turn_arc

START = np.zeros(2)
BEHIND = np.array([90.0, 100.0])  # behind obstacle 0 (N 60 E 50, 30 m) seen from the default start


@pytest.fixture(scope="module")
def ap():
    from harness.inproc import build_autopilot

    return build_autopilot()


def test_a_line_is_blocked_closer_than_the_clearance_or_than_the_vehicle_already_is():
    chart = (Circle((60.0, 50.0), 30.0),)
    assert line_blocked(START, BEHIND, chart, 10.0)  # through the obstacle
    assert not line_blocked(START, np.array([-50.0, 30.0]), chart, 10.0)  # away from it
    assert not line_blocked(START, BEHIND, (), 10.0)
    assert line_blocked(np.array([20.0, 75.0]), np.array([60.0, 92.0]), chart, 10.0)  # passes 9 m from it
    assert not line_blocked(np.array([20.0, 75.0]), np.array([60.0, 92.0]), chart, 5.0)
    # already 4 m from it and running along it at 4 m: no worse than where it is, not blocked
    here = np.array([60.0, 84.0])
    assert not line_blocked(here, here + np.array([10.0, 0.0]), chart, 10.0)


def _fly_route(ap, route, goal, planner=None, dt=0.5, limit=200):
    """The route's steps, the vehicle at 1.5 m/s turning towards each heading asked at most on the planner's
    turning circle (MIS_HOME_TURN_R): the positions."""
    s = ap._route_settings()
    pos, psi, kinds, events = START.copy(), math.radians(30.0), [], []
    track = [pos.copy()]
    rate = 1.5 / s.turn_radius_m
    for k in range(limit):
        st = route.step(k * dt, pos, psi, goal, ap.mission.obstacles, s, planner, events)
        kinds.append(st.kind)
        psi_d = math.atan2(goal[1] - pos[1], goal[0] - pos[0]) if st.kind == "direct" else st.psi_d_rad
        turn = (psi_d - psi + math.pi) % (2.0 * math.pi) - math.pi
        psi += max(-rate * dt, min(rate * dt, turn))
        pos = pos + 1.5 * dt * np.array([math.cos(psi), math.sin(psi)])
        track.append(pos.copy())
        if np.hypot(*(goal - pos)) < 2.0:
            break
    return np.array(track), kinds, events


def test_a_point_behind_an_obstacle_is_reached_round_it_clear_of_the_chart(ap):
    route = GuidedRoute()
    track, kinds, events = _fly_route(ap, route, BEHIND)
    assert kinds[0] == "route" and kinds[-1] == "direct"
    assert events[0].startswith("guided: round the chart to the point")
    assert events[-1] == "guided: round the chart, on the last leg to the point"
    assert np.hypot(*(BEHIND - track[-1])) < 2.0
    clear = segments_clearance(track[:-1], track[1:], ap.mission.obstacles)
    assert clear.min() > 8.0  # 10.1 m measured; the straight line passed through obstacle 0 (clearance 0)
    # handed back, the line from the last leg is judged at half the radius: no second route
    assert sum(1 for e in events if "round the chart to" in e) == 1 and route.routed


def test_a_plan_made_in_the_background_is_awaited_clear_then_flown(ap):
    with ThreadPoolExecutor(max_workers=1) as pool:
        route = GuidedRoute()
        s = ap._route_settings()
        first = route.step(0.0, START, math.radians(30.0), BEHIND, ap.mission.obstacles, s, pool, [])
        assert first.kind == "clear" and route.job is not None
        route.job.result(timeout=30.0)
        nxt = route.step(0.1, START, math.radians(30.0), BEHIND, ap.mission.obstacles, s, pool, [])
    assert nxt.kind == "route" and math.isfinite(nxt.psi_d_rad)


def test_no_way_round_fails_with_the_planner_s_reason(ap):
    walled = (*ap.mission.obstacles, Circle((90.0, 100.0), 25.0))  # the point itself inside an obstacle
    st = GuidedRoute().step(0.0, START, 0.5, BEHIND, walled, ap._route_settings(), None, [])
    assert st.kind == "failed" and st.reason


def test_a_clear_line_is_flown_direct_and_checked_once_a_recheck_period(ap):
    route = GuidedRoute()
    s = ap._route_settings()
    goal = np.array([-50.0, 30.0])
    assert route.step(0.0, START, 0.0, goal, ap.mission.obstacles, s, None, []).kind == "direct"
    assert route.checked_s == 0.0
    route.step(0.5, START, 0.0, goal, ap.mission.obstacles, s, None, [])
    assert route.checked_s == 0.0  # within GuidedRoute's recheck period: not checked again
    route.step(1.0, START, 0.0, goal, ap.mission.obstacles, s, None, [])
    assert route.checked_s == 1.0 and route.path is None


def test_a_turn_that_sweeps_into_the_chart_is_blocked_though_the_line_is_clear():
    chart = (Circle((60.0, 50.0), 30.0),)
    pos, goal = np.array([100.0, 85.0]), np.array([50.0, 95.0])  # the goal to the south, the line 12 m clear
    assert not line_blocked(pos, goal, chart, 10.0)
    # heading 241 deg (towards obstacle 0, 23 m off): the 72 deg turn to port onto the line runs into it
    assert turn_blocked(pos, math.radians(241.0), goal, chart, 25.0, 10.0)
    assert not turn_blocked(pos, math.radians(180.0), goal, chart, 25.0, 10.0)  # already heading down the line


def test_the_heading_kept_clear_is_the_least_turn_whose_sweep_and_course_keep_clear():
    chart = (Circle((60.0, 50.0), 30.0),)
    assert keep_clear_heading(np.array([-50.0, 30.0]), 0.3, (), 25.0, 40.0, 10.0) == 0.3  # nothing charted
    assert keep_clear_heading(np.array([-50.0, 30.0]), 2.0, chart, 25.0, 40.0, 10.0) == pytest.approx(2.0)  # away
    # 9.3 m from obstacle 0 heading 25 deg, the obstacle on the port bow (sweep 1361#0): any turn first runs on
    # towards it (7.6 m at best), so the clearest: to starboard, not Mission.clear_course's quarter turn to port
    pos, psi = np.array([28.8, 73.9]), math.radians(25.0)
    h = keep_clear_heading(pos, psi, chart, 25.0, 40.0, 10.0)
    turn = math.degrees((h - psi + math.pi) % (2 * math.pi) - math.pi)
    assert 0.0 < turn <= 90.0

    def clearance(turn_deg: float) -> float:
        arc, end_h = turn_arc(tuple(pos), psi, math.radians(turn_deg), 25.0, 6.25)
        end = arc[-1] + 40.0 * np.array([math.cos(end_h), math.sin(end_h)])
        return min(min(chart[0].distance(p) for p in arc), segment_clearance(tuple(arc[-1]), tuple(end), chart))

    assert clearance(turn) > 7.5 and clearance(0.0) < 5.0 and clearance(-90.0) < 1.0


def test_a_goal_just_outside_the_radius_is_planned_to_not_given_up(ap):
    """The planner frees a cell only beyond the radius plus half a cell's diagonal: a staging point 10.07 m from
    obstacle 3 (target N 60 E 95, its line turned to 30 deg) had no free cell, and the point was given up."""
    goal = np.array([94.6, 115.0])
    assert 10.0 <= min(ob.distance(goal) for ob in ap.mission.obstacles) < 10.2
    st = GuidedRoute().step(0.0, np.array([150.0, 150.0]), math.radians(200.0), goal, ap.mission.obstacles,
                            ap._route_settings(), None, [])
    assert st.kind == "route", st


def test_a_planner_that_fails_is_waited_out_clear_of_the_chart(ap):
    class Broken:
        def submit(self, fn, *args):
            from concurrent.futures import Future

            f: Future = Future()
            f.set_exception(RuntimeError("the planner process died"))
            return f

    route, s, events = GuidedRoute(), ap._route_settings(), []
    assert route.step(0.0, START, 0.5, BEHIND, ap.mission.obstacles, s, Broken(), events).kind == "clear"
    st = route.step(0.1, START, 0.5, BEHIND, ap.mission.obstacles, s, Broken(), events)
    assert st.kind == "clear" and math.isfinite(st.psi_d_rad) and route.retry_s == pytest.approx(0.1 + s.replan_s)
    assert any("the planner failed (RuntimeError" in e for e in events)
