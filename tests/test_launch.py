"""auv-launch end to end: the run folder of a launched mission (report consistent with the simulator's result,
the candump log decodes with the DBC at the control rate, the tlog, the PNGs), the exit status, Ctrl-C stopping
both children by pid, and a small seeded sweep."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

pytestmark = [pytest.mark.slow, pytest.mark.e2e]  # the launcher's whole runs

ROOT = Path(__file__).resolve().parents[1]
PNGS = ("plan.png", "heading.png", "depth.png", "fins.png", "sliding.png", "lbl.png", "nav_error.png")


def launch(args: list[str], timeout: float = 300, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "harness.launch_cli", "--progress", "lines", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def docked_run(tmp_path_factory):
    # launched from another folder with a relative --out, as a user does (the children run in the repository's
    # root: the run folder must still be the user's)
    out = tmp_path_factory.mktemp("launch")
    proc = launch(["--out", out.name], cwd=out.parent)
    return proc, out


def test_default_mission_docks_and_exits_0(docked_run):
    proc, out = docked_run
    res = json.loads((out / "sitl_result.json").read_text())
    assert res["docked"] and proc.returncode == 0, proc.stdout + proc.stderr
    assert "DOCKED" in proc.stdout.splitlines()[-1]


def test_report_agrees_with_the_simulator(docked_run):
    _, out = docked_run
    res = json.loads((out / "sitl_result.json").read_text())
    rep = json.loads((out / "report.json").read_text())
    assert (rep["docked"], rep["reason"], rep["time_s"], rep["seed"]) == (res["docked"], res["reason"], res["time_s"],
                                                                          res["seed"])
    assert rep["entrance"] == res["entrance"]
    assert sum(rep["phases_s"].values()) == pytest.approx(res["time_s"], abs=1e-6)
    assert rep["phases_s"]["HOMING"] > 60.0 and rep["phases_s"]["DOCKING"] > 20.0
    # flown at least the straight line from the start to the dock (316 m), at most twice that
    assert 316.0 < rep["distance_flown_m"] < 632.0
    assert rep["counters"]["late_commands"] == 0 and rep["counters"]["fin_node_rejected_total"] == 0
    nav = rep["navigation"]
    assert nav["error_m"]["p95"] < 3.0 and nav["lbl_ranges"] > 100 and nav["lbl_accepted"] > 0.8 * nav["lbl_ranges"]
    assert rep["missing"] == [] and rep["launch"]["exit_codes"]["sitl"] == 0


def test_candump_log_decodes_with_the_dbc_at_the_control_rate(docked_run):
    _, out = docked_run
    res = json.loads((out / "sitl_result.json").read_text())
    db = cantools.database.load_file(str(ROOT / "configs" / "fins.dbc"))
    names: dict[str, list] = {"FIN_CMD": [], "FIN_STATUS": [], "FIN_HEARTBEAT": []}
    for msg in can.LogReader(str(out / "can.log")):
        m = db.get_message_by_frame_id(msg.arbitration_id)
        names[m.name].append(db.decode_message(msg.arbitration_id, msg.data))
    steps = res["steps"]
    # one FIN_CMD per 50 Hz tick (plus the neutral one at exit) and one FIN_STATUS per step; 1 Hz heartbeat
    assert steps <= len(names["FIN_CMD"]) <= steps + 2
    assert steps - 1 <= len(names["FIN_STATUS"]) <= steps + 1
    assert abs(len(names["FIN_HEARTBEAT"]) - res["time_s"]) <= 2.0
    assert len(names["FIN_CMD"]) / res["time_s"] == pytest.approx(50.0, rel=0.01)
    counters = np.array([d["counter"] for d in names["FIN_CMD"]])
    assert np.all(np.diff(counters) % 16 == 1)  # nothing lost between the first and the last frame
    rpm = np.array([d["prop_rpm"] for d in names["FIN_CMD"]])
    assert np.median(rpm) == pytest.approx(1194.0, abs=1.0) and rpm[-1] == 0.0  # cruise, then the stop at exit


def read_tlog(path: Path) -> list:
    """A .tlog: per packet an 8-byte big-endian microsecond time, then the raw MAVLink packet."""
    from drivers.mavlink_dialect import load_dialect

    mod = load_dialect()
    mav = mod.MAVLink(None)
    data, i, out = path.read_bytes(), 0, []
    while i + 10 <= len(data):
        i += 8
        magic, n = data[i], data[i + 1]
        size = n + 12 + (13 if data[i + 2] & 1 else 0) if magic == 0xFD else n + 8
        out.append(mav.decode(bytearray(data[i:i + size])))
        i += size
    return out


def test_tlog_holds_the_launchers_arm_and_auto(docked_run):
    _, out = docked_run
    if not (out / "gcs.tlog").is_file():
        pytest.skip("this autopilot has no --tlog")
    acks, heartbeats = {}, 0
    for m in read_tlog(out / "gcs.tlog"):
        if m.get_type() == "COMMAND_ACK":
            acks[m.command] = m.result
        elif m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
            heartbeats += 1
    assert acks.get(400) == 0 and acks.get(176) == 0 and heartbeats >= 3


def test_pngs_exist_and_are_not_blank(docked_run):
    import matplotlib.image as mpimg

    _, out = docked_run
    for name in PNGS:
        p = out / name
        assert p.is_file() and p.stat().st_size > 15_000, name
        img = mpimg.imread(p)
        assert img.shape[0] > 300 and img.shape[1] > 600 and float(np.std(img[..., :3])) > 0.03, name


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        kids += [int(k) for k in (task / "children").read_text().split()]
    return kids


def test_sigint_stops_both_children_by_pid(tmp_path):
    """Also: --gcs-out gives a second ground-station link, which sees the vehicle armed in a mission mode."""
    from drivers.mavlink_link import bound_port, drain, open_link

    gcs = open_link("udpin:127.0.0.1:0", source_system=254, source_component=190)
    url = f"udpout:127.0.0.1:{bound_port(gcs)}"
    proc = subprocess.Popen([sys.executable, "-m", "harness.launch_cli", "--out", str(tmp_path), "--progress", "none",
                             "--no-plots", "--gcs-out", url], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    beats = []
    try:
        deadline = time.monotonic() + 60
        kids: list[int] = []
        while time.monotonic() < deadline:  # wait until the simulator is stepping
            log = tmp_path / "sitl.log"
            kids = _children(proc.pid)
            beats += [m for m in drain(gcs) if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1]
            times = re.findall(r"^t\s+([\d.]+) s", log.read_text(), re.M) if log.is_file() else []
            if len(kids) >= 2 and times and float(times[-1]) >= 20.0:
                break
            time.sleep(0.1)
        assert len(kids) == 2, kids
        os.kill(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        gcs.close()
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    assert beats and any(b.base_mode & 128 and b.custom_mode in (3, 6, 23) for b in beats)  # armed, AUTO/HOMING/DOCKING
    for k in kids:
        assert not Path(f"/proc/{k}").exists(), k
    launch_info = json.loads((tmp_path / "launch.json").read_text())
    assert set(launch_info["exit_codes"]) == {"sitl", "autopilot"}
    rep = json.loads((tmp_path / "report.json").read_text())
    res = json.loads((tmp_path / "sitl_result.json").read_text())  # the simulator wrote its result on SIGTERM
    assert rep["docked"] is False and rep["reason"] == "interrupted" and 20.0 <= res["time_s"] < 200.0


def test_two_run_sweep(tmp_path):
    from configs.scenario import load_scenario
    from harness.variations import vary_scenario

    proc = launch(["--sweep", "2", "--seed", "1", "--jobs", "1", "--time-limit", "30", "--out", str(tmp_path),
                   "--no-plots"])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    sw = json.loads((tmp_path / "sweep.json").read_text())
    assert (sw["runs"], sw["docked"], sw["success_rate"], sw["sweep_seed"]) == (2, 0, 0.0, 1)
    base = load_scenario()
    for i, r in enumerate(sw["results"]):
        res = json.loads((Path(r["run_dir"]) / "sitl_result.json").read_text())
        assert r["index"] == i and r["seed"] == res["seed"] == vary_scenario(base, 1, i).run.seed
        assert r["docked"] is False and r["exit_status"] == 1 and r["reason"] == res["reason"]
        assert res["time_s"] == pytest.approx(30.0, abs=0.05)
    assert sw["results"][0]["seed"] != sw["results"][1]["seed"]
    assert "docked 0 of 2 (0 %)" in proc.stdout


def test_sigint_ends_a_sweep_on_the_engine_and_every_process_it_started(tmp_path):
    """auv-launch --sweep runs its launches as tasks of the campaign engine (a Dask LocalCluster): Ctrl-C ends
    the run in flight (its simulator and autopilot stopped by pid), starts no other, writes sweep.json and
    exits 130; no process of the sweep's session is left."""
    proc = subprocess.Popen([sys.executable, "-m", "harness.launch_cli", "--sweep", "3", "--jobs", "1", "--out",
                             str(tmp_path), "--no-plots"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # the first run's simulator is stepping
            log = tmp_path / "run_000" / "sitl.log"
            times = re.findall(r"^t\s+([\d.]+) s", log.read_text(), re.M) if log.is_file() else []
            if times and float(times[-1]) >= 20.0:
                break
            time.sleep(0.2)
        else:
            pytest.fail("the sweep's first run did not start")
        os.kill(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    sw = json.loads((tmp_path / "sweep.json").read_text())
    assert sw["requested_runs"] == 3 and sw["runs"] == 1 and sw["results"][0]["reason"] == "interrupted"
    assert not (tmp_path / "run_001").exists()
    deadline = time.monotonic() + 10.0  # the cluster's processes exit after the launcher (a worker's last breath)
    while True:
        left = [p for p in os.listdir("/proc") if p.isdigit() and _pgid(int(p)) == proc.pid]
        if not left or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert left == [], left


def _pgid(pid: int) -> int | None:
    try:
        return os.getpgid(pid)
    except ProcessLookupError:
        return None
