"""The geofence: its items (autopilot.gcs.fence), its breach test (guidance.fence), and the mission protocol
keeping it as its own list (autopilot.gcs.mission_protocol with mission_type FENCE), through a real MAVLink 2 encoder
and parser as on the wire."""
from __future__ import annotations

import json

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.fence import (
    CIRCLE_EXCLUSION,
    CIRCLE_INCLUSION,
    FENCE,
    POLY_EXCLUSION,
    POLY_INCLUSION,
    fence_from_items,
    items_from_chart,
    validate_fence,
    validate_fence_item,
)
from autopilot.gcs.mission_items import MissionItem, MissionLimits, ned_to_geodetic
from autopilot.gcs.mission_protocol import MissionServer
from configs.autopilot import load_autopilot
from configs.scenario import load_chart_obstacles
from geometry.planar import Circle, Polygon
from guidance.fence import Fence, breach
from tests.test_gcs_missions import Gcs, upload

LIMITS = MissionLimits(36.8, -121.9, 50.0, 20000.0)


def chart() -> tuple:
    obs = load_chart_obstacles(load_autopilot().chart_file)
    return tuple(Circle(o.center, o.radius_m) if hasattr(o, "radius_m") else Polygon(tuple(o.vertices)) for o in obs)


def item(seq, command, p1, n, e, frame=1):
    x, y = (round(n * 1e4), round(e * 1e4)) if frame == 1 else \
        (round(v * 1e7) for v in ned_to_geodetic(n, e, LIMITS.origin_lat_deg, LIMITS.origin_lon_deg))
    return MissionItem(seq=seq, frame=frame, command=command, current=0, autocontinue=0, param1=p1, param2=0.0,
                       param3=0.0, param4=0.0, x=x, y=y, z=0.0, mission_type=FENCE)


def test_the_chart_round_trips_exactly_in_local_items_and_to_a_centimetre_in_global_ones():
    c = chart()
    local = items_from_chart(c, LIMITS, local=True)
    assert [it.command for it in local] == [CIRCLE_EXCLUSION] * 3 + [POLY_EXCLUSION] * 4
    assert fence_from_items(local, LIMITS) == Fence(c)  # exactly: the launcher's upload gives the same plan
    glob = fence_from_items(items_from_chart(c, LIMITS), LIMITS)
    for a, b in zip(glob.exclusions, c):
        pa = [a.center] if isinstance(a, Circle) else list(a.vertices)
        pb = [b.center] if isinstance(b, Circle) else list(b.vertices)
        assert all(abs(u - v) < 0.01 for p, q in zip(pa, pb) for u, v in zip(p, q))


@pytest.mark.parametrize("bad, result", [
    (item(0, 16, 0.0, 0.0, 0.0), mavlink.MAV_MISSION_UNSUPPORTED),  # a waypoint in a fence
    (item(0, CIRCLE_EXCLUSION, -5.0, 0.0, 0.0), mavlink.MAV_MISSION_INVALID_PARAM1),
    (item(0, CIRCLE_EXCLUSION, float("nan"), 0.0, 0.0), mavlink.MAV_MISSION_INVALID_PARAM1),
    (item(0, POLY_EXCLUSION, 2.0, 0.0, 0.0), mavlink.MAV_MISSION_INVALID_PARAM1),  # fewer than 3 vertices
    (item(0, POLY_EXCLUSION, 3.5, 0.0, 0.0), mavlink.MAV_MISSION_INVALID_PARAM1),
    (item(0, CIRCLE_EXCLUSION, 10.0, 30000.0, 0.0), mavlink.MAV_MISSION_INVALID_PARAM5_X),  # beyond range
    (MissionItem(0, 2, CIRCLE_EXCLUSION, 0, 0, 10.0, 0, 0, 0, 0, 0, 0.0, FENCE), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
])
def test_bad_fence_items_are_refused(bad, result):
    assert validate_fence_item(bad, LIMITS)[0] == result


def test_a_polygon_must_be_its_count_of_consecutive_vertices():
    square = [item(i, POLY_EXCLUSION, 4.0, n, e) for i, (n, e) in enumerate([(0, 0), (10, 0), (10, 10), (0, 10)])]
    assert validate_fence(square, LIMITS)[0] == mavlink.MAV_MISSION_ACCEPTED
    assert validate_fence(square[:3], LIMITS)[0] == mavlink.MAV_MISSION_INVALID_PARAM1  # cut short
    mixed = square[:2] + [item(2, POLY_INCLUSION, 4.0, 10, 10)] + square[3:]
    assert "not 4 consecutive" in validate_fence(mixed, LIMITS)[1]
    bowtie = [item(i, POLY_EXCLUSION, 4.0, n, e) for i, (n, e) in enumerate([(0, 0), (10, 10), (10, 0), (0, 5)])]
    assert "not simple" in validate_fence(bowtie, LIMITS)[1]


def test_breach_inside_an_exclusion_or_outside_the_operating_area():
    area = Polygon(((-100.0, -100.0), (400.0, -100.0), (400.0, 400.0), (-100.0, 400.0)))
    f = Fence(chart(), (area,))
    assert breach((0.0, 0.0), f) is None
    assert breach((60.0, 50.0), f) == "inside exclusion zone 0"  # obstacle 0's centre
    assert breach((120.0, 100.0), f) == "inside exclusion zone 3"  # inside the charted polygon
    assert breach((-150.0, 0.0), f) == "outside the operating area"
    assert breach((-150.0, 0.0), Fence(chart())) is None  # no operating area: only the exclusions
    circle_area = Fence((), (Circle((0.0, 0.0), 50.0),))
    assert breach((30.0, 30.0), circle_area) is None and breach((40.0, 40.0), circle_area) is not None


def fence_server(path, **kw) -> MissionServer:
    return MissionServer(path, LIMITS.origin_lat_deg, LIMITS.origin_lon_deg, 50.0, 20000.0, mission_type=FENCE,
                         validate=validate_fence_item, validate_all=validate_fence, **kw)


def fence_msgs(g: Gcs, items: list[MissionItem]) -> list:
    return [g.mav.mission_item_int_encode(1, 1, it.seq, it.frame, it.command, 0, 0, it.param1, 0, 0, 0, it.x, it.y,
                                          0.0, FENCE) for it in items]


def fence_upload(srv: MissionServer, g: Gcs, msgs: list):
    g.to_vehicle(srv, g.mav.mission_count_encode(1, 1, len(msgs), FENCE))
    for _ in range(len(msgs) + 1):
        r = g.last()
        if r.get_type() == "MISSION_ACK":
            return r
        assert r.get_type() == "MISSION_REQUEST_INT" and r.mission_type == FENCE
        g.to_vehicle(srv, msgs[r.seq])
    return g.last()


def test_fence_upload_download_and_store_survive_a_restart(tmp_path):
    path = tmp_path / "fence.json"
    default = tuple(items_from_chart(chart(), LIMITS))
    changed: list[str] = []
    srv, g = fence_server(path, default_items=default, on_changed=changed.append), Gcs()
    # before any upload the fence is the chart, downloadable for a map
    g.to_vehicle(srv, g.mav.mission_request_list_encode(1, 1, FENCE))
    assert (g.last().get_type(), g.last().count, g.last().mission_type) == ("MISSION_COUNT", 7, FENCE)
    assert not path.exists()  # the default is not written
    square = [item(i, POLY_EXCLUSION, 4.0, n, e) for i, (n, e) in enumerate([(0, 0), (10, 0), (10, 10), (0, 10)])]
    area = [item(4, CIRCLE_INCLUSION, 500.0, 0.0, 0.0, frame=5)]
    ack = fence_upload(srv, g, fence_msgs(g, square + area))
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_ACCEPTED, FENCE) and changed == ["fence"]
    got = fence_from_items(srv.items, LIMITS)
    assert len(got.exclusions) == 1 and len(got.inclusions) == 1
    assert json.loads(path.read_text())["format"] == "auv-autopilot fence"
    # a fence whose polygon is cut short is refused as a whole and the stored one kept
    ack = fence_upload(srv, g, fence_msgs(g, square[:3]))
    assert ack.type == mavlink.MAV_MISSION_INVALID_PARAM1 and len(srv.items) == 5
    # a mission-typed item in a fence upload is out of place; a mission request is not this server's list
    again = fence_server(path, default_items=default)
    assert again.items == srv.items and again.generation == srv.generation  # the store, not the chart
    g.to_vehicle(again, g.mav.mission_clear_all_encode(1, 1, FENCE))
    assert g.last().type == mavlink.MAV_MISSION_ACCEPTED and again.items == ()


def test_the_mission_server_without_a_fence_keeps_answering_for_it(tmp_path):
    srv, g = MissionServer(tmp_path / "m.json", 36.8, -121.9, 50.0, 20000.0), Gcs()
    g.to_vehicle(srv, g.mav.mission_count_encode(1, 1, 2, FENCE))
    assert g.last().type == mavlink.MAV_MISSION_UNSUPPORTED
    assert upload(srv, g, []).type == mavlink.MAV_MISSION_ACCEPTED


def test_the_fence_failsafe_trips_on_a_breach_once_a_second_and_clears_back_inside():
    import numpy as np

    from autopilot.core import Mode
    from harness.inproc import build_autopilot

    ap = build_autopilot()
    ap.arm(True)
    ap.set_mode(Mode.AUTO)
    area = Polygon(((-100.0, -100.0), (400.0, -100.0), (400.0, 400.0), (-100.0, 400.0)))
    assert ap.set_fence(Fence(chart()[:3], (area,))) == "fence: 3 exclusion zones, 1 inclusion zones"
    assert ap.mission.obstacles == chart()[:3]  # the planner's chart is the fence's exclusion zones
    events: list[str] = []
    ap._check_fence(10.0, np.array([0.0, 0.0]), events)
    assert events == [] and "fence" not in ap.failsafes.active
    ap._check_fence(10.5, np.array([60.0, 50.0]), events)  # inside obstacle 0, but within the second
    assert events == []
    ap._check_fence(11.0, np.array([60.0, 50.0]), events)
    assert events[0] == "FAILSAFE fence: fence breached: inside exclusion zone 0 -> surface"
    assert ap.mode is Mode.SURFACE and "fence" in ap.failsafes.active
    events.clear()
    ap._check_fence(12.0, np.array([0.0, 0.0]), events)
    assert events == ["fence: back inside"] and "fence" not in ap.failsafes.active
    ap.cfg = type(ap.cfg)(**{**ap.cfg.__dict__, "failsafe": type(ap.cfg.failsafe)(
        **{**ap.cfg.failsafe.__dict__, "action_fence": "continue"})})
    ap.set_mode(Mode.AUTO)
    events.clear()
    ap._check_fence(13.0, np.array([-150.0, 0.0]), events)  # outside the operating area, report only
    assert events == ["FAILSAFE fence: fence breached: outside the operating area -> continue"]
    assert ap.mode is Mode.AUTO
