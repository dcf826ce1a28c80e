"""Fuzzing that reaches the handlers (benchmarks.fuzz): the generators are seeded and well formed, what they
address to the vehicle is invalid by construction, and a short fuzzed flight of the two real processes
(MAVLink storm on one ground-station link, random and spoofed CAN frames on the bus) changes nothing, crashes
nothing, and the vehicle answers every valid request on a clean link. Timing (overruns) is the benchmark's:
`python -m benchmarks.fuzz --json PATH`."""
from __future__ import annotations

import math

import pytest

from benchmarks.fuzz import (
    SPOOF_RPM,
    VEHICLE,
    CanFuzzer,
    MavFuzzer,
    dialect,
    run,
)
from drivers.fin_codec import FIN_CMD_ID, CounterTracker, FrameError


def _decode_all(frames: list[bytes]) -> list:
    p = dialect().MAVLink(None)
    p.robust_parsing = True
    out = []
    for b in frames:
        out.extend(p.parse_buffer(b) or [])
    return out
@pytest.mark.slow
def test_every_message_of_the_dialect_is_generated_with_a_valid_crc_and_the_same_seed_repeats():
    f = MavFuzzer(3, ["LOS_LOOKAHEAD", "CTL_LAW"])
    frames = f.frames(4000)
    msgs = _decode_all(frames)
    assert len(msgs) == len(frames) and not [m for m in msgs if m.get_type() == "BAD_DATA"]
    assert {m.get_msgId() for m in msgs} == set(dialect().mavlink_map)  # all 216, ours among them
    assert frames == MavFuzzer(3, ["LOS_LOOKAHEAD", "CTL_LAW"]).frames(4000)
    floats = [m.param_value for m in msgs if m.get_type() == "PARAM_SET"]
    assert any(math.isnan(v) for v in floats) and any(math.isinf(v) for v in floats)
    assert f.counts["to_vehicle"] > 300 and f.counts["to_other"] > 300 and f.counts["broadcast"] > 300
    # one edge case per 50 (a case may be a group of messages, e.g. duplicated items): 80 cases here
    assert 80 < f.counts["edge"] == len(frames) - 4000 + 80 and f.counts["random"] == 4000 - 80


@pytest.mark.slow
def test_what_is_addressed_to_the_vehicle_cannot_be_a_valid_state_change():
    from autopilot.gcs.modes import MODES_BY_NUMBER

    msgs = _decode_all(MavFuzzer(5, []).frames(20000, edge_every=10**9))
    mine = [m for m in msgs if getattr(m, "target_system", None) in (0, VEHICLE)]
    seen = set()
    for m in mine:
        t = m.get_type()
        seen.add(t)
        if t == "SET_MODE":
            assert m.custom_mode not in MODES_BY_NUMBER
        elif t in ("COMMAND_LONG", "COMMAND_INT"):
            assert m.command != 20 and not any(math.isfinite(x) for x in (m.param1, m.param2, m.param3, m.param4))
        elif t == "PARAM_SET":
            assert not math.isfinite(m.param_value)
        elif t == "MISSION_COUNT":
            assert m.count == 65535
        elif t == "MISSION_CLEAR_ALL":
            assert m.mission_type not in (0, 1, 2, 255)
    assert {"SET_MODE", "COMMAND_LONG", "COMMAND_INT", "PARAM_SET", "MISSION_COUNT"} <= seen


def test_every_can_frame_is_refused_by_the_fin_codec_or_stale():
    f = CanFuzzer(2)
    f.last_counter = 9
    tracker = CounterTracker()
    tracker.check(9)  # the autopilot's last command
    kinds: dict[str, int] = {}
    for _ in range(3000):
        msg = f.frame()
        try:
            cmd = f.codec.decode(msg)
        except FrameError as exc:
            kinds[exc.kind] = kinds.get(exc.kind, 0) + 1
            continue
        assert msg.arbitration_id == FIN_CMD_ID and cmd.prop_rpm == SPOOF_RPM and cmd.counter == 9
        with pytest.raises(FrameError, match="stale"):
            tracker.check(cmd.counter)
        kinds["stale"] = kinds.get("stale", 0) + 1
    assert set(kinds) == {"id", "length", "checksum", "stale"} and sum(kinds.values()) == 3000
    assert kinds["stale"] == f.counts["spoof_stale"]


@pytest.mark.slow
def test_a_fuzzed_flight_changes_nothing_crashes_nothing_and_answers(tmp_path):
    r = run(tmp_path / "fuzz", messages=6000, can_frames=800, speedup=2.0, seed=11, time_limit_s=50.0,
            probe_s=2.0)
    assert r["returncodes"] == {"sitl": 0, "autopilot": 0}, r["stderr"]
    assert r["mavlink_messages"] == 6000 and r["can_frames"] == 800
    assert r["crashes"] == 0 and r["handler_errors"] == 0 and r["tick_errors"] == 0, r
    assert r["invalid_state_changes"] == 0, r["state"]
    assert r["state"]["params_read"][0] == r["state"]["params_read"][1] > 100
    assert r["probes"]["sent"] >= 8 and r["probes"]["answered"] == r["probes"]["sent"]
    assert r["generated"]["edge"] > 50 and r["rejected"]["param"] > 20 and r["rejected"]["command_denied"] > 10
    assert r["ignored"]["wrong_target"] > 100 and r["ignored"]["unhandled_type"] > 3000
    fn = r["fin_node"]["rejected"]
    # frames sent while the simulator was still starting or already ending reach no node: 90 % at least
    assert fn["stale"] >= 0.9 * r["can_generated"]["spoof_stale"] > 45
    assert fn["checksum"] >= 0.9 * r["can_generated"]["spoof_bad_checksum"] > 45
    assert r["spoof_executed"] == 0
