"""MAVLink 2 signing the vehicle can rely on: drivers.mavlink_signing on pymavlink's parser (signature before
time stamp, refusals by reason, the required / optional policy), then the daemon with --require-signing
against MAVProxy's signing and a raw signing client that replays, forges and lags."""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from drivers.mavlink_link import free_udp_port
from drivers.mavlink_signing import NEW_STREAM_WINDOW, SignaturePolicy
from tests.test_gcs_raw import read_param, start, stop

KEY = hashlib.sha256(b"auv-test-passphrase").digest()  # what MAVProxy's `signing key auv-test-passphrase` uses
READ_ONLY = {0, 20, 21}
EPOCH = 1420070400  # MAVLink signing time stamps count 10 us since 2015-01-01


def now_stamp(offset_s: float = 0.0) -> int:
    return int((time.time() - EPOCH + offset_s) * 100_000)


def sender(key: bytes | None, *, stamp: int | None = None, link_id: int = 0, comp: int = 190):
    m = mavlink2.MAVLink(None, srcSystem=255, srcComponent=comp)
    m.robust_parsing = True
    if key is not None:
        m.signing.secret_key, m.signing.sign_outgoing = key, True
        m.signing.link_id, m.signing.timestamp = link_id, now_stamp() if stamp is None else stamp
    return m


def param_set(m, value: float) -> bytes:
    return bytes(m.param_set_encode(1, 1, b"LOS_LOOKAHEAD", value, 9).pack(m))


def vehicle(policy_required: bool = True):
    v = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    v.robust_parsing = True
    v.signing.secret_key, v.signing.sign_outgoing, v.signing.timestamp = KEY, True, now_stamp()
    state = {"required": policy_required}
    pol = SignaturePolicy(KEY, lambda i: i in READ_ONLY, lambda: state["required"])
    pol.attach(v)
    return v, pol, state


def accepted(v, frame: bytes) -> list:
    return [m for m in (v.parse_buffer(frame) or []) if m.get_type() != "BAD_DATA"]


# ------------------------------------------------------------------------------------------------ unit


def test_signed_accepted_replay_refused_and_the_stream_moves_on():
    v, pol, _ = vehicle()
    g = sender(KEY)
    a, b = param_set(g, 33.0), param_set(g, 34.0)
    assert [m.param_value for m in accepted(v, a)] == [33.0]
    assert [m.param_value for m in accepted(v, b)] == [34.0]
    assert accepted(v, a) == [] and accepted(v, b) == []  # the same bytes again: replays
    assert pol.refused == {"unsigned": 0, "bad_signature": 0, "replay": 2, "stale": 0}
    assert [m.param_value for m in accepted(v, param_set(g, 35.0))] == [35.0]
    assert v.signing.timestamp >= g.signing.timestamp - 1  # the vehicle's clock follows the station's


def test_a_new_stream_more_than_a_minute_behind_is_stale_and_a_wrong_key_is_bad():
    v, pol, _ = vehicle()
    assert accepted(v, param_set(sender(KEY, stamp=now_stamp(-90.0), comp=191), 1.0)) == []
    assert accepted(v, param_set(sender(KEY, stamp=now_stamp(-30.0), comp=192), 2.0)) != []  # within the minute
    assert NEW_STREAM_WINDOW == 6_000_000
    assert accepted(v, param_set(sender(bytes(32), comp=193), 3.0)) == []
    assert pol.refused == {"unsigned": 0, "bad_signature": 1, "replay": 0, "stale": 1}


def test_a_forged_future_stamp_does_not_lock_the_real_station_out():
    """pymavlink's own check stores the stream's time stamp before it checks the signature: one forged packet
    with a time stamp a day ahead then refuses the real station's stream for a day. Ours checks first."""
    g = sender(KEY)
    forged = bytearray(param_set(sender(KEY, stamp=now_stamp(86400.0)), 99.0))
    forged[-1] ^= 0xFF  # the signature no longer matches
    stock = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    stock.robust_parsing = True
    stock.signing.secret_key, stock.signing.timestamp = KEY, now_stamp()
    stock.signing.allow_unsigned_callback = lambda _m, i: i in READ_ONLY
    assert accepted(stock, bytes(forged)) == []
    assert accepted(stock, param_set(g, 10.0)) == []  # pymavlink: the real station is locked out

    v, pol, _ = vehicle()
    g = sender(KEY)
    assert accepted(v, bytes(forged)) == []
    assert [m.param_value for m in accepted(v, param_set(g, 11.0))] == [11.0]
    assert pol.refused["bad_signature"] == 1


def test_unsigned_read_only_passes_state_changes_follow_the_policy():
    v, pol, state = vehicle()
    u = sender(None)
    hb = bytes(u.heartbeat_encode(6, 8, 0, 0, 0).pack(u))
    assert accepted(v, hb) != []
    assert accepted(v, param_set(u, 5.0)) == []
    assert pol.refused["unsigned"] == 1 and pol.unsigned_accepted == 0
    state["required"] = False  # GCS_SIGNING = optional: unsigned state changes pass and are counted ...
    assert [m.param_value for m in accepted(v, param_set(u, 6.0))] == [6.0]
    assert pol.unsigned_accepted == 1
    bad = bytearray(param_set(sender(KEY), 7.0))
    bad[-2] ^= 0x01
    assert accepted(v, bytes(bad)) == []  # ... but a bad signature is refused all the same
    assert pol.refused == {"unsigned": 1, "bad_signature": 1, "replay": 0, "stale": 0}


def test_a_key_of_the_wrong_size_is_refused():
    with pytest.raises(ValueError, match="32 bytes"):
        SignaturePolicy(bytes(16), lambda _i: False)


# ------------------------------------------------------------------------------------------------ daemon


def _key_file(tmp_path: Path) -> Path:
    p = tmp_path / "key"
    p.write_text(KEY.hex())
    p.chmod(0o600)
    return p


@pytest.mark.slow
def test_require_signing_without_a_key_refuses_to_start(tmp_path):
    r = subprocess.run([sys.executable, "-m", "autopilot", "--require-signing", "--no-state", "--gcs",
                        f"udpout:127.0.0.1:{free_udp_port()}", "--sim-url", "udpout:127.0.0.1:9", "--idle-timeout",
                        "1"], capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode != 0 and "--require-signing: no signing key" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
def test_mavproxy_signing_against_require_signing(tmp_path):
    """MAVProxy without the key cannot change a parameter; with `signing key <passphrase>` it can. GCS_SIGNING
    = optional (sent signed) does not open the vehicle while --require-signing holds."""
    from tests.test_gcs_mavproxy import MAVPROXY

    port = free_udp_port()
    p = start(tmp_path, port, ["--signing-key-file", str(_key_file(tmp_path)), "--require-signing"])
    mp = subprocess.Popen([MAVPROXY, f"--master=udpin:127.0.0.1:{port}", "--no-state", "--nowait"], cwd=tmp_path,
                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          env={**os.environ, "HOME": str(tmp_path)})

    def say(line: str, wait: float) -> None:
        mp.stdin.write(line + "\n")
        mp.stdin.flush()
        time.sleep(wait)

    try:
        time.sleep(6)
        say("param fetch", 10)  # unsigned reads are allowed (its FTP attempt is not: state-changing)
        say("param set LOS_LOOKAHEAD 31", 3)  # unsigned: refused
        say("signing key auv-test-passphrase", 1)
        say("param set GCS_SIGNING 1", 3)  # signed: accepted, but --require-signing holds
        say("signing disable", 1)
        say("param set LOS_LOOKAHEAD 32", 3)  # unsigned again: still refused
        say("signing key auv-test-passphrase", 1)
        say("param set LOS_LOOKAHEAD 33", 3)  # signed: accepted
    finally:
        mp.stdin.close()
        mp.terminate()
        try:
            mp.wait(timeout=10)
        except subprocess.TimeoutExpired:
            mp.kill()
            mp.wait()
        stop(p)
    text = mp.stdout.read()
    assert p.returncode == 0, p.stderr.read().decode()
    assert json.loads((tmp_path / "params.json").read_text())["parameters"] == {"GCS_SIGNING": 1.0,  # optional
                                                                                "LOS_LOOKAHEAD": 33.0}, text
    g = json.loads((tmp_path / "autopilot.json").read_text())["gcs"]
    from configs.parameters import build_specs
    from configs.schema import CONFIG_DIR, read_toml

    n = len(build_specs({s: read_toml(CONFIG_DIR / f"{s}.toml") for s in ("autopilot", "control", "los", "docking",
                                                                           "homing")}))
    assert f"Received {n} parameters" in text and text.count("Failed to set LOS_LOOKAHEAD") == 2, text
    assert g["signing_refused"]["unsigned"] >= 2 and g["unsigned_accepted"] == 0, g
    assert g["signing_refused"]["bad_signature"] == 0 and g["handler_errors"] == 0, g


def fresh_param(c, name: bytes) -> float | None:
    """The parameter's value now: the echoes of earlier writes already received are dropped first."""
    while c.recv_match(blocking=False) is not None:
        pass
    return read_param(c, name)


@pytest.mark.slow
def test_replayed_forged_and_stale_writes_are_refused_by_the_daemon(tmp_path):
    port = free_udp_port()
    p = start(tmp_path, port, ["--signing-key-file", str(_key_file(tmp_path))])
    try:
        c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        assert c.wait_heartbeat(timeout=20) is not None
        c.setup_signing(KEY, sign_outgoing=True)
        g = sender(KEY, link_id=7)
        first, second = param_set(g, 40.0), param_set(g, 41.0)
        c.write(first)
        c.write(second)
        time.sleep(0.5)
        c.write(first)  # replayed: must not bring 40 back
        forged = bytearray(param_set(sender(KEY, stamp=now_stamp(86400.0), link_id=7), 99.0))
        forged[-1] ^= 0xFF
        c.write(bytes(forged))
        c.write(param_set(sender(KEY, stamp=now_stamp(-120.0), link_id=8), 77.0))  # a capture two minutes old
        time.sleep(0.5)
        assert fresh_param(c, b"LOS_LOOKAHEAD") == 41.0
        c.write(param_set(g, 42.0))  # the real stream goes on after the forgery
        time.sleep(0.5)
        assert fresh_param(c, b"LOS_LOOKAHEAD") == 42.0
        c.close()
    finally:
        stop(p)
    assert p.returncode == 0, p.stderr.read().decode()
    gc = json.loads((tmp_path / "autopilot.json").read_text())["gcs"]
    assert gc["signing_refused"] == {"unsigned": 0, "bad_signature": 1, "replay": 1, "stale": 1}, gc
    assert json.loads((tmp_path / "params.json").read_text())["parameters"] == {"LOS_LOOKAHEAD": 42.0}
