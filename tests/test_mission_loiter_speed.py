"""NAV_LOITER_TIME and DO_CHANGE_SPEED in uploaded missions: validation, the plan, and the sequencer flying them
(a kinematic vehicle that turns as asked, 1 m/s or the speed the mission sets)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.mission_items import (
    ChangeSpeed,
    Loiter,
    MissionItem,
    MissionLimits,
    Waypoint,
    to_plan,
    validate_item,
)
from autopilot.homing_docking import Phase
from autopilot.uploaded_mission import Sequencer
from guidance.los import LosParams, orbit_heading

LIMITS = MissionLimits(36.8, -121.9, 50.0, 20000.0)


def local(seq, command, n=0.0, e=0.0, z=0.0, p1=0.0, p2=0.0, p3=0.0, frame=mavlink.MAV_FRAME_LOCAL_NED):
    return MissionItem(seq=seq, frame=frame, command=command, current=0, autocontinue=1, param1=p1, param2=p2,
                       param3=p3, param4=0.0, x=round(n * 1e4), y=round(e * 1e4), z=z)


@pytest.mark.parametrize("item, result", [
    (local(1, 178, p2=1.0, frame=2), mavlink.MAV_MISSION_ACCEPTED),
    (local(1, 178, p2=-1.0, frame=2), mavlink.MAV_MISSION_ACCEPTED),
    (local(1, 178, p2=5.0, frame=2), mavlink.MAV_MISSION_INVALID_PARAM2),
    (local(1, 178, p2=float("nan"), frame=2), mavlink.MAV_MISSION_INVALID_PARAM2),
    (local(1, 178, p2=1.0), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),  # a speed has no place
    (local(1, 19, 100.0, 0.0, 5.0, p1=60.0, p3=20.0), mavlink.MAV_MISSION_ACCEPTED),
    (local(1, 19, 100.0, 0.0, 5.0, p1=-1.0), mavlink.MAV_MISSION_INVALID_PARAM1),
    (local(1, 19, 100.0, 0.0, 80.0, p1=10.0), mavlink.MAV_MISSION_INVALID_PARAM7),  # beyond FS_MAX_DEPTH
    (local(1, 19, 100.0, 0.0, 5.0, p1=10.0, p3=float("inf")), mavlink.MAV_MISSION_INVALID_PARAM3),
])
def test_loiter_and_speed_items_are_validated(item, result):
    assert validate_item(item, LIMITS)[0] == result


def test_orbit_heading_is_the_tangent_corrected_towards_the_circle():
    c = np.zeros(2)
    assert orbit_heading(np.array([0.0, -20.0]), c, 20.0, 10.0) == pytest.approx(0.0)  # west of it: north
    assert orbit_heading(np.array([20.0, 0.0]), c, 20.0, 10.0) == pytest.approx(math.pi / 2)  # north: east
    outside = orbit_heading(np.array([40.0, 0.0]), c, 20.0, 10.0)
    assert math.pi / 2 < outside < math.pi  # outside: turned in (towards south)


def test_the_sequencer_flies_a_speed_change_then_loiters_for_its_time_then_goes_on():
    items = [local(0, 178, p2=1.2, frame=2), local(1, 19, 200.0, 0.0, 6.0, p1=120.0, p3=20.0),
             local(2, 16, 200.0, 300.0, 8.0)]
    plan = to_plan(items, LIMITS)
    assert [type(s.action) for s in plan] == [ChangeSpeed, Loiter, Waypoint]
    assert plan[1].action == Loiter(200.0, 0.0, 6.0, 120.0, 20.0)
    seq = Sequencer(LosParams(lookahead_m=10.0, acceptance_radius_m=5.0), 5.0, 40.0)
    seq.load(plan)
    pos, t, dt = np.zeros(2), 0.0, 0.5
    log = []
    while t < 900.0 and not seq.finished:
        cmd = seq.step(t, pos, Phase.HOMING)
        if cmd is None:
            break
        log.append((t, cmd.seq, cmd.speed_m_s, cmd.depth_d_m, float(np.hypot(*(pos - [200.0, 0.0])))))
        pos = pos + cmd.speed_m_s * dt * np.array([math.cos(cmd.psi_d_rad), math.sin(cmd.psi_d_rad)])
        t += dt
    assert seq.finished and seq.reached == [0, 1, 2]
    assert {s for _t, _q, s, _d, _r in log} == {1.2}  # the changed speed on every leg after it
    loiter = [(tt, r) for tt, q, _s, d, r in log if q == 1 and r < 30.0]
    start = min(tt for tt, r in loiter if r <= 5.0)  # arrived at the point
    circling = [r for tt, r in loiter if tt > start + 60.0]  # once on the circle
    assert circling and all(17.0 < r < 23.0 for r in circling), (min(circling), max(circling))
    leave = max(tt for tt, q, *_ in log if q == 1)
    assert leave - start == pytest.approx(120.0, abs=1.0)  # circled for its time, then on to the waypoint
    assert next(d for _t, q, _s, d, _r in log if q == 2) == 8.0


def test_do_jump_unrolls_as_ardupilot_runs_it_and_the_server_follows_the_repeats(tmp_path):
    from autopilot.gcs.mission_items import CMD_JUMP, validate_mission
    from autopilot.gcs.mission_protocol import MissionServer

    items = [local(0, 16, 100.0, 0.0, 5.0), local(1, 16, 100.0, 100.0, 5.0),
             local(2, CMD_JUMP, p1=0.0, p2=2.0, frame=2), local(3, 21, frame=2)]
    assert [validate_item(it, LIMITS)[0] for it in items] == [mavlink.MAV_MISSION_ACCEPTED] * 4
    assert [s.seq for s in to_plan(items, LIMITS)] == [0, 1, 0, 1, 0, 1, 3]  # the loop flown 1 + 2 times
    bad = [(local(2, CMD_JUMP, p1=2.0, frame=2), mavlink.MAV_MISSION_INVALID_PARAM1),  # to itself
           (local(2, CMD_JUMP, p1=3.0, frame=2), mavlink.MAV_MISSION_INVALID_PARAM1),  # forward
           (local(2, CMD_JUMP, p1=0.0, p2=-1.0, frame=2), mavlink.MAV_MISSION_INVALID_PARAM2),  # for ever
           (local(2, CMD_JUMP, p1=0.5, frame=2), mavlink.MAV_MISSION_INVALID_PARAM1)]
    for it, result in bad:
        assert validate_item(it, LIMITS)[0] == result
    # a jump's count is not reset when an outer jump passes it again (ArduPilot's rule): two nested jumps of 100
    # fly 1 + 100 + 100 times; a long loop repeated 100 times is what exceeds the bound
    nested = [local(0, 16, 100.0, 0.0, 5.0), local(1, CMD_JUMP, p1=0.0, p2=100.0, frame=2),
              local(2, CMD_JUMP, p1=0.0, p2=100.0, frame=2)]
    assert len(to_plan(nested, LIMITS)) == 201 and validate_mission(nested, LIMITS)[0] == 0
    long_loop = [local(i, 16, 100.0 + i, 0.0, 5.0) for i in range(100)] + [local(100, CMD_JUMP, p2=100.0, frame=2)]
    assert validate_mission(long_loop, LIMITS)[0] == mavlink.MAV_MISSION_INVALID_PARAM2  # 10100 steps

    srv = MissionServer(tmp_path / "m.json", 36.8, -121.9, 50.0, 20000.0)
    srv._commit(items, lambda _m: None, (255, 190), 0)
    seen = []
    while not srv.finished:
        remaining = [s.seq for s in srv.plan(from_current=True)]
        seen.append((srv.current_seq, remaining))
        assert srv.set_reached(remaining[0])
    assert [c for c, _r in seen] == [0, 1, 0, 1, 0, 1, 3]
    assert seen[3][1] == [1, 0, 1, 3]  # what the sequencer is given after the first repeat has begun
    assert srv.set_current(1) and srv.plan(from_current=True)[0].seq == 1 and len(srv.plan(True)) == 6
