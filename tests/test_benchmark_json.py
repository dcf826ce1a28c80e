"""Every benchmark's JSON says which kernels ran: benchmarks.common.finish writes it through write_json, and the
scripts end with it (the Riccati and robustness benchmarks wrote their own JSON without the kernels)."""
from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

from benchmarks import riccati
from benchmarks.common import ROOT, finish

KERNELS = {"autopilot.control._care", "sitl.vehicle._sixdof"}


def test_finish_writes_the_figures_with_the_kernels_and_returns_the_status(tmp_path):
    path = tmp_path / "deep" / "r.json"
    assert finish(path, {"x": 1.5}, status=3) == 3
    r = json.loads(path.read_text())
    assert r["x"] == 1.5 and set(r["kernels"]) == KERNELS and set(r["kernels"].values()) <= {"c", "absent"}
    assert finish(None, {"x": 1.5}) == 0 and sorted(p.name for p in tmp_path.rglob("*.json")) == ["r.json"]


def test_the_riccati_benchmark_json_carries_the_kernels(tmp_path, capsys):
    assert riccati.main(["--calls", "3", "--json", str(tmp_path / "ric.json")]) == 0
    r = json.loads((tmp_path / "ric.json").read_text())
    assert r["calls"] == 3 and set(r["kernels"]) == KERNELS
    # the solver runs the compiled path exactly when the kernel check let the kernel load
    assert r["kernel"] == ("c" if r["kernels"]["autopilot.control._care"] == "c" else "numpy")
    assert "fast_us_median" in capsys.readouterr().out


def test_no_benchmark_writes_json_around_write_json():
    """A script that dumps its own JSON would lose the kernels; only benchmarks.common may call json.dump(s)
    to write a file."""
    offenders = []
    for path in sorted((ROOT / "benchmarks").glob("*.py")):
        if path.name == "common.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                if node.func.attr == "dump" or (node.func.attr == "write_text" and _dumps_inside(node)):
                    offenders.append(f"{Path(path).name}:{node.lineno}")
    assert offenders == []


def _dumps_inside(call: ast.Call) -> bool:
    return any(isinstance(n, ast.Attribute) and n.attr == "dumps" for a in call.args for n in ast.walk(a))


@pytest.mark.slow  # two whole in-process runs (~12 s)
def test_a_sweep_with_truth_prints_each_runs_truth_hash_and_the_sweeps(capsys):
    """benchmarks.inproc --truth: the sweep's run carries the same truth log as the scenario flown directly,
    and the sweep's hash is the SHA-256 over its runs' hashes in variation order."""
    import hashlib

    from benchmarks import inproc
    from harness.inproc import run_scenario, sweep_scenario

    assert inproc.main(["--sweep", "1", "--seed", "5", "--start", "3", "--truth"]) == 0
    out = capsys.readouterr().out
    direct = run_scenario(sweep_scenario(5, 3))["truth_sha256"]
    assert f"#3 truth_sha256 {direct}" in out
    assert f"sweep_truth_sha256 {hashlib.sha256(direct.encode()).hexdigest()}" in out
