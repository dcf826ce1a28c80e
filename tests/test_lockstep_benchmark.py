"""benchmarks.lockstep: the two real processes in lockstep over loopback, a short run, its figures (no timing
assertions: the speed itself is the benchmark's business)."""
from __future__ import annotations

import json

import pytest

from benchmarks import lockstep

pytestmark = pytest.mark.slow  # the two processes in lockstep


def test_short_lockstep_run_reports_its_figures(tmp_path):
    argv = ["--time-limit", "4", "--json", str(tmp_path / "ls.json"), "--out", str(tmp_path / "run")]
    assert lockstep.main(argv) == 0
    r = json.loads((tmp_path / "ls.json").read_text())
    assert r["steps"] == 200 and abs(r["sim_s"] - 4.0) < 1e-9 and r["autopilot"]["ticks"] == 200
    assert r["e2e_rtf"] == r["sim_s"] / r["wall_s"] and r["wall_s"] <= r["launch_wall_s"]
    assert r["sitl"]["late_commands"] == 0 and r["sitl"]["mavlink_bad_packets"] == 0
    assert r["autopilot"]["bad_fin_frames"] == 0 and r["autopilot"]["failsafes"] == {}
    assert r["outcome"]["reason"] == "time_limit" and not r["outcome"]["docked"]
    assert {"nav_us", "guidance_us", "control_us", "io_us", "tick_us"} <= set(r["autopilot"]["timing"])
    assert (tmp_path / "run" / "truth.npz").exists() and (tmp_path / "run" / "sitl_result.json").exists()
    # which kernels ran, each checked against its C file: the benchmark's, the simulator's and the autopilot's
    k = r["kernels"]
    assert set(k) == {"autopilot.control._care", "sitl.vehicle._sixdof"} and set(k.values()) <= {"c", "absent"}
    assert r["sitl"]["kernels"]["loaded"] == {"sitl.vehicle._sixdof": k["sitl.vehicle._sixdof"]}
    assert r["sitl"]["kernels"]["sixdof"] == ("c" if k["sitl.vehicle._sixdof"] == "c" else "python")
    assert r["autopilot"]["kernels"]["loaded"] == {"autopilot.control._care": k["autopilot.control._care"]}
    assert r["autopilot"]["kernels"]["steering"] == ("c" if k["autopilot.control._care"] == "c" else "python")
