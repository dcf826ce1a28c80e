"""The parameter store: typed parameters over the config files, writes validated by the files' own loaders,
atomic persistence that survives a kill, a broken store that is reported and ignored."""
from __future__ import annotations

import json
import math
import types

import numpy as np
import pytest

from autopilot.__main__ import LOADERS, param_store
from autopilot.gcs.mission_items import Docking, Homing, PlanStep, Waypoint
from autopilot.gcs.params import MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32
from autopilot.homing_docking import Phase
from autopilot.uploaded_mission import Sequencer
from configs.autopilot import DEFAULT_AUTOPILOT
from guidance.los import LosParams


def store(path, law=None):
    return param_store(types.SimpleNamespace(config=DEFAULT_AUTOPILOT, law=law, params=path, no_state=False))


def test_every_parameter_is_typed_named_and_reads_its_file(tmp_path):
    ps = store(tmp_path / "p.json")
    assert len(ps.specs) >= 80 and all(len(s.name) <= 16 for s in ps.specs)
    assert ps.value("LOS_LOOKAHEAD") == 20.0 and ps.value("HDG_SDRE_Q2") == 20.0
    assert ps.value("CTL_LAW") == 4.0 and ps.mav_type(ps.by_name["CTL_LAW"]) == MAV_PARAM_TYPE_REAL32
    assert ps.mav_type(ps.by_name["FS_MAX_DEPTH"]) == MAV_PARAM_TYPE_REAL32
    assert set(LOADERS) == {s.source for s in ps.specs}


def test_writes_are_validated_by_the_loaders(tmp_path):
    ps = store(tmp_path / "p.json")
    assert ps.set("LOS_LOOKAHEAD", 30.0, MAV_PARAM_TYPE_REAL32).ok
    assert ps.objects["los"]["lookahead_m"] == 30.0
    r = ps.set("LOS_LOOKAHEAD", 5000.0)
    assert not r.ok and "out of range" in r.message and ps.value("LOS_LOOKAHEAD") == 30.0
    assert not ps.set("LOS_LOOKAHEAD", 25.0, MAV_PARAM_TYPE_INT32).ok  # wrong type
    assert not ps.set("CTL_LAW", 2.5).ok and not ps.set("CTL_LAW", 9.0).ok
    assert not ps.set("CTL_LAW", 3.0, MAV_PARAM_TYPE_INT32).ok  # every parameter is REAL32
    assert ps.set("CTL_LAW", 3.0, MAV_PARAM_TYPE_REAL32).ok and ps.objects["control"].law == "hosmc"
    assert not ps.set("LOS_LOOKAHEAD", math.nan).ok and not ps.set("NOPE", 1.0).ok
    # a cross-field rule of the loader: the docking speed may not exceed the cruise speed
    r = ps.set("MIS_DOCK_RPM", 1400.0)
    assert not r.ok and "docking speed" in r.message
    assert not ps.set("HDG_POLE1", -0.35).ok  # duplicate pole: the control loader's rule


def test_accepted_writes_persist_and_reload(tmp_path):
    path = tmp_path / "p.json"
    ps = store(path)
    ps.set("MIS_CRUISE_DEPTH", 12.0)
    ps.set("FS_NAV_ACTION", 1.0, MAV_PARAM_TYPE_REAL32)
    again = store(path)
    assert again.value("MIS_CRUISE_DEPTH") == 12.0 and again.objects["autopilot"].mission.cruise_depth_m == 12.0
    assert again.objects["autopilot"].failsafe.action_nav == "hold"


def test_a_kill_during_the_write_loses_nothing(tmp_path):
    path = tmp_path / "p.json"
    ps = store(path)
    ps.set("MIS_CRUISE_DEPTH", 12.0)
    good = path.read_bytes()
    # a write killed before its rename leaves a partial temporary file beside the store; the store is intact
    (tmp_path / ".p.json.999.tmp").write_bytes(good[: len(good) // 2])
    assert store(path).value("MIS_CRUISE_DEPTH") == 12.0


def test_a_broken_store_is_reported_and_ignored(tmp_path):
    path = tmp_path / "p.json"
    path.write_text("{ not json")
    ps = store(path)
    assert ps.value("MIS_CRUISE_DEPTH") == 8.0 and "unreadable" in ps.load_messages[0]
    path.write_text(json.dumps({"parameters": {"MIS_CRUISE_DEPTH": 9000.0, "LOS_KI": 0.2, "GONE": 1.0}}))
    ps = store(path)
    assert ps.value("MIS_CRUISE_DEPTH") == 8.0 and ps.value("LOS_KI") == 0.2 and len(ps.load_messages) == 2


def _fly(seq: Sequencer, pos: np.ndarray, steps: int, phase=Phase.WAIT_DOCK):
    """A point vehicle at 2 m/s on the commanded heading."""
    depths = []
    for k in range(steps):
        cmd = seq.step(k * 0.5, pos, phase)
        if cmd is None:
            return pos, depths, k
        depths.append(cmd.depth_d_m)
        pos = pos + 1.0 * np.array([math.cos(cmd.psi_d_rad), math.sin(cmd.psi_d_rad)])
    return pos, depths, steps


def test_sequencer_flies_waypoints_in_order_then_hands_over_to_homing():
    los = LosParams(lookahead_m=20.0, acceptance_radius_m=5.0, switching="circle", integral_gain=0.0,
                    integral_limit_m=10.0)
    seq = Sequencer(los, 5.0, 40.0)
    seq.load([PlanStep(1, Waypoint(100.0, 0.0, 8.0, 0.0)), PlanStep(2, Waypoint(100.0, 100.0, 12.0, 3.0)),
              PlanStep(3, Homing()), PlanStep(4, Docking())])
    pos, depths, _k = _fly(seq, np.zeros(2), 1000)
    assert seq.reached == [1, 2] and depths[0] == 8.0 and depths[-1] == 12.0
    assert np.hypot(*(pos - [100.0, 100.0])) <= 3.0 + 1.0
    assert seq.step(0.0, pos, Phase.HOMING) is None and seq.reached == [1, 2]
    seq.step(0.0, pos, Phase.DOCKING)
    seq.step(0.0, pos, Phase.ARRIVED)
    assert seq.reached == [1, 2, 3, 4] and seq.finished


@pytest.mark.parametrize("bad", [{"parameters": []}, {"nothing": 1}])
def test_store_without_a_parameter_table_is_ignored(tmp_path, bad):
    path = tmp_path / "p.json"
    path.write_text(json.dumps(bad))
    assert store(path).load_messages
