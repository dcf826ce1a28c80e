"""Real kills of a process that writes the parameter and mission stores: a forked child sets a parameter and
stores a mission in a loop, through the autopilot's own ParamStore.set and MissionServer store writer
(drivers.atomic_file.write_atomic), and is killed with SIGKILL at a random moment (seeded); after every kill the
stores are loaded as the daemon loads them at start and must hold either the last value the child finished
writing or the one it was writing, never a mix, never nothing.

    python -m benchmarks.kill_loop [--kills 200] [--seed 1] [--json PATH]

Prints the kills, the writes completed, how many kills landed inside a write, and corrupt_or_mixed (must be 0).
A mission generation k has k % 5 + 1 waypoints whose hold time (param1) is k, and the parameter
MIS_CRUISE_DEPTH is 5 + (k % 40) / 4 m: a store that holds parts of two writes shows as a mismatch."""
from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import time
import types
from pathlib import Path
from typing import cast

import numpy as np

from benchmarks.common import finish

LAT0, LON0 = 36.8, -121.9


def depth_of(k: int) -> float:
    return 5.0 + (k % 40) / 4.0


def _stores(folder: Path):
    os.environ.setdefault("MAVLINK20", "1")
    from autopilot.__main__ import param_store
    from autopilot.gcs.mission_protocol import MissionServer
    from configs.autopilot import DEFAULT_AUTOPILOT

    ps = param_store(cast(argparse.Namespace, types.SimpleNamespace(  # param_store only reads these attributes
        config=DEFAULT_AUTOPILOT, law=None, params=folder / "params.json", no_state=False)))
    ms = MissionServer(folder / "mission.json", LAT0, LON0, 100.0, 10_000.0)
    return ps, ms


def _items(k: int):
    from autopilot.gcs.mission_items import MissionItem

    return tuple(MissionItem(seq=i, frame=1, command=16, current=0, autocontinue=1, param1=float(k), param2=0.0,
                             param3=0.0, param4=0.0, x=round(100_000 * (i + 1)), y=0, z=10.0)
                 for i in range(k % 5 + 1))


def _child(folder: Path, wfd: int, start: int) -> None:
    """Write generation after generation; report 'W k' before and 'D k' after each (unbuffered pipe)."""
    ps, ms = _stores(folder)
    k = start
    while True:
        k += 1
        os.write(wfd, f"W {k}\n".encode())
        r = ps.set("MIS_CRUISE_DEPTH", depth_of(k))
        if not r.ok:
            os.write(wfd, f"E {k} {r.message}\n".encode())
            os._exit(3)
        ms._write_store(_items(k), k)
        os.write(wfd, f"D {k}\n".encode())


def check(folder: Path, done: int, writing: int) -> str | None:
    """None when both stores hold generation `done` or `writing` whole; else what is wrong."""
    ps, ms = _stores(folder)
    ok_k = {done, writing}
    depth = ps.value("MIS_CRUISE_DEPTH")
    if not any(depth == depth_of(k) for k in ok_k if k > 0):
        return f"parameter {depth} is neither generation {done} nor {writing}"
    items = ms.items
    if not items:
        return "no mission" if done > 0 else None
    k = round(items[0].param1)
    if k not in ok_k or len(items) != k % 5 + 1 or any(it.param1 != k for it in items):
        return f"mission of {len(items)} items with hold times {[it.param1 for it in items]}: not one generation"
    return None


def kill_loop(kills: int, seed: int, folder: Path) -> dict:
    rng = np.random.default_rng(seed)
    _stores(folder)  # the imports, once, before the forks
    done = writing = 0
    bad: list[str] = []
    inside = 0
    t0 = time.perf_counter()
    for _ in range(kills):
        rfd, wfd = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: write until killed
            os.close(rfd)
            try:
                _child(folder, wfd, done)
            finally:
                os._exit(4)
        os.close(wfd)
        time.sleep(float(rng.uniform(0.02, 0.25)))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        with os.fdopen(rfd) as f:
            lines = f.read().split("\n")
        for ln in lines:
            if ln.startswith("D "):
                done = int(ln.split()[1])
            elif ln.startswith("W "):
                writing = int(ln.split()[1])
            elif ln.startswith("E "):
                bad.append(f"write refused: {ln}")
        inside += writing > done
        problem = check(folder, done, writing)
        if problem is not None:
            bad.append(problem)
        done, writing = _resume(folder)  # where the next start resumes (a killed write may have landed)
    stale = sorted(p.name for p in folder.glob(".*.tmp"))
    return {"kills": kills, "writes_completed": done, "kills_inside_a_write": inside,
            "corrupt_or_mixed": len(bad), "problems": bad[:10], "stale_temporary_files": len(stale),
            "wall_s": time.perf_counter() - t0}


def _resume(folder: Path) -> tuple[int, int]:
    """(done, writing) for the next child: the mission's generation k as loaded, and k + 1 where the parameter
    already holds it (a write killed between its two stores, each atomic on its own: the next child writes
    k + 1 again, and a child killed before its first report leaves the stores so)."""
    ps, ms = _stores(folder)
    k = round(ms.items[0].param1) if ms.items else 0
    return k, (k + 1 if ps.value("MIS_CRUISE_DEPTH") == depth_of(k + 1) else k)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.kill_loop", description=__doc__.split("\n\n")[0])
    p.add_argument("--kills", type=int, default=200)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="auv-kill-loop-") as tmp:
        res = kill_loop(args.kills, args.seed, Path(tmp))
    print(f"{res['kills']} SIGKILLs ({res['kills_inside_a_write']} inside a write), {res['writes_completed']} "
          f"generations written, corrupt or mixed stores: {res['corrupt_or_mixed']} ({res['wall_s']:.0f} s)")
    for pr in res["problems"]:
        print("  ", pr)
    return finish(args.json, res, status=0 if res["corrupt_or_mixed"] == 0 else 1)


if __name__ == "__main__":
    sys.exit(main())
