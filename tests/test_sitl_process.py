"""auv-sitl as a real process, driven by a scripted peer written here: a pymavlink endpoint on the sim link
and a python-can bus on the loopback CAN profile (real sockets, loopback only, free ports)."""
from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from configs.can import load_can_profile
from drivers.can_bus import open_bus
from drivers.can_loopback import free_port as free_can_port
from drivers.fin_codec import FIN_HEARTBEAT_ID, FIN_STATUS_ID, FinCodec, FinCommand, next_counter
from drivers.mavlink_link import drain, free_udp_port, open_link

pytestmark = pytest.mark.slow  # the simulator process over real sockets

ROOT = Path(__file__).resolve().parents[1]


class Peer(threading.Thread):
    """Stands in for the autopilot: hello + heartbeat on the sim link; one FIN_CMD per HIL_SENSOR, except
    after `stop_after` ticks (then silent) or with `corrupt_every` / `repeat_every` frames spoiled."""

    def __init__(self, sim_port: int, can_port: int, *, stop_after: int | None = None, corrupt_every: int = 0,
                 repeat_every: int = 0, rpm: float = 1200.0) -> None:
        super().__init__(daemon=True)
        self.sim_port, self.can_port = sim_port, can_port
        self.stop_after, self.corrupt_every, self.repeat_every, self.rpm = stop_after, corrupt_every, repeat_every, rpm
        self.types: Counter = Counter()
        self.times: dict[str, list[float]] = {}
        self.status_frames = 0
        self.heartbeats = 0
        self.ticks = 0
        self.done = threading.Event()

    def run(self) -> None:
        link = open_link(f"udpout:127.0.0.1:{self.sim_port}", source_system=1, source_component=1)
        bus = open_bus(load_can_profile("default", port=self.can_port))
        codec = FinCodec()
        counter, last, next_hb = 0, time.monotonic(), 0.0
        try:
            while not self.done.is_set() and time.monotonic() - last < 4.0:
                if time.monotonic() >= next_hb:
                    link.mav.heartbeat_send(12, 0, 0, 0, 0)
                    next_hb = time.monotonic() + 0.5
                while (f := bus.recv(timeout=0)) is not None:
                    self.status_frames += f.arbitration_id == FIN_STATUS_ID
                    self.heartbeats += f.arbitration_id == FIN_HEARTBEAT_ID
                if not select.select([link.port], [], [], 0.1)[0]:
                    continue
                for m in drain(link, post=False):
                    t = m.get_type()
                    self.types[t] += 1
                    if t != "HIL_SENSOR":
                        continue
                    last = time.monotonic()
                    self.ticks += 1
                    if self.stop_after is not None and self.ticks > self.stop_after:
                        continue
                    if not (self.repeat_every and self.ticks % self.repeat_every == 0):
                        counter = next_counter(counter)  # a repeated counter is a stale frame
                    frame = codec.encode_command(FinCommand(0.0, 0.0, 0.0, 0.0, self.rpm, counter))
                    if self.corrupt_every and self.ticks % self.corrupt_every == 0:
                        data = bytearray(frame.data)
                        data[2] ^= 0x10
                        frame.data = data
                        bus.send(frame)
                        frame = codec.encode_command(FinCommand(0.0, 0.0, 0.0, 0.0, self.rpm, counter))
                    bus.send(frame)
        finally:
            bus.shutdown()
            link.close()


def run_sitl(tmp_path: Path, *, seed: int = 3, time_limit: float = 30.0, peer_kw: dict | None = None,
             extra: list[str] | None = None) -> tuple[dict, Peer, Path]:
    sim_port, can_port = free_udp_port(), free_can_port()
    out = tmp_path / f"run_{seed}_{sim_port}"
    cmd = [sys.executable, "-m", "sitl", "--sim-url", f"udpin:127.0.0.1:{sim_port}", "--can-profile", "default",
           "--can-port", str(can_port), "--seed", str(seed), "--time-limit", str(time_limit), "--out", str(out),
           "--quiet", "--connect-timeout", "20"] + (extra or [])
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    peer = Peer(sim_port, can_port, **(peer_kw or {}))
    try:
        time.sleep(0.3)
        peer.start()
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, 9)
            proc.wait()
        peer.done.set()
        peer.join(5)
    assert proc.returncode == 0, stderr
    return json.loads((out / "sitl_result.json").read_text()), peer, out


@pytest.fixture(scope="module")
def nominal(tmp_path_factory):
    return run_sitl(tmp_path_factory.mktemp("sitl"), seed=3, time_limit=30.0)


def test_lockstep_run_and_sensor_rates(nominal):
    res, peer, out = nominal
    assert res["reason"] == "time_limit" and not res["docked"]
    steps = res["steps"]
    assert steps == pytest.approx(30.0 / 0.02, abs=2)
    assert res["late_commands"] == 0 and res["fin_node"]["accepted"] == steps
    sim_s = res["sim_time_s"]
    # rates: AHRS and HIL_SENSOR every step, depth 10 Hz, DVL 5 Hz (bottom and water track each), status 1 Hz
    assert peer.types["HIL_SENSOR"] == steps
    assert peer.types["ATTITUDE"] == pytest.approx(50 * sim_s, abs=2)
    assert peer.types["SCALED_PRESSURE"] == pytest.approx(10 * sim_s, abs=2)
    assert peer.types["AUV_DVL"] == pytest.approx(2 * 5 * sim_s, abs=4)
    assert peer.types["AUV_SIM_STATUS"] == pytest.approx(sim_s, abs=2)
    # LBL: 3 beacons every 2 s ping, 10 % dropouts: 45 interrogations, ~40 replies
    assert 30 <= peer.types["AUV_LBL_RANGE"] <= 45
    assert peer.types["AUV_DOCK_BEACONS"] == pytest.approx(sim_s / 10.0, abs=1)
    assert peer.status_frames >= steps - 5 and peer.heartbeats == pytest.approx(sim_s, abs=2)
    with np.load(out / "truth.npz") as z:
        truth = z["truth"]
        assert truth.shape[0] == steps and list(z["truth_columns"]).index("cmd_prop_rpm") > 0
        assert np.all(np.isfinite(truth[:, :23]))


def test_same_seed_same_truth_other_seed_differs(nominal, tmp_path):
    res, _, _ = nominal
    again, _, _ = run_sitl(tmp_path, seed=3, time_limit=30.0)
    other, _, _ = run_sitl(tmp_path, seed=4, time_limit=30.0)
    assert again["truth_sha256"] == res["truth_sha256"]
    assert other["truth_sha256"] != res["truth_sha256"]


def test_fin_node_goes_neutral_when_commands_stop(tmp_path):
    res, peer, out = run_sitl(tmp_path, seed=5, time_limit=10.0, peer_kw={"stop_after": 200},
                              extra=["--command-timeout", "0.02"])
    assert res["fin_node"]["timeouts"] == 1
    assert res["late_commands"] >= res["steps"] - 202
    with np.load(out / "truth.npz") as z:
        truth, cols = z["truth"], list(z["truth_columns"])
    t, rpm = truth[:, cols.index("t_s")], truth[:, cols.index("cmd_prop_rpm")]
    # commands until 4 s (200 ticks), then 0.2 s of simulated time on the last one, then neutral and stopped
    assert np.all(rpm[t < 3.99] == pytest.approx(1200.0))
    assert np.all(rpm[t > 4.0 + 0.2 + 0.021] == 0.0)


def test_a_silent_autopilot_ends_the_lockstep_run(tmp_path):
    """An autopilot that stops answering (it crashed, say) does not keep the simulator stepping at one step per
    command timeout for ever: after --silence-stop wall seconds without a command the run ends, and says so."""
    res, _, out = run_sitl(tmp_path, seed=7, time_limit=600.0, peer_kw={"stop_after": 100},
                           extra=["--command-timeout", "0.05", "--silence-stop", "1.0"])
    assert res["reason"].startswith("autopilot silent (no command for ") and not res["docked"]
    # 100 commanded steps, then about 1 s / 0.05 s = 20 late ones (the last cut short by the stop)
    assert 100 + 15 <= res["steps"] <= 100 + 25 and 15 <= res["late_commands"] <= 25
    with np.load(out / "truth.npz") as z:
        assert z["truth"].shape[0] == res["steps"]  # every step taken is in the truth log


def test_bad_and_stale_frames_are_rejected_and_counted(tmp_path):
    res, peer, _ = run_sitl(tmp_path, seed=6, time_limit=10.0, peer_kw={"corrupt_every": 10, "repeat_every": 25},
                            extra=["--command-timeout", "0.05"])
    rej = res["fin_node"]["rejected"]
    assert rej["checksum"] == pytest.approx(res["steps"] / 10, abs=2)
    assert rej["stale"] == pytest.approx(res["steps"] / 25, abs=2)
    assert res["reason"] == "time_limit"
