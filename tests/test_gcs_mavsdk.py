"""The vehicle as a MAVSDK program meets it (MAVSDK 4, the native binding, from PyPI), against the daemon flying in
SITL in real time: parameters, mission_raw upload and download of a mission and of a geofence, telemetry
streams, manual_control driving the rudder in MANUAL, and MAVLink FTP listing and fetching the log folder.
Processes are ended by pid."""
from __future__ import annotations

import json
import math
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

mavsdk = pytest.importorskip("mavsdk")

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.ftp import Ftp
from mavsdk.plugins.manual_control import ManualControl
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import Telemetry

from autopilot.gcs.mission_items import ned_to_geodetic
from benchmarks.common import stop
from drivers.can_loopback import free_port as free_can_port
from drivers.mavlink_link import free_udp_port
from harness.pair import ROOT, autopilot_command, sitl_command

pytestmark = pytest.mark.slow
LAT0, LON0 = 36.8, -121.9


def _item(seq: int, command: int, frame: int, x: int = 0, y: int = 0, z: float = 0.0, p1: float = 0.0,
          mission_type: int = 0) -> MissionItem:
    return MissionItem(seq=seq, frame=frame, command=command, current=int(seq == 0), autocontinue=1, param1=p1,
                       param2=0.0, param3=0.0, param4=0.0, x=x, y=y, z=z, mission_type=mission_type)


def _deg_e7(n: float, e: float) -> tuple[int, int]:
    lat, lon = ned_to_geodetic(n, e, LAT0, LON0)
    return round(lat * 1e7), round(lon * 1e7)


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    out = tmp_path_factory.mktemp("mavsdk")
    (out / "logs").mkdir()
    (out / "logs" / "flight-20261201-120000.tlog").write_bytes(bytes(range(256)) * 40)  # 10 kB
    sim_port, can_port, gport = free_udp_port(), free_can_port(), free_udp_port()
    sitl = subprocess.Popen(sitl_command(sim_port, can_port, out, "--realtime", "--time-limit", "120", "--quiet"),
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    ap = subprocess.Popen(autopilot_command(sim_port, can_port, out, "--realtime", "--arm", "--mode", "MANUAL",
                                            "--params", str(out / "params.json"), "--mission-store",
                                            str(out / "mission.json"), "--quiet", gcs=[f"udpout:127.0.0.1:{gport}"],
                                            prefix=(sys.executable, "-m")),
                          cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    res: dict = {"out": out}
    try:
        drone.add_any_connection(f"udpin://127.0.0.1:{gport}")
        system = drone.first_autopilot(30.0)
        assert system is not None, "MAVSDK found no autopilot"
        res["connected"] = system.is_connected()
        param, raw, telem, ftp = Param(system), MissionRaw(system), Telemetry(system), Ftp(system)
        res["cruise_rpm"] = param.get_param_float("MIS_CRUISE_RPM")
        param.set_param_float("LOS_LOOKAHEAD", 25.0)
        res["lookahead"] = param.get_param_float("LOS_LOOKAHEAD")
        x1, y1 = _deg_e7(300.0, -200.0)
        mission = [_item(0, 16, 6, x1, y1, -6.0), _item(1, 20, 2), _item(2, 21, 2)]
        raw.upload_mission(mission)
        res["mission"] = [(m.seq, m.frame, m.command, m.x, m.y, m.z) for m in raw.download_mission()]
        fence = [_item(0, 5004, 5, *_deg_e7(60.0, 50.0), p1=30.0, mission_type=1),
                 _item(1, 5003, 5, *_deg_e7(100.0, 100.0), p1=2000.0, mission_type=1)]
        raw.upload_geofence(fence)
        res["fence"] = [(m.command, m.param1, m.x, m.y) for m in raw.download_geofence()]
        end = time.time() + 20.0  # the position streams once navigation has its first fix (~5 s in)
        pos = telem.position()
        while not math.isfinite(pos.latitude_deg) and time.time() < end:
            time.sleep(0.2)
            pos = telem.position()
        res["position"] = (pos.latitude_deg, pos.longitude_deg, pos.relative_altitude_m)
        res["heading"] = telem.heading().heading_deg
        end = time.time() + 5.0  # the binding's armed state follows the heartbeats it has seen
        while not telem.armed() and time.time() < end:
            time.sleep(0.2)
        res["armed"] = telem.armed()
        manual = ManualControl(system)
        t0 = time.time()
        while time.time() - t0 < 8.0:  # yaw right at 80 %, ahead at 70 %: MAVSDK's axes are -1..1, z 0..1
            manual.set_manual_control_input(0.7, 0.0, 0.5, 0.8)
            time.sleep(0.05)
        res["manual_s"] = (t0, time.time())
        listing = ftp.list_directory("/")
        res["ftp_list"] = sorted(e.name for e in listing.entries)
        done = threading.Event()
        progress: list = []

        def on_progress(result, data, _ud):  # NEXT (2) while it runs, then SUCCESS (1) or an error
            progress.append((int(result), data.bytes_transferred, data.total_bytes))
            if int(result) != 2:
                done.set()

        ftp.download_async("/param_metadata.json", str(out), True, on_progress)
        done.wait(20.0)
        res["ftp_progress"] = progress[-1] if progress else None
        time.sleep(0.2)  # the binding writes the file before its last callback returns
    finally:
        drone.destroy()
        stop(ap)
        stop(sitl)
    res["summary"] = json.loads((out / "autopilot.json").read_text())
    return res


def test_mavsdk_finds_the_autopilot_and_reads_and_writes_parameters(flight):
    assert flight["connected"]
    assert flight["cruise_rpm"] == pytest.approx(1194.0)
    assert flight["lookahead"] == pytest.approx(25.0)
    assert json.loads((flight["out"] / "params.json").read_text())["parameters"]["LOS_LOOKAHEAD"] == 25.0


def test_mission_raw_round_trips_a_mission_and_a_geofence(flight):
    x1, y1 = _deg_e7(300.0, -200.0)
    assert flight["mission"] == [(0, 6, 16, x1, y1, -6.0), (1, 2, 20, 0, 0, 0.0), (2, 2, 21, 0, 0, 0.0)]
    assert [f[:2] for f in flight["fence"]] == [(5004, 30.0), (5003, 2000.0)]
    events = [e for _t, e in flight["summary"]["events"]]
    assert "fence: 1 exclusion zones, 1 inclusion zones" in events


def test_telemetry_streams_give_the_vehicle_where_it_is(flight):
    lat, lon, rel_alt = flight["position"]
    n = (lat - LAT0) * math.pi / 180.0 * 6.36e6
    e = (lon - LON0) * math.pi / 180.0 * 6.36e6 * math.cos(math.radians(LAT0))
    assert math.hypot(n, e) < 100.0 and -12.0 < rel_alt < -4.0  # near the start, 8 m deep
    assert 0.0 <= flight["heading"] < 360.0 and flight["armed"] is True


def test_manual_control_from_mavsdk_drives_the_rudder(flight):
    g = flight["summary"]["gcs"]
    assert g["pilot_inputs"] > 80 and g["handler_errors"] == 0
    z = np.load(flight["out"] / "truth.npz")
    cols = list(z["truth_columns"])
    rudder = z["truth"][:, cols.index("x12")]
    assert rudder.min() < -0.7 * math.radians(20.0)  # r = 0.8: a starboard turn (Ndr < 0)


def test_ftp_lists_and_downloads_the_log_folder(flight):
    names = " ".join(str(f) for f in flight["ftp_list"])
    assert "flight-20261201-120000.tlog" in names and "param_metadata.json" in names
    assert flight["ftp_progress"][0] == 1  # SUCCESS
    got = flight["out"] / "param_metadata.json"
    assert got.is_file() and got.read_bytes() == (flight["out"] / "logs" / "param_metadata.json").read_bytes()
