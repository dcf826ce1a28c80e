"""Ground-station services against the real daemon flying in SITL (real time), with MAVProxy (from PyPI) as the
ground station, commands piped into its stdin, and a raw pymavlink observer on a second ground-station link.
Processes are ended by pid."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from drivers.can_loopback import free_port as free_can_port  # noqa: E402
from drivers.mavlink_link import free_udp_port  # noqa: E402
from harness.pair import sitl_command

pytestmark = pytest.mark.slow  # MAVProxy against the daemon flying in SITL

ROOT = Path(__file__).resolve().parents[1]
MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")

MISSION = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t36.800000\t-121.900000\t0.000000\t1
1\t0\t3\t16\t0\t5\t0\t0\t36.800500\t-121.899500\t-8.000000\t1
2\t0\t3\t16\t0\t5\t0\t0\t36.801000\t-121.899000\t-10.000000\t1
3\t0\t2\t20\t0\t0\t0\t0\t0.000000\t0.000000\t0.000000\t1
4\t0\t2\t21\t0\t0\t0\t0\t0.000000\t0.000000\t0.000000\t1
"""


def _an_earlier_flight(path: Path) -> None:
    """A flight log in the log folder, as the daemon leaves one at exit (autopilot.flight_tlog)."""
    from pymavlink.dialects.v20 import common

    from autopilot.flight_log import SAMPLE_COLUMNS, FlightLog
    from autopilot.flight_tlog import write_tlog

    log = FlightLog()
    log.modes = ["AUTO"]
    for k in range(200):  # 20 s of samples: a few thousand packets, several LOG_DATA bursts
        row = [0.0] * len(SAMPLE_COLUMNS)
        row[0], row[2], row[3], row[9] = 0.1 * k, 0.15 * k, 0.1 * k, 8.0
        log.samples.append(tuple(row))
    write_tlog(log, path, common.MAVLink(None, srcSystem=1, srcComponent=1), start_unix_s=1.8e9,
               origin=(36.8, -121.9), fin_max_rad=0.35, rpm_max=1500.0)


def _kill(procs) -> None:
    for p in procs:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGTERM)
    deadline = time.time() + 5
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.time()))
        except subprocess.TimeoutExpired:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()


def autopilot_cmd(out: Path, sim_port: int, can_port: int, gcs_urls: list[str], extra: list[str] | None = None):
    from harness.pair import autopilot_command

    return autopilot_command(sim_port, can_port, out, "--realtime", "--tlog", str(out / "gcs.tlog"), "--params",
                             str(out / "params.json"), "--mission-store", str(out / "mission.json"), "--quiet",
                             gcs=gcs_urls, prefix=(sys.executable, "-m")) + (extra or [])


class Observer(threading.Thread):
    """A raw pymavlink ground station that records (wall time, message) and heartbeats as a GCS."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=254, source_component=190)
        self.log: list[tuple[float, object]] = []
        self.stop = False

    def run(self) -> None:
        next_hb = 0.0
        while not self.stop:
            now = time.time()
            m = self.conn.recv_match(blocking=True, timeout=0.1)
            if m is not None:
                self.log.append((time.time(), m))
            if now >= next_hb and self.log:
                self.conn.mav.heartbeat_send(6, 8, 0, 0, 0)
                next_hb = now + 1.0

    def of(self, kind: str, since: float = 0.0, until: float = float("inf")) -> list:
        return [m for t, m in self.log if m.get_type() == kind and since <= t <= until]


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    out = tmp_path_factory.mktemp("gcs")
    (out / "m1.txt").write_text(MISSION)
    _an_earlier_flight(out / "logs" / "flight-20261201-120000.tlog")
    sim_port, can_port, mp_port, obs_port = free_udp_port(), free_can_port(), free_udp_port(), free_udp_port()
    obs = Observer(obs_port)
    obs.start()
    sitl = subprocess.Popen(sitl_command(sim_port, can_port, out, "--realtime", "--time-limit", "900", "--quiet"),
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    ap = subprocess.Popen(autopilot_cmd(out, sim_port, can_port, [f"udpout:127.0.0.1:{mp_port}",
                                                                  f"udpout:127.0.0.1:{obs_port}"]),
                          cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    mp = subprocess.Popen([MAVPROXY, f"--master=udpin:127.0.0.1:{mp_port}", "--no-state", "--nowait"], cwd=out,
                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    marks: dict[str, float] = {}

    def say(line: str, wait: float) -> None:
        marks[line] = time.time()
        mp.stdin.write(line + "\n")
        mp.stdin.flush()
        time.sleep(wait)

    try:
        time.sleep(6)
        say("param fetch", 5)
        say("mode ALT_HOLD", 2.5)  # 1 Hz heartbeats: the 2 s window after the switch holds at least one
        say("arm throttle", 1.5)
        say("mode AUTO", 3)
        say("param set MIS_CRUISE_DEPTH 12", 4)
        say("param set MIS_CRUISE_DEPTH 900", 2)
        say("wp load m1.txt", 3)
        say("wp list", 3)
        say("wp save m1_out.txt", 1)
        say("fence list", 3)
        say("fence save fence_out.txt", 3)
        saved = (out / "fence_out.txt").read_text().splitlines() if (out / "fence_out.txt").is_file() else []
        if len(saved) == 8:  # the header and the chart's 7 items: upload it without its polygon (the last 4)
            (out / "fence_in.txt").write_text("\n".join(saved[:4]) + "\n")
        say("fence load fence_in.txt", 3)
        say("log list", 2)
        say("log download 1 got.tlog", 5)
        say("ftp list", 2)
        say("ftp get param_metadata.json meta.json", 4)
        say("ftp get component_general.json general.json", 3)
        say("param set_xml_filepath logs/param_metadata.xml", 1)
        say("param help MIS_CRUISE_RPM", 2)
        say("disarm", 2)
        # modes by name once disarmed: a disarmed vehicle plans nothing, so the deadline figures above stay those
        # of one homing plan (a plan costs the real-time loop: see test_daemon_kept_its_deadlines...)
        say("mode 6", 2)  # HOMING by number: no ArduSub name
        say("module load harness.mavproxy_auv", 4)  # the vehicle's own names, from AVAILABLE_MODES
        say("auvmodes", 1)
        say("mode HOLD", 2.5)
        say("mode HOMING", 2.5)
        time.sleep(0.5)
    finally:
        _kill([mp])
        _kill([ap, sitl])
        obs.stop = True
        obs.join(timeout=2)
    text = mp.stdout.read()
    return {"out": out, "text": text, "marks": marks, "obs": obs, "ports": (sim_port, can_port),
            "ap_rc": ap.returncode, "ap_err": ap.stderr.read().decode()}


def test_mavproxy_detects_a_submarine_and_fetches_every_parameter(session):
    from configs.parameters import build_specs
    from configs.schema import CONFIG_DIR, read_toml

    n = len(build_specs({s: read_toml(CONFIG_DIR / f"{s}.toml") for s in ("autopilot", "control", "los", "docking",
                                                                           "homing")}))
    assert "Detected vehicle 1:1" in session["text"]
    assert f"Received {n} parameters" in session["text"], session["text"][-2000:]
    hb = session["obs"].of("HEARTBEAT")
    assert hb and {m.type for m in hb} == {12} and {m.get_srcComponent() for m in hb} == {1}
    # 1 Hz on the wall clock
    times = [t for t, m in session["obs"].log if m.get_type() == "HEARTBEAT"]
    rate = (len(times) - 1) / (times[-1] - times[0])
    assert 0.8 <= rate <= 1.2, rate


def test_modes_by_name_and_arming(session):
    obs, marks = session["obs"], session["marks"]
    hold = obs.of("HEARTBEAT", marks["mode ALT_HOLD"] + 0.5, marks["arm throttle"])
    assert hold and all(m.custom_mode == 2 for m in hold)  # HOLD = ArduSub's ALT_HOLD
    armed = obs.of("HEARTBEAT", marks["arm throttle"] + 0.8, marks["disarm"])
    assert armed and all(m.base_mode & 128 for m in armed)
    auto = obs.of("HEARTBEAT", marks["mode AUTO"] + 0.8, marks["mode 6"])
    assert auto and all(m.custom_mode in (3, 6) for m in auto)  # AUTO, then its HOMING phase
    after = obs.of("HEARTBEAT", marks["disarm"] + 1.2)
    assert after and not any(m.base_mode & 128 for m in after)
    texts = [m.text for m in obs.of("STATUSTEXT")]
    assert "mode HOLD" in texts and "armed" in texts and "disarmed" in texts


def test_modes_by_the_vehicles_names_with_the_auv_module(session):
    obs, marks, text = session["obs"], session["marks"], session["text"]
    # without the module, MAVProxy knows only ArduSub's names: HOMING is a number to it
    assert "Mode Mode(6)" in text
    # with it, every mode has its name: listed, set and announced by name
    assert "auv: modes HOLD, AUTO, GUIDED, HOMING, SURFACE, MANUAL, DOCKING" in text, text[-3000:]
    hold = obs.of("HEARTBEAT", marks["mode HOLD"] + 1.0, marks["mode HOMING"])
    assert hold and all(m.custom_mode == 2 for m in hold)
    homing = obs.of("HEARTBEAT", marks["mode HOMING"] + 1.0)
    assert homing and all(m.custom_mode == 6 for m in homing)
    assert "Mode HOMING" in text
    # the standard-modes messages the module read, and CURRENT_MODE with each change
    cur = [m for t, m in obs.log if m.get_type() in ("CURRENT_MODE", "UNKNOWN_436") and t > marks["mode HOMING"] + 1]
    assert cur


def test_the_chart_is_the_fence_downloaded_and_uploaded_with_mavproxy(session):
    out, text = session["out"], session["text"]
    saved = (out / "fence_out.txt").read_text().splitlines()
    assert len(saved) == 8, saved  # a header and the chart: three exclusion circles, one 4-vertex polygon
    rows = [line.split("\t") for line in saved[1:]]
    assert [int(r[3]) for r in rows] == [5004] * 3 + [5002] * 4
    assert [float(r[4]) for r in rows[:3]] == [30.0, 20.0, 15.0]
    assert "Loaded 3 geo-fence items from fence_in.txt" in text or "Loaded 3 fence items" in text, text[-3000:]
    events = [e for _t, e in json.loads((out / "autopilot.json").read_text())["events"]]
    assert "fence: 3 exclusion zones, 0 inclusion zones" in events  # the upload replaced the chart
    stored = json.loads((out / "fence.json").read_text())
    assert stored["format"] == "auv-autopilot fence" and len(stored["items"]) == 3


def test_logs_ftp_and_parameter_metadata_with_mavproxy(session):
    out, text = session["out"], session["text"]
    flight = out / "logs" / "flight-20261201-120000.tlog"
    # log list / download: the earlier flight, byte for byte, and it is a tlog the tools read
    assert "Log 1" in text and f"Size {flight.stat().st_size}" in text.replace("size ", "Size "), text[-4000:]
    assert (out / "got.tlog").read_bytes() == flight.read_bytes()
    dump = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types", "LOCAL_POSITION_NED",
                           str(out / "got.tlog")], capture_output=True, text=True, timeout=60)
    assert dump.returncode == 0 and dump.stdout.count("LOCAL_POSITION_NED") == 200
    # ftp list shows the folder; ftp get fetches the metadata file whole
    assert "param_metadata.json" in text and "param_metadata.xml" in text
    assert (out / "meta.json").read_bytes() == (out / "logs" / "param_metadata.json").read_bytes()
    # and the general metadata file COMPONENT_METADATA points at (tests/test_gcs_raw.py asks for the message)
    assert (out / "general.json").read_bytes() == (out / "logs" / "component_general.json").read_bytes()
    meta = {p["name"]: p for p in json.loads((out / "meta.json").read_text())["parameters"]}
    assert meta["MIS_CRUISE_RPM"]["units"] == "rpm" and (meta["MIS_CRUISE_RPM"]["min"],
                                                         meta["MIS_CRUISE_RPM"]["max"]) == (100.0, 1500.0)
    assert meta["MIS_CRUISE_RPM"]["default"] == 1194.0
    assert [v["description"] for v in meta["CTL_LAW"]["values"]][-1] == "sdre_hosmc"
    # MAVProxy's param help from the generated apm.pdef.xml
    assert "MIS_CRUISE_RPM: 1.5 m/s straight-run speed" in text, text[-3000:]
    assert "Range : 100 1500" in text and "Units : rpm" in text


def test_param_set_changes_behaviour_and_out_of_range_is_refused(session):
    obs, marks = session["obs"], session["marks"]
    t_set = marks["param set MIS_CRUISE_DEPTH 12"]
    before = obs.of("NAV_CONTROLLER_OUTPUT", marks["mode AUTO"] + 1.0, t_set)
    after = obs.of("NAV_CONTROLLER_OUTPUT", t_set + 1.5, marks["param set MIS_CRUISE_DEPTH 900"])
    # alt_error = depth - depth set-point: the set-point moved from 8 m to 12 m
    assert before and max(abs(m.alt_error) for m in before) < 1.5
    assert after and all(m.alt_error < -2.5 for m in after), [m.alt_error for m in after]
    store = json.loads((session["out"] / "params.json").read_text())["parameters"]
    assert store["MIS_CRUISE_DEPTH"] == 12.0
    assert any("param refused: MIS_CRUISE_DEPTH" in m.text for m in obs.of("STATUSTEXT"))
    echoes = [m.param_value for m in obs.of("PARAM_VALUE") if m.param_id == "MIS_CRUISE_DEPTH"]
    assert echoes and echoes[-1] == 12.0  # the refusal echoes the unchanged value


def test_mission_upload_and_download_round_trip(session):
    def rows(p: Path):
        lines = p.read_text().splitlines()
        assert lines[0] == "QGC WPL 110"
        return [[float(v) for i, v in enumerate(line.split("\t")) if i != 1] for line in lines[1:]]  # not 'current'

    assert "Got MISSION_ACK: TYPE_MISSION: ACCEPTED" in session["text"]
    assert rows(session["out"] / "m1.txt") == rows(session["out"] / "m1_out.txt")
    stored = json.loads((session["out"] / "mission.json").read_text())
    assert len(stored["items"]) == 5


def test_daemon_kept_its_deadlines_and_the_tlog_reads(session):
    assert session["ap_rc"] == 0, session["ap_err"]
    summary = json.loads((session["out"] / "autopilot.json").read_text())
    # deadlines: ticks start on time (p99 within 5 ms of the 20 ms period) while MAVProxy fetches, sets, uploads
    # and downloads, and while homing is planned (30-60 ms, in the real-time daemon's planner process, not in a
    # tick and not in a thread: in a thread it cost 1-8 overruns per plan, up to 155 ms late). At most one
    # overrun, for a hiccup of the shared host; overrun_at and slow_ticks say when and where
    assert summary["ticks"] > 1000 and summary["jitter_p99_ms"] < 5.0, summary["jitter_p99_ms"]
    plans = sum(1 for _, e in summary["events"] if e.startswith("homing: ") and "waypoints" in e)
    marks = sorted(session["marks"].items(), key=lambda kv: kv[1])
    when = [(round(t, 2), [k for k, tk in marks if tk <= t][-1:]) for t, _ms in summary["overrun_at"]]
    assert plans >= 1 and summary["overruns"] <= 1, (summary["overruns"], plans, summary["late_max_ms"],
                                                     summary["overrun_at"], when)
    assert summary["gcs"]["handler_errors"] == 0
    dump = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types", "HEARTBEAT,PARAM_SET",
                           str(session["out"] / "gcs.tlog")], capture_output=True, text=True, timeout=60)
    assert dump.returncode == 0
    lines = dump.stdout.splitlines()
    assert any("HEARTBEAT" in ln and "type : 12" in ln for ln in lines)  # sent by the vehicle
    assert any("HEARTBEAT" in ln and "type : 6" in ln for ln in lines)  # received from the ground stations
    assert any("PARAM_SET" in ln and "MIS_CRUISE_DEPTH" in ln for ln in lines)


def test_parameter_survives_a_restart(session, tmp_path):
    out = session["out"]
    gcs_port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=254, source_component=190)
    ap = subprocess.Popen(autopilot_cmd(out, free_udp_port(), free_can_port(), [f"udpout:127.0.0.1:{gcs_port}"]) +
                          ["--out", str(tmp_path)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        assert conn.wait_heartbeat(timeout=20) is not None
        conn.mav.param_request_read_send(1, 1, b"MIS_CRUISE_DEPTH", -1)
        pv = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
    finally:
        _kill([ap])
        conn.close()
    assert pv is not None and pv.param_id == "MIS_CRUISE_DEPTH" and pv.param_value == 12.0
