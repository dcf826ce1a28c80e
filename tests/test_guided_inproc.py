"""GUIDED in the in-process lockstep harness (harness.inproc, the same steps as the two processes).

In a current: sweep variations whose current made the vehicle come down onto the point from up-current, or
beside it, and whose hold then swung out to 8.4-8.9 m (guidance.goto.approach_aim). Now the transit goes round
by the staging point down-current and runs up the line onto the point, and the hold keeps within 5 m, at the
depth, nose into the current.

Behind an obstacle: the transit goes round the chart on the homing planner's route (autopilot.guided_route).

With a buoyancy error: a hull that slows down cannot hold its depth; the plant family's variation with 239 N
of it sank from the point to the floor. Now GUIDED gives the point up for the depth and circles as HOLD does
(autopilot.core, GUID_DEPTH_BAND). Without one, a hull crabbing in a weak current rose on its cross-flow lift;
now the stern plane holds it (autopilot.control.slow_depth)."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot.core import Mode
from configs.scenario import DEFAULT_SCENARIO
from harness.inproc import run_scenario, sweep_scenario

pytestmark = pytest.mark.slow

TARGET_N, TARGET_E, TARGET_DEPTH = -50.0, 30.0, 5.0


def _fly(sc, target: tuple[float, float] = (TARGET_N, TARGET_E)) -> tuple[dict, np.ndarray]:
    """GUIDED to the point from the first tick to the 900 s limit: the result, and the truth per tick (t, north,
    east, depth, heading, current north and east)."""
    sc = replace(sc, run=replace(sc.run, time_limit_s=900.0), judge=replace(sc.judge, time_limit_s=900.0))
    rows: list[tuple[float, ...]] = []

    def probe(world, ap, out):
        if not rows:
            ap.set_mode(Mode.GUIDED)
            ap.set_guided_target(target[0], target[1], TARGET_DEPTH)
        x, c = world.x, world.current_ned
        rows.append((world.t_s, x[6], x[7], x[8], x[11], c[0], c[1]))

    res = run_scenario(sc, probe=probe, truth=False)
    return res, np.array(rows)


@pytest.mark.parametrize("seed, index", [(6, 2), (7, 3)])  # currents of 0.12 and 0.16 m/s
def test_guided_in_a_current_arrives_up_the_line_and_holds_within_5_m(seed, index):
    res, a = _fly(sweep_scenario(seed, index))
    assert res["reason"] == "time_limit"  # nothing touched, the hold went on to the end
    events = [e for _t, e in res["events"] if e.startswith("guided")]
    assert "guided: on the approach up-current" in events
    arrived = [t for t, e in res["events"] if e.startswith("guided: arrived") and e.endswith("into the current")]
    assert arrived and not any("going back" in e for e in events), events
    k0 = int(np.searchsorted(a[:, 0], arrived[0]))
    assert a[-1, 0] - a[k0, 0] > 500.0  # a hold of several minutes
    dist = np.hypot(a[k0:, 1] - TARGET_N, a[k0:, 2] - TARGET_E)
    assert dist.max() <= 5.0, f"left the 5 m circle: {dist.max():.1f} m"
    assert np.abs(a[k0:, 3] - TARGET_DEPTH).max() < 1.0
    into = np.arctan2(-a[k0:, 6], -a[k0:, 5])
    off = np.degrees(np.abs((a[k0:, 4] - into + math.pi) % (2 * math.pi) - math.pi))
    assert np.percentile(off, 90) < 30.0


def test_guided_gives_the_point_up_for_the_depth_when_a_buoyancy_error_sinks_it():
    sc = sweep_scenario(1, 2, DEFAULT_SCENARIO, DEFAULT_SCENARIO.parent / "sweep_plant.toml")
    assert sc.plant.net_buoyancy_n > 200.0  # heavy by 0.45 % of the weight
    res, a = _fly(sc)
    assert res["reason"] == "time_limit"  # it went to the floor at 485 s before
    circling = [t for t, e in res["events"] if e.startswith("guided") and e.endswith("circling")]
    assert len(circling) == 1 and circling[0] < 600.0
    assert any(e.startswith("hold: circling") for _t, e in res["events"])
    k = int(np.searchsorted(a[:, 0], circling[0]))
    assert np.abs(a[k:, 3] - TARGET_DEPTH).max() < 2.0  # the overshoot while it gathers way
    k1 = int(np.searchsorted(a[:, 0], circling[0] + 120.0))
    assert np.abs(a[k1:, 3] - TARGET_DEPTH).max() < 0.5  # then the depth held, at cruise speed
    # on the 40 m circle about the point (guidance.hold.loiter_circle): 40.2-45.4 m measured; HOLD's circle
    # through where it was, 18-105 m off
    assert any(e.startswith("hold: circling") and e.endswith("about the point") for _t, e in res["events"])
    off = np.hypot(a[k1:, 1] - TARGET_N, a[k1:, 2] - TARGET_E)
    assert 35.0 < off.min() and off.max() < 50.0, (off.min(), off.max())


def test_guided_turns_round_clear_of_the_chart():
    """Sweep variation 2#3 starts at cruise speed beside obstacle 0 and is sent to a point behind it: turned the
    short way round it met the obstacle 20 s after the start; now it turns the other way
    (guidance.goto.clear_turn), arrives and holds."""
    res, a = _fly(sweep_scenario(2, 3))
    assert res["reason"] == "time_limit"
    arrived = [t for t, e in res["events"] if e.startswith("guided: arrived")]
    assert arrived
    k0 = int(np.searchsorted(a[:, 0], arrived[0]))
    assert np.hypot(a[k0:, 1] - TARGET_N, a[k0:, 2] - TARGET_E).max() <= 5.0


def test_guided_goes_round_the_chart_to_a_point_behind_an_obstacle():
    """Sweep variation 1#0 sent to N 90 E 100, behind obstacle 0 from its start: flown straight at it the vehicle
    met obstacle 0 (clearance 2.0 m, the run ended); now it goes round on the homing planner's route
    (autopilot.guided_route), keeps the safety radius (10 m), arrives and holds."""
    from geometry.planar import distance_to_obstacle

    sc = sweep_scenario(1, 0)
    res, a = _fly(sc, (90.0, 100.0))
    assert res["reason"] == "time_limit"
    assert any(e.startswith("guided: round the chart to the point") for _t, e in res["events"])
    clearance = min(float(distance_to_obstacle(a[:, 1:3], ob).min()) for ob in sc.obstacles)
    assert clearance >= 9.0, f"{clearance:.1f} m from the chart"  # 11.0 m measured; the radius less tracking
    arrived = [t for t, e in res["events"] if e.startswith("guided: arrived")]
    assert arrived
    k0 = int(np.searchsorted(a[:, 0], arrived[0]))
    assert np.hypot(a[k0:, 1] - 90.0, a[k0:, 2] - 100.0).max() <= 5.0


def test_guided_holds_its_depth_with_the_stern_plane_below_its_reversal_speed():
    """Sweep variation 3#0 held at N 105 E 30 in a 0.12-0.15 m/s current: crabbing at 0.05 m/s through the
    water, the hull's cross-flow lift (Z_vv v^2, ~2.5 N) raised it 1 m in 450 s with the planes neutral, and
    GUIDED gave the point up for the depth at 599 s. Now the slow depth law has the stern plane
    (autopilot.control.slow_depth: trailing edge up to go down, at these speeds): 0.44 m off at most."""
    res, a = _fly(sweep_scenario(3, 0), (105.0, 30.0))
    assert res["reason"] == "time_limit"
    assert not any(e.endswith("circling") for _t, e in res["events"] if e.startswith("guided"))
    arrived = [t for t, e in res["events"] if e.startswith("guided: arrived")]
    assert arrived
    k0 = int(np.searchsorted(a[:, 0], arrived[0]))
    assert np.abs(a[k0:, 3] - TARGET_DEPTH).max() < 0.6, np.abs(a[k0:, 3] - TARGET_DEPTH).max()
    last = a[:, 0] > a[-1, 0] - 60.0
    assert np.abs(a[last, 3] - TARGET_DEPTH).max() < 0.15  # the last minute: back on it


def test_guided_goes_round_the_platform():
    """The default scenario sent to a point 25 m up-current of the dock, at the dock's depth: the approach line up
    the current ran through the platform, and the vehicle passed 8.4 m from the dock's origin. Now the platform
    (a keep-out of the homing safety radius round the dock estimate) is in the approach line's and the route's
    chart: 19.3 m at the closest, and the hold within 5 m."""
    from configs.scenario import load_scenario

    point = (283.5, 188.6)
    sc = load_scenario(DEFAULT_SCENARIO)
    sc = replace(sc, run=replace(sc.run, time_limit_s=700.0), judge=replace(sc.judge, time_limit_s=700.0))
    rows: list[tuple[float, ...]] = []

    def probe(world, ap, out):
        if not rows:
            ap.set_mode(Mode.GUIDED)
            ap.set_guided_target(point[0], point[1], 10.0)
        d = world.dock.pose(world.t_s)
        rows.append((world.t_s, world.x[6], world.x[7], d.position_ned[0], d.position_ned[1]))

    res = run_scenario(sc, probe=probe, truth=False)
    assert res["reason"] == "time_limit"
    a = np.array(rows)
    to_dock = np.hypot(a[:, 1] - a[:, 3], a[:, 2] - a[:, 4])
    assert to_dock.min() > 15.0, to_dock.min()
    arrived = [t for t, e in res["events"] if e.startswith("guided: arrived")]
    assert arrived
    k0 = int(np.searchsorted(a[:, 0], arrived[0]))
    assert np.hypot(a[k0:, 1] - point[0], a[k0:, 2] - point[1]).max() <= 5.0
