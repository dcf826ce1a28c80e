"""The MAVLink mission microservice: every message goes through a real MAVLink 2 encoder and a second parser, as on
the wire (GCS 255/190, vehicle 1/1)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs import mission_protocol as missions_mod
from autopilot.gcs.mission_items import (
    Docking,
    Homing,
    MissionItem,
    Waypoint,
    earth_radii,
    geodetic_to_ned,
    ned_to_geodetic,
)
from autopilot.gcs.mission_protocol import MissionServer

LAT0, LON0 = 36.6, -121.9
MAX_DEPTH, MAX_RANGE = 100.0, 5000.0
NAN = float("nan")


def wire(msg, sender):
    """msg as the receiver sees it: packed by sender, parsed by a fresh MAVLink parser."""
    out = mavlink.MAVLink(None).parse_buffer(msg.pack(sender))
    assert out is not None and len(out) == 1
    return out[0]


class Gcs:
    """One ground station: builds its messages, collects the vehicle's replies as decoded on its side."""

    def __init__(self, sysid: int = 255, compid: int = 190) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.rx: list = []

    def send(self, msg) -> None:  # the vehicle's send()
        self.rx.append(wire(msg, self.vehicle))

    def to_vehicle(self, srv: MissionServer, msg, t: float = 0.0) -> None:
        srv.handle(wire(msg, self.mav), t, self.send)

    def last(self):
        return self.rx[-1]


def wp(g: Gcs, seq, lat, lon, depth, radius=2.0, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, current=0):
    return g.mav.mission_item_int_encode(1, 1, seq, frame, 16, current, 1, 0.0, radius, 0.0, NAN,
                                         round(lat * 1e7), round(lon * 1e7), -depth, 0)


def local_wp(g: Gcs, seq, north, east, depth, radius=0.0):
    return g.mav.mission_item_int_encode(1, 1, seq, mavlink.MAV_FRAME_LOCAL_NED, 16, 0, 1, 0.0, radius, 0.0, 0.0,
                                         round(north * 1e4), round(east * 1e4), depth, 0)


def cmd(g: Gcs, seq, command, frame=mavlink.MAV_FRAME_MISSION, x=0, y=0, z=0.0):
    return g.mav.mission_item_int_encode(1, 1, seq, frame, command, 0, 1, 0.0, 0.0, 0.0, 0.0, x, y, z, 0)


def five_items(g: Gcs) -> list:
    """Home (MAVProxy / QGC WPL line 0), a global waypoint, a local waypoint, homing, docking."""
    lat1, lon1 = ned_to_geodetic(1200.0, 800.0, LAT0, LON0)
    return [g.mav.mission_item_int_encode(1, 1, 0, mavlink.MAV_FRAME_GLOBAL, 16, 1, 1, 0, 0, 0, 0,
                                          round(LAT0 * 1e7), round(LON0 * 1e7), 0.0, 0),
            wp(g, 1, lat1, lon1, 12.5, radius=3.0),
            local_wp(g, 2, 200.0, -100.0, 10.0),
            cmd(g, 3, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH),
            cmd(g, 4, mavlink.MAV_CMD_NAV_LAND, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                x=round(lat1 * 1e7), y=round(lon1 * 1e7))]


def upload(srv: MissionServer, g: Gcs, items: list, t: float = 0.0):
    """Run the GCS side of an upload; returns the vehicle's final MISSION_ACK."""
    g.to_vehicle(srv, g.mav.mission_count_encode(1, 1, len(items), 0), t)
    for _ in range(len(items) + 1):
        r = g.last()
        if r.get_type() == "MISSION_ACK":
            return r
        assert r.get_type() == "MISSION_REQUEST_INT"
        t += 0.01
        g.to_vehicle(srv, items[r.seq], t)
    assert g.last().get_type() == "MISSION_ACK"
    return g.last()


def download(srv: MissionServer, g: Gcs, legacy_seq: int | None = None) -> list:
    g.to_vehicle(srv, g.mav.mission_request_list_encode(1, 1, 0))
    count = g.last()
    assert count.get_type() == "MISSION_COUNT"
    items = []
    for seq in range(count.count):
        req = (g.mav.mission_request_encode if seq == legacy_seq else g.mav.mission_request_int_encode)(1, 1, seq, 0)
        g.to_vehicle(srv, req)
        assert g.last().get_type() == "MISSION_ITEM_INT" and g.last().seq == seq
        items.append(g.last())
    g.to_vehicle(srv, g.mav.mission_ack_encode(1, 1, mavlink.MAV_MISSION_ACCEPTED, 0))
    return items


FIELDS = ("seq", "frame", "command", "autocontinue", "param1", "param2", "param3", "param4", "x", "y", "z",
          "mission_type")


def same(a, b) -> bool:
    return all(getattr(a, f) == getattr(b, f) or (isinstance(getattr(a, f), float) and math.isnan(getattr(a, f))
                                                 and math.isnan(getattr(b, f))) for f in FIELDS)


def dump(items) -> str:
    """Items in a comparable form (NaN parameters, as QGC sends for yaw, are not equal to themselves)."""
    return json.dumps([it.to_dict() for it in items])


@pytest.fixture
def store(tmp_path: Path) -> Path:
    return tmp_path / "mission.json"


def server(store, **kw) -> MissionServer:
    return MissionServer(store, LAT0, LON0, MAX_DEPTH, MAX_RANGE, **kw)


def test_five_item_round_trip_and_plan(store):
    changes = []
    srv, g = server(store, on_changed=changes.append), Gcs()
    sent = five_items(g)
    ack = upload(srv, g, sent)
    assert (ack.type, ack.target_system, ack.target_component) == (mavlink.MAV_MISSION_ACCEPTED, 255, 190)
    assert [m.seq for m in g.rx if m.get_type() == "MISSION_REQUEST_INT"] == [0, 1, 2, 3, 4]
    assert changes == ["mission"] and srv.counters["uploads_accepted"] == 1
    assert (srv.current_seq, len(srv.items)) == (1, 5)
    assert (mavlink.MAV_SEVERITY_INFO, "mission: item 0 taken as home (not flown)") in srv.status

    plan = srv.plan()
    assert [s.seq for s in plan] == [1, 2, 3, 4]
    w1 = plan[0].action
    assert isinstance(w1, Waypoint) and abs(w1.north_m - 1200.0) < 0.02 and abs(w1.east_m - 800.0) < 0.02
    assert w1.depth_m == pytest.approx(12.5) and w1.accept_radius_m == pytest.approx(3.0)
    assert plan[1].action == Waypoint(200.0, -100.0, 10.0, 0.0)
    assert plan[2].action == Homing() and plan[3].action == Docking()

    got = download(srv, g, legacy_seq=2)  # one legacy MISSION_REQUEST: answered with MISSION_ITEM_INT too
    sent_rx = [wire(m, g.mav) for m in sent]
    assert all(same(a, b) for a, b in zip(got, sent_rx)) and len(got) == 5
    assert [m.current for m in got] == [0, 1, 0, 0, 0]
    assert srv.counters["downloads_acked"] == 1


def test_legacy_mission_item_upload_is_scaled_to_int(store):
    srv, g = server(store), Gcs()
    lat, lon = ned_to_geodetic(-300.0, 450.0, LAT0, LON0)
    items = [g.mav.mission_item_encode(1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, 16, 1, 1, 0, 1.5, 0, 0,
                                       lat, lon, -20.0, 0),
             g.mav.mission_item_encode(1, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 16, 0, 1, 0, 0, 0, 0, 12.25, -7.5,
                                       30.0, 0)]
    assert upload(srv, g, items).type == mavlink.MAV_MISSION_ACCEPTED
    lat32, lon32 = wire(items[0], g.mav).x, wire(items[0], g.mav).y  # float32 on the wire
    assert srv.items[0].x == round(lat32 * 1e7) and srv.items[0].y == round(lon32 * 1e7)
    assert (srv.items[1].x, srv.items[1].y) == (122500, -75000)
    a, b = srv.plan()[0].action, srv.plan()[1].action
    assert abs(a.north_m + 300.0) < 0.5 and abs(a.east_m - 450.0) < 0.5 and a.depth_m == 20.0
    assert b == Waypoint(12.25, -7.5, 30.0, 0.0)


def _bad(g: Gcs, kind: str):
    lat, lon = ned_to_geodetic(100.0, 100.0, LAT0, LON0)
    far_lat, far_lon = ned_to_geodetic(4000.0, 3500.0, LAT0, LON0)
    return {
        "unknown command": cmd(g, 1, mavlink.MAV_CMD_NAV_TAKEOFF),
        "waypoint in MISSION frame": wp(g, 1, lat, lon, 5.0, frame=mavlink.MAV_FRAME_MISSION),
        "homing in LOCAL_NED": cmd(g, 1, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=mavlink.MAV_FRAME_LOCAL_NED),
        "terrain frame": wp(g, 1, lat, lon, 5.0, frame=mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT),
        "latitude 91": wp(g, 1, 91.0, lon, 5.0),
        "longitude -181": wp(g, 1, lat, -181.0, 5.0),
        "above the surface": wp(g, 1, lat, lon, -1.0),
        "too deep": wp(g, 1, lat, lon, MAX_DEPTH + 1.0),
        "local above the surface": local_wp(g, 1, 10.0, 10.0, -0.5),
        "local too far": local_wp(g, 1, 4000.0, 3100.0, 5.0),
        "global too far": wp(g, 1, far_lat, far_lon, 5.0),
        "negative radius": wp(g, 1, lat, lon, 5.0, radius=-1.0),
        "NaN depth": g.mav.mission_item_int_encode(1, 1, 1, 6, 16, 0, 1, 0, 0, 0, 0, round(lat * 1e7),
                                                   round(lon * 1e7), NAN, 0),
        "NaN radius": wp(g, 1, lat, lon, 5.0, radius=NAN),
        "legacy NaN latitude": g.mav.mission_item_encode(1, 1, 1, 3, 16, 0, 1, 0, 0, 0, 0, NAN, lon, -5.0, 0),
        "legacy latitude beyond int32": g.mav.mission_item_encode(1, 1, 1, 3, 16, 0, 1, 0, 0, 0, 0, 300.0, lon,
                                                                  -5.0, 0),
    }[kind]


BAD = {
    "unknown command": "MAV_MISSION_UNSUPPORTED",
    "waypoint in MISSION frame": "MAV_MISSION_UNSUPPORTED_FRAME",
    "homing in LOCAL_NED": "MAV_MISSION_UNSUPPORTED_FRAME",
    "terrain frame": "MAV_MISSION_UNSUPPORTED_FRAME",
    "latitude 91": "MAV_MISSION_INVALID_PARAM5_X",
    "longitude -181": "MAV_MISSION_INVALID_PARAM6_Y",
    "above the surface": "MAV_MISSION_INVALID_PARAM7",
    "too deep": "MAV_MISSION_INVALID_PARAM7",
    "local above the surface": "MAV_MISSION_INVALID_PARAM7",
    "local too far": "MAV_MISSION_INVALID_PARAM5_X",
    "global too far": "MAV_MISSION_INVALID_PARAM5_X",
    "negative radius": "MAV_MISSION_INVALID_PARAM2",
    "NaN depth": "MAV_MISSION_INVALID",
    "NaN radius": "MAV_MISSION_INVALID",
    "legacy NaN latitude": "MAV_MISSION_INVALID",
    "legacy latitude beyond int32": "MAV_MISSION_INVALID_PARAM5_X",
}


@pytest.mark.parametrize("kind", sorted(BAD))
def test_invalid_item_is_refused_with_its_result_and_old_mission_kept(store, kind):
    srv, g = server(store), Gcs()
    assert upload(srv, g, five_items(g)).type == mavlink.MAV_MISSION_ACCEPTED
    old, old_bytes = srv.items, store.read_bytes()
    new = [local_wp(g, 0, 50.0, 50.0, 5.0), _bad(g, kind), cmd(g, 2, mavlink.MAV_CMD_NAV_LAND)]
    ack = upload(srv, g, new, t=10.0)
    assert ack.type == getattr(mavlink, BAD[kind])
    assert srv.counters[BAD[kind]] == 1
    assert [m.seq for m in g.rx if m.get_type() == "MISSION_REQUEST_INT"][-2:] == [0, 1]  # stopped at item 1
    assert srv.items == old and store.read_bytes() == old_bytes and not srv.upload_in_progress
    assert dump(server(store).items) == dump(old)


def test_retries_then_timeout_cancels_and_keeps_old_mission(store):
    srv, g = server(store), Gcs()
    upload(srv, g, five_items(g))
    old = srv.items
    g.rx.clear()
    g.to_vehicle(srv, g.mav.mission_count_encode(1, 1, 2, 0), 100.0)
    t = 100.0
    srv.poll(t + 0.2, g.send)
    assert len(g.rx) == 1  # not yet 250 ms
    for k in range(1, 6):
        t += 0.25
        srv.poll(t, g.send)
        assert len(g.rx) == 1 + k and g.last().get_type() == "MISSION_REQUEST_INT" and g.last().seq == 0
    t += 0.25
    srv.poll(t, g.send)
    assert g.last().get_type() == "MISSION_ACK" and g.last().type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert (srv.counters["retries"], srv.counters["timeouts"]) == (5, 1)
    assert srv.items == old and not srv.upload_in_progress
    n = len(g.rx)
    srv.poll(t + 10.0, g.send)
    assert len(g.rx) == n  # idle: nothing more


def test_lost_item_is_re_requested_and_out_of_sequence_item_dropped(store):
    srv, g = server(store), Gcs()
    items = [local_wp(g, i, 10.0 * i, 0.0, 5.0) for i in range(3)]
    g.to_vehicle(srv, g.mav.mission_count_encode(1, 1, 3, 0), 0.0)
    g.to_vehicle(srv, items[0], 0.05)
    srv.poll(0.35, g.send)  # item 1 lost: re-requested
    assert (g.last().get_type(), g.last().seq) == ("MISSION_REQUEST_INT", 1)
    g.to_vehicle(srv, items[2], 0.36)  # out of sequence: dropped, 1 asked again
    assert (g.last().get_type(), g.last().seq, srv.counters["out_of_sequence"]) == ("MISSION_REQUEST_INT", 1, 1)
    g.to_vehicle(srv, items[1], 0.40)
    g.to_vehicle(srv, items[2], 0.45)
    assert g.last().type == mavlink.MAV_MISSION_ACCEPTED and [s.seq for s in srv.plan()] == [0, 1, 2]
    assert srv.counters["retries"] == 1
    g.to_vehicle(srv, items[2], 0.50)  # our ACK lost: the GCS re-sends its last item and is ACKed again
    assert g.last().get_type() == "MISSION_ACK" and g.last().type == mavlink.MAV_MISSION_ACCEPTED
    assert srv.counters["unexpected_items"] == 0 and srv.counters["uploads_accepted"] == 1


def test_gcs_cancel_other_gcs_denied_and_capacity(store):
    srv, g, other = server(store, capacity=4), Gcs(), Gcs(sysid=254, compid=191)
    g.to_vehicle(srv, g.mav.mission_count_encode(1, 1, 2, 0), 0.0)
    other.to_vehicle(srv, other.mav.mission_count_encode(1, 1, 1, 0), 0.1)
    assert (other.last().type, other.last().target_system) == (mavlink.MAV_MISSION_DENIED, 254)
    g.to_vehicle(srv, g.mav.mission_ack_encode(1, 1, mavlink.MAV_MISSION_OPERATION_CANCELLED, 0), 0.2)
    assert not srv.upload_in_progress and srv.counters["uploads_cancelled_by_gcs"] == 1
    n = len(g.rx)
    srv.poll(5.0, g.send)
    assert len(g.rx) == n
    g.to_vehicle(srv, g.mav.mission_count_encode(1, 1, 5, 0), 1.0)
    assert g.last().type == mavlink.MAV_MISSION_NO_SPACE and srv.counters["MAV_MISSION_NO_SPACE"] == 1


def test_fence_and_rally(store):
    srv, g = server(store), Gcs()
    upload(srv, g, five_items(g))
    for mtype in (mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY):
        g.to_vehicle(srv, g.mav.mission_request_list_encode(1, 1, mtype))
        assert (g.last().get_type(), g.last().count, g.last().mission_type) == ("MISSION_COUNT", 0, mtype)
        g.to_vehicle(srv, g.mav.mission_request_int_encode(1, 1, 0, mtype))
        assert (g.last().type, g.last().mission_type) == (mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)
        g.to_vehicle(srv, g.mav.mission_count_encode(1, 1, 3, mtype))
        assert (g.last().type, g.last().mission_type) == (mavlink.MAV_MISSION_UNSUPPORTED, mtype)
        g.to_vehicle(srv, g.mav.mission_clear_all_encode(1, 1, mtype))
        assert (g.last().type, g.last().mission_type) == (mavlink.MAV_MISSION_ACCEPTED, mtype)
    assert len(srv.items) == 5 and not srv.upload_in_progress
    assert srv.counters["MAV_MISSION_UNSUPPORTED"] == 2


def test_clear_all_persists_empty_mission(store):
    srv, g = server(store), Gcs()
    upload(srv, g, five_items(g))
    g.to_vehicle(srv, g.mav.mission_clear_all_encode(1, 1, 0))
    assert g.last().type == mavlink.MAV_MISSION_ACCEPTED and srv.items == () and srv.plan() == []
    assert server(store).items == () and srv.mission_current_msg().mission_state == mavlink.MISSION_STATE_NO_MISSION
    g.to_vehicle(srv, g.mav.mission_request_list_encode(1, 1, 0))
    assert g.last().count == 0


def test_set_current_and_reached(store):
    srv, g = server(store), Gcs()
    upload(srv, g, five_items(g))
    g.to_vehicle(srv, g.mav.mission_set_current_encode(1, 1, 3))
    assert (g.last().get_type(), g.last().seq, srv.current_seq) == ("MISSION_CURRENT", 3, 3)
    assert [m.current for m in download(srv, g)] == [0, 0, 0, 1, 0]
    n = len(g.rx)
    for bad in (0, 9):  # home, past the end
        g.to_vehicle(srv, g.mav.mission_set_current_encode(1, 1, bad))
    assert len(g.rx) == n and srv.current_seq == 3 and srv.counters["set_current_rejected"] == 2
    assert sum("set current" in text for _, text in srv.status) == 2
    assert [s.seq for s in srv.plan(from_current=True)] == [3, 4]

    out = Gcs()
    assert srv.set_reached(3, out.send)
    assert [(m.get_type(), m.seq) for m in out.rx] == [("MISSION_ITEM_REACHED", 3), ("MISSION_CURRENT", 4)]
    assert srv.set_reached(4, out.send) and srv.finished and srv.plan(from_current=True) == []
    assert out.last().mission_state == mavlink.MISSION_STATE_COMPLETE and out.last().seq == 4
    assert not srv.set_reached(0, out.send) and srv.counters["reached_rejected"] == 1
    # MAV_CMD_DO_SET_MISSION_CURRENT (MAVProxy's `wp set`) reaches the same logic through set_current
    assert srv.set_current(2, out.send) and not srv.finished and out.last().seq == 2
    assert not srv.set_current(7, out.send) and srv.current_seq == 2 and srv.counters["set_current_rejected"] == 3


def test_home_rule(store):
    """Item 0 is home only as a NAV_WAYPOINT in an absolute global frame (MAVProxy's WPL line 0, QGC for
    ArduPilot, MAVSDK's ArduPilot placeholder at 0, 0, 0); QGC's and MAVSDK's first waypoint (relative altitude,
    current=1) is flown."""
    srv, g = server(store), Gcs()
    lat, lon = ned_to_geodetic(100.0, 0.0, LAT0, LON0)
    assert upload(srv, g, [wp(g, 0, lat, lon, 5.0, current=1), cmd(g, 1, 21)]).type == mavlink.MAV_MISSION_ACCEPTED
    assert [s.seq for s in srv.plan()] == [0, 1] and srv.current_seq == 0
    placeholder = g.mav.mission_item_int_encode(1, 1, 0, mavlink.MAV_FRAME_GLOBAL_INT, 16, 0, 1, 0, 0, 0, 0, 0, 0,
                                                584.0, 0)  # far away and above the surface: not checked
    assert upload(srv, g, [placeholder, wp(g, 1, lat, lon, 5.0, current=1)]).type == mavlink.MAV_MISSION_ACCEPTED
    assert [s.seq for s in srv.plan()] == [1] and srv.current_seq == 1
    home_bad_lat = g.mav.mission_item_int_encode(1, 1, 0, 0, 16, 1, 1, 0, 0, 0, 0, 950_000_000, 0, 0.0, 0)
    assert upload(srv, g, [home_bad_lat]).type == mavlink.MAV_MISSION_INVALID_PARAM5_X


def test_mavlink1_encoder_is_refused_at_construction(store):
    from pymavlink.dialects.v10 import common as v10
    with pytest.raises(ValueError, match="MAVLink 2"):
        server(store, mav=v10.MAVLink(None))


def test_reload_from_store(store):
    srv, g = server(store), Gcs()
    upload(srv, g, five_items(g))
    again = server(store)
    assert dump(again.items) == dump(srv.items) and again.plan() == srv.plan() and again.current_seq == 1
    assert again.counters["store_errors"] == 0 and again.generation == srv.generation == 1


def test_kill_during_write_loses_nothing(store, monkeypatch):
    srv, g = server(store), Gcs()
    upload(srv, g, five_items(g))
    good = srv.items
    # killed while writing the next mission: a partial temporary file beside an intact store
    (store.parent / f".{store.name}.99999.tmp").write_bytes(store.read_bytes()[:40])
    again = server(store)
    assert dump(again.items) == dump(good) and again.counters["stale_tmp_removed"] == 1
    assert not list(store.parent.glob("*.tmp"))
    # the store itself truncated (a damaged file system): the second copy has the same mission
    store.write_bytes(store.read_bytes()[: len(store.read_bytes()) // 2])
    again = server(store)
    assert dump(again.items) == dump(good)
    assert again.counters["store_errors"] == 1 and again.counters["store_recovered"] == 1
    # the store cannot be written: the upload is refused, the mission in memory and on disk unchanged
    before = store.parent.joinpath(store.name + ".bak").read_bytes()

    def fail(path, data):
        raise OSError("disk full")

    monkeypatch.setattr(missions_mod, "write_atomic", fail)
    ack = upload(again, g, [local_wp(g, 0, 1.0, 1.0, 1.0)], t=50.0)
    assert ack.type == mavlink.MAV_MISSION_ERROR and dump(again.items) == dump(good)
    assert again.counters["store_errors"] == 2
    assert store.parent.joinpath(store.name + ".bak").read_bytes() == before


def test_newer_generation_wins_when_killed_between_the_two_copies(store):
    srv, g = server(store), Gcs()
    upload(srv, g, five_items(g))
    old_copy = store.read_bytes()
    upload(srv, g, [local_wp(g, 0, 5.0, 5.0, 5.0)], t=10.0)
    store.with_name(store.name + ".bak").write_bytes(old_copy)  # the second write never happened
    again = server(store)
    assert dump(again.items) == dump(srv.items) and len(again.items) == 1 and again.generation == 2


@pytest.mark.parametrize("content", [b"", b"\x00\xff garbage", b'{"format": "auv-autopilot mission"',
                                     b'{"format": "auv-autopilot mission", "version": 1, "generation": 3, '
                                     b'"items": [], "crc32": 1}', b"[1, 2, 3]"])
def test_corrupt_store_is_counted_and_ignored(store, content):
    store.write_bytes(content)
    srv = server(store)
    assert srv.items == () and srv.counters["store_errors"] == 1
    assert any("mission store" in text for _, text in srv.status)
    g = Gcs()
    assert upload(srv, g, five_items(g)).type == mavlink.MAV_MISSION_ACCEPTED
    assert len(server(store).items) == 5


def test_store_with_an_item_now_invalid_is_ignored(store):
    srv, g = server(store), Gcs()
    upload(srv, g, [local_wp(g, 0, 10.0, 10.0, 80.0)])
    shallow = MissionServer(store, LAT0, LON0, 50.0, MAX_RANGE)  # max depth lowered since
    assert shallow.items == () and shallow.counters["store_errors"] == 2  # the store and its copy
    assert "INVALID_PARAM7" in shallow.status[0][1]


def test_malformed_messages_never_raise(store):
    srv, g = server(store, system_id=1, component_id=1), Gcs()
    g.to_vehicle(srv, g.mav.mission_count_encode(1, 1, 2, 0))
    bad = g.mav.mission_item_int_encode(1, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0.0, 0)
    bad._header = wire(g.mav.heartbeat_encode(6, 0, 0, 0, 0), g.mav)._header
    bad.frame = "six"  # not as on the wire: a mistyped field is an invalid item
    srv.handle(bad, 0.1, g.send)
    assert g.last().type == mavlink.MAV_MISSION_INVALID and srv.counters["MAV_MISSION_INVALID"] == 1
    g.to_vehicle(srv, g.mav.mission_count_encode(1, 1, 2, 0), 0.2)
    del bad.seq  # a broken object reaching handle(): caught at the boundary, the upload ends with an error
    srv.handle(bad, 0.3, g.send)
    assert srv.counters["bad_messages"] == 1 and g.last().type == mavlink.MAV_MISSION_ERROR
    assert not srv.upload_in_progress

    def broken_send(msg):
        raise OSError("link down")

    srv.handle(wire(g.mav.mission_request_list_encode(1, 1, 0), g.mav), 0.2, broken_send)
    assert srv.counters["bad_messages"] == 2
    g.to_vehicle(srv, g.mav.heartbeat_encode(6, 0, 0, 0, 0))
    assert srv.counters["ignored_messages"] == 1
    n = len(g.rx)
    g.to_vehicle(srv, g.mav.mission_request_list_encode(7, 1, 0))  # another vehicle's
    assert srv.counters["not_for_us"] == 1 and len(g.rx) == n
    g.to_vehicle(srv, g.mav.mission_request_int_encode(1, 1, 40, 0))
    assert g.last().type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    g.to_vehicle(srv, local_wp(g, 5, 1.0, 1.0, 1.0))  # no upload in progress
    assert srv.counters["unexpected_items"] == 1 and len(g.rx) == n + 1


def test_item_model_store_form_is_strict():
    it = MissionItem(0, 6, 16, 1, 1, 0.0, 2.0, 0.0, NAN, 366000000, -1219000000, -5.0)
    back = MissionItem.from_dict(it.to_dict())
    assert back.x == it.x and math.isnan(back.param4)
    for broken in ({**it.to_dict(), "x": 1.5}, {**it.to_dict(), "z": "5"}, {k: v for k, v in it.to_dict().items()
                                                                          if k != "seq"}):
        with pytest.raises(ValueError):
            MissionItem.from_dict(broken)


def test_earth_radii_and_geodetic_round_trip_within_5_km():
    r_n, r_e = earth_radii(0.0)
    assert r_e == 6378137.0 and r_n == pytest.approx(6335439.327, abs=1e-3)
    assert math.radians(1.0) * r_n == pytest.approx(110574.27, abs=0.01)  # one degree of latitude at the equator
    rng = np.random.default_rng(6)
    worst = 0.0
    for lat0, lon0 in ((0.0, 0.0), (LAT0, LON0), (-62.5, 179.99), (80.0, -179.995)):
        for n, e in rng.uniform(-5000.0, 5000.0, (200, 2)):
            lat, lon = ned_to_geodetic(n, e, lat0, lon0)
            assert -180.0 <= lon <= 180.0
            n2, e2 = geodetic_to_ned(lat, lon, lat0, lon0)
            worst = max(worst, math.hypot(n2 - n, e2 - e))
            lat3, lon3 = ned_to_geodetic(n2, e2, lat0, lon0)
            assert abs(lat3 - lat) < 1e-11 and abs(((lon3 - lon) + 180) % 360 - 180) < 1e-11
    assert worst < 1e-3
