"""Campaigns on Dask (harness: auv-campaign): the campaign file, the result table, a real LocalCluster, a real
`dask scheduler` / `dask worker` pair on 127.0.0.1, resume after SIGKILL, and the report."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from benchmarks.common import stop
from configs.schema import ConfigError
from drivers.mavlink_link import free_tcp_port
from harness.campaign import campaign_jobs, load_campaign
from harness.table import JOURNAL, ResultTable, read_rows

BIN = Path(sys.executable).parent
VOLATILE = ("wall_s", "worker")  # the only columns two runs of one campaign may differ in


def _campaign(tmp_path: Path, runs: int, limit_s: float = 25.0, name: str = "t") -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(f'[campaign]\nname = "{name}"\nseed = 31\ntime_limit_s = {limit_s}\n'
                 f"[families.nominal]\nruns = {(runs + 1) // 2}\n[families.fixed_dock]\nruns = {runs // 2}\n")
    return p


def _stable(rows: dict) -> dict:
    return {k: {c: v for c, v in r.items() if c not in VOLATILE} for k, r in rows.items()}


def _stop(proc: subprocess.Popen) -> None:
    """End a process group we started, by its pid."""
    stop(proc, 10.0, group=True)


# ---------------------------------------------------------------------------------------------- files


def test_campaign_file_lists_its_runs(tmp_path):
    spec = load_campaign(Path(__file__).parents[1] / "configs" / "campaigns" / "quick.toml")
    jobs = campaign_jobs(spec)
    assert spec.runs == len(jobs) == 20 and len({j.key for j in jobs}) == 20
    assert {j.family for j in jobs} == {"nominal", "plant", "fixed_dock", "acoustics", "all"}
    assert all(j.sweep_seed == 31 and Path(j.scenario).is_file() and Path(j.sweep).is_file() for j in jobs)
    own = tmp_path / "own.toml"
    own.write_text('[campaign]\nseed = 5\nlaw = "hosmc"\n[families.mine]\nscenario = "' +
                   str(Path(__file__).parents[1] / "configs" / "scenarios" / "dock.toml") + '"\nsweep = "' +
                   str(Path(__file__).parents[1] / "configs" / "scenarios" / "sweep.toml") +
                   '"\nruns = 3\nstart = 7\nseed = 40\n')
    js = campaign_jobs(load_campaign(own))
    assert [(j.family, j.sweep_seed, j.variation, j.law) for j in js] == [("mine", 40, i, "hosmc") for i in (7, 8, 9)]


@pytest.mark.parametrize("body, key", [
    ("[campaign]\n[families.nominal]\nruns = 2\n", "campaign.seed"),
    ("[campaign]\nseed = 1\nsede = 2\n[families.nominal]\nruns = 2\n", "campaign.sede"),
    ("[campaign]\nseed = 1\n[families.nominal]\nruns = 0\n", "families.nominal.runs"),
    ("[campaign]\nseed = 1\n[families.nominal]\nruns = 2.5\n", "families.nominal.runs"),
    ("[campaign]\nseed = 1\n[families.nomnal]\nruns = 2\n", "families.nomnal"),
    ("[campaign]\nseed = 1\nlaw = \"pid\"\n[families.nominal]\nruns = 2\n", "campaign.law"),
    ("[campaign]\nseed = 1\ntime_limit_s = -5\n[families.nominal]\nruns = 2\n", "campaign.time_limit_s"),
    ("[campaign]\nseed = 1\n[families.x]\nscenario = \"no.toml\"\nsweep = \"no.toml\"\nruns = 2\n",
     "families.x.scenario"),
    ("[campaign]\nseed = 1\n[families]\n", "families"),
    ("[campaign\nseed = 1\n", ""),
])
def test_bad_campaign_files_name_the_key(tmp_path, body, key):
    p = tmp_path / "bad.toml"
    p.write_text(body)
    with pytest.raises(ConfigError) as e:
        load_campaign(p)
    assert str(p) in str(e.value) and key in str(e.value)
    # and on the command line: a clear message and exit status 2, no traceback
    r = subprocess.run([str(BIN / "auv-campaign"), str(p), "--out", str(tmp_path / "o")], capture_output=True,
                       check=False, text=True, timeout=60)
    assert r.returncode == 2 and key in r.stderr and "Traceback" not in r.stderr


def test_table_journals_each_row_and_drops_a_torn_line(tmp_path):
    t = ResultTable(tmp_path, flush_s=1e9)
    base = {"campaign": "t", "family": "f", "sweep_seed": 1, "docked": True, "reason": "docked", "time_s": 100.0,
            "lateral_err_m": math.nan}
    t.add({**base, "key": "f/1/0", "variation": 0})
    t.add({**base, "key": "f/1/1", "variation": 1})
    assert set(read_rows(tmp_path)) == {"f/1/0", "f/1/1"}  # journalled at once, before any table flush
    assert not (tmp_path / "results.parquet").exists()
    with (tmp_path / JOURNAL).open("ab") as f:  # a kill in the middle of a line
        f.write(b'{"key": "f/1/2", "fam')
    rows = read_rows(tmp_path)
    assert set(rows) == {"f/1/0", "f/1/1"} and rows["f/1/0"]["lateral_err_m"] is None
    t.close()
    t = ResultTable(tmp_path, flush_s=1e9)  # resumed after the kill: the torn line does not swallow the next row
    t.add({**base, "key": "f/1/2", "variation": 2})
    t.close()
    rows = read_rows(tmp_path)
    assert (tmp_path / "results.parquet").is_file() and set(rows) == {"f/1/0", "f/1/1", "f/1/2"}
    assert not list(tmp_path.glob(".*tmp"))


# ---------------------------------------------------------------------------------------------- clusters


@pytest.mark.slow
def test_local_cluster_of_two_workers_runs_a_campaign_as_one_process_would(tmp_path):
    """A real LocalCluster of two worker processes on a 4-run campaign: every row arrives, in the table and
    the journal, equal (but wall time and worker) to the same runs in this process; the report is written."""
    from harness.campaign_report import write_campaign_report
    from harness.engine import run_campaign, run_row

    spec = load_campaign(_campaign(tmp_path, 4))
    jobs = campaign_jobs(spec)
    lines: list[str] = []
    run = run_campaign(jobs, tmp_path / "c", campaign=spec.name, workers=2, echo=lines.append)
    assert run.done == 4 and run.skipped == 0
    assert any("dashboard http://127.0.0.1:" in x for x in lines) and lines[-1].startswith("4/4 runs")
    rows = read_rows(tmp_path / "c")
    assert set(rows) == {j.key for j in jobs}
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "c" / "results.parquet").num_rows == 4
    local = {j.key: run_row(j, spec.name) for j in jobs}
    assert _stable(rows) == _stable(local)
    assert all(r["reason"] != "error" for r in rows.values())
    rep = write_campaign_report(tmp_path / "c")
    assert rep["overall"]["runs"] == 4 and (tmp_path / "c" / "report.html").stat().st_size > 10_000
    assert all(w["replay"].startswith("auv-launch --scenario ") and "--vary 31," in w["replay"] for w in rep["worst"])


@pytest.mark.slow
def test_campaign_through_a_dask_scheduler_and_worker_started_as_processes(tmp_path):
    port = free_tcp_port()
    addr = f"tcp://127.0.0.1:{port}"
    sched = subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    worker = None
    try:
        worker = subprocess.Popen([str(BIN / "dask"), "worker", addr, "--nworkers", "1", "--nthreads", "1",
                                   "--host", "127.0.0.1", "--no-dashboard", "--name", "w-test"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        camp = _campaign(tmp_path, 2)
        r = subprocess.run([str(BIN / "auv-campaign"), str(camp), "--scheduler", addr, "--out", str(tmp_path / "c")],
                           check=False, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        assert f"scheduler {addr}" in r.stdout and "2/2 runs" in r.stdout
        rows = read_rows(tmp_path / "c")
        assert len(rows) == 2 and {x["worker"] for x in rows.values()} == {"w-test"}
        assert (tmp_path / "c" / "report.json").is_file()
    finally:
        for p in (worker, sched):
            if p is not None:
                _stop(p)


@pytest.mark.slow
def test_resume_after_a_sigkill_loses_and_repeats_no_run(tmp_path):
    camp = _campaign(tmp_path, 6, limit_s=30.0)
    out = tmp_path / "c"
    cmd = [str(BIN / "auv-campaign"), str(camp), "--workers", "1", "--out", str(out), "--no-report"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 240.0
        while time.monotonic() < deadline:
            j = out / JOURNAL
            if j.is_file() and len(j.read_bytes().splitlines()) >= 2:
                break
            time.sleep(0.2)
        else:
            pytest.fail("no two runs journalled in 240 s")
        os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its cluster, mid-way
        proc.wait(timeout=10)
    finally:
        _stop(proc)
    before = read_rows(out)
    assert 2 <= len(before) < 6
    meta = (out / "campaign.json").read_bytes()
    again = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=300)  # without --resume: refused
    assert again.returncode == 1 and "--resume" in again.stderr
    other = _campaign(tmp_path, 6, limit_s=30.0, name="other")  # another campaign into this folder: refused too
    r2 = subprocess.run([str(BIN / "auv-campaign"), str(other), "--out", str(out), "--resume"], check=False,
                        capture_output=True, text=True, timeout=300)
    assert r2.returncode == 1 and "holds campaign 't'" in r2.stderr
    assert (out / "campaign.json").read_bytes() == meta and read_rows(out) == before
    r = subprocess.run(cmd + ["--resume"], check=False, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"({len(before)} already in the table)" in r.stdout
    keys = [json.loads(x)["key"] for x in (out / JOURNAL).read_bytes().splitlines() if x.strip()]
    assert len(keys) == 6 and len(set(keys)) == 6  # none lost, none run twice
    after = read_rows(out)
    assert {k: after[k] for k in before} == before


def test_harness_imports_the_autopilot_in_one_module_only():
    """The house plan's rule: harness may import sitl, drivers and configs, and autopilot only in its in-process
    harness; sitl never imports harness or autopilot."""
    import ast

    root = Path(__file__).parents[1]

    def packages(path: Path) -> set[str]:
        tree = ast.parse(path.read_text())
        out = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                out.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                out.add(node.module.split(".")[0])
        return out

    harness = {p.name: packages(p) for p in (root / "harness").glob("*.py")}
    assert {n for n, pk in harness.items() if "autopilot" in pk} == {"inproc.py"}
    assert not any("benchmarks" in pk for pk in harness.values())
    for p in (root / "sitl").rglob("*.py"):
        assert not packages(p) & {"harness", "autopilot", "benchmarks"}, p
