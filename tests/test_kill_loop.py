"""Real kills and a full disk against the parameter and mission stores (drivers.atomic_file.write_atomic under
autopilot.gcs.params.ParamStore and autopilot.gcs.mission_protocol.MissionServer)."""
from __future__ import annotations

import os
import resource
import signal
from pathlib import Path

import pytest

from benchmarks.kill_loop import _items, _stores, depth_of, kill_loop


@pytest.mark.slow
def test_two_hundred_sigkills_leave_every_store_whole(tmp_path):
    res = kill_loop(200, 1, tmp_path)
    print(f"{res['kills']} kills, {res['kills_inside_a_write']} inside a write, {res['writes_completed']} "
          f"generations, {res['corrupt_or_mixed']} corrupt or mixed, {res['wall_s']:.1f} s")
    assert res["kills"] == 200 and res["corrupt_or_mixed"] == 0, res["problems"]
    assert res["kills_inside_a_write"] >= 150  # the kills land in the writes, not between them
    assert res["writes_completed"] >= 400
    assert res["stale_temporary_files"] == 0  # the loads removed what the kills left


def test_a_full_disk_refuses_the_write_and_keeps_the_old_stores(tmp_path):
    """RLIMIT_FSIZE in a forked writer (the file-size limit of a full disk): the parameter write is refused with
    a message naming the file, the mission write raises OSError, both stores keep their old content, and no
    partial temporary file is left."""
    ps, ms = _stores(tmp_path)
    assert ps.set("MIS_CRUISE_DEPTH", depth_of(3)).ok
    ms._write_store(_items(3), 3)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    rfd, wfd = os.pipe()
    pid = os.fork()
    if pid == 0:
        code = 9
        try:
            os.close(rfd)
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails with EFBIG instead of killing
            resource.setrlimit(resource.RLIMIT_FSIZE, (64, 64))
            r = ps.set("MIS_CRUISE_DEPTH", depth_of(4))
            os.write(wfd, f"{int(r.ok)} {r.message}\n".encode())
            try:
                ms._write_store(_items(4), 4)
                os.write(wfd, b"mission written\n")
            except OSError as exc:
                os.write(wfd, f"mission OSError {exc.errno}\n".encode())
            code = 0
        finally:
            os._exit(code)
    os.close(wfd)
    _, status = os.waitpid(pid, 0)
    with os.fdopen(rfd) as f:
        lines = f.read().splitlines()
    assert os.WEXITSTATUS(status) == 0, lines
    assert lines[0].startswith("0 ") and "cannot write" in lines[0] and "params.json" in lines[0]
    assert lines[1].startswith("mission OSError")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # nothing changed, nothing left over
    ps2, ms2 = _stores(tmp_path)
    assert ps2.value("MIS_CRUISE_DEPTH") == depth_of(3) and ms2.generation == 3 and len(ms2.items) == 4


def test_a_store_left_by_a_kill_inside_the_write_loads_old_or_new(tmp_path):
    """One kill, deterministic: a partial temporary file beside each store, as a kill before the rename leaves
    it; the stores load the old generation and the temporaries are removed."""
    ps, ms = _stores(tmp_path)
    ps.set("MIS_CRUISE_DEPTH", depth_of(7))
    ms._write_store(_items(7), 7)
    for name in ("params.json", "mission.json"):
        good = (tmp_path / name).read_bytes()
        (tmp_path / f".{name}.424242.tmp").write_bytes(good[: len(good) // 3])
    ps2, ms2 = _stores(tmp_path)
    assert ps2.value("MIS_CRUISE_DEPTH") == depth_of(7) and ms2.generation == 7
    assert not list(Path(tmp_path).glob(".*.tmp"))
