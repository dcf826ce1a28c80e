"""`auv-launch --sweep N --seed S [--jobs J]`: N seeded variations of the scenario (harness.variations: start pose,
current, LBL noise and outliers, dock motion), each a full launched run (simulator and autopilot processes, its
own ports and run folder OUT/run_000 ...), J at a time as tasks of the campaign engine (harness.engine: a Dask
LocalCluster); then OUT/sweep.json and a table: the docking success
rate, the entrance errors (mean and 95th percentile of their magnitudes) and the time to dock.

sweep.json: {"runs": N, "docked": k, "success_rate": k / N, "sweep_seed": S, "summary": {...},
"results": [one entry per run: index, scenario seed, docked, reason, entrance errors, time, run folder]}.
"""
from __future__ import annotations

import contextlib
import json
import math
import threading
from dataclasses import replace
from pathlib import Path
from typing import Any

from harness.families import NO_CROSSING, spread
from harness.launch import EXIT_INTERRUPTED, LaunchOptions, run_once

ENTRANCE_KEYS = ("lateral_err_m", "vertical_err_m", "heading_err_deg", "speed_m_s")


def _entry(index: int, status: int, rep: dict, run_dir: Path) -> dict[str, Any]:
    return {"index": index, "seed": rep.get("seed"), "docked": bool(rep.get("docked")), "reason": rep.get("reason"),
            "exit_status": status, "time_s": rep.get("time_s"), "entrance": rep.get("entrance"),
            "distance_flown_m": rep.get("distance_flown_m"), "failsafes": rep.get("failsafes"),
            "nav_error_p95_m": ((rep.get("navigation") or {}).get("error_m") or {}).get("p95"),
            "run_dir": str(run_dir)}


def summarise(results: list[dict]) -> dict[str, Any]:
    """Success rate and the statistics of the entrance errors (over runs that reached the entrance) and of the
    time to dock (over docked runs)."""
    n = len(results)
    docked = [r for r in results if r["docked"]]
    out: dict[str, Any] = {"runs": n, "docked": len(docked), "success_rate": len(docked) / n if n else 0.0}
    # the entrance errors of the runs that crossed the entrance plane (docked or missed the window); a run that
    # hit an obstacle or the platform or ran out of time has no entrance crossing to measure
    ent = [r["entrance"] for r in results if r.get("entrance") and r.get("reason") not in NO_CROSSING]
    out["entrance_runs"] = len(ent)
    for k in ENTRANCE_KEYS:
        out[k] = spread(abs(e[k]) if k != "speed_m_s" else e[k] for e in ent if e.get(k) is not None)
    out["time_to_dock_s"] = spread(r["time_s"] for r in docked)
    return out


def table(results: list[dict], summary: dict) -> str:
    rows = [f"{'run':>4} {'seed':>20} {'result':<10} {'lateral m':>9} {'vertical m':>10} {'heading deg':>11} "
            f"{'speed m/s':>9} {'t s':>7}  reason"]
    for r in results:
        e = r.get("entrance") or {}
        def f(k: str, fmt: str, e: dict = e) -> str:
            return format(e[k], fmt) if e.get(k) is not None else "-"

        rows.append(f"{r['index']:>4} {str(r['seed']):>20} {'DOCKED' if r['docked'] else 'miss':<10} "
                    f"{f('lateral_err_m', '+9.2f'):>9} {f('vertical_err_m', '+10.2f'):>10} "
                    f"{f('heading_err_deg', '+11.1f'):>11} {f('speed_m_s', '9.2f'):>9} "
                    f"{(r['time_s'] or math.nan):7.1f}  {r['reason']}")
    s = summary

    def ms(k: str, unit: str) -> str:
        v = s.get(k)
        return f"{v['mean']:.2f} / {v['p95']:.2f} {unit}" if v else "-"

    rows.append(f"docked {s['docked']} of {s['runs']} ({100.0 * s['success_rate']:.0f} %); entrance |error| mean / p95 "
                f"over the {s['entrance_runs']} entrance crossings: "
                f"lateral {ms('lateral_err_m', 'm')}, vertical {ms('vertical_err_m', 'm')}, heading "
                f"{ms('heading_err_deg', 'deg')}; time to dock {ms('time_to_dock_s', 's')}")
    return "\n".join(rows)


def launch_task(index: int, opts: LaunchOptions, cancel_event: str | None = None) -> tuple[int, int, dict]:
    """One launched run of a sweep, as a task of the campaign engine (it runs where a worker runs it, and starts
    the simulator and autopilot processes there): (index, exit status, report). cancel_event: the name of a
    distributed.Event that, once set, ends the run early as Ctrl-C ends a single launch (a run not yet started
    when it is set is not started: its report is {"started": False})."""
    stop = threading.Event()
    if cancel_event is not None:
        from distributed import Event

        ev = Event(cancel_event)
        if ev.is_set():
            return index, EXIT_INTERRUPTED, {"started": False}

        def watch() -> None:
            while not stop.is_set():
                try:
                    if ev.wait(timeout=0.5):
                        stop.set()
                except Exception:  # noqa: BLE001 - the scheduler gone: the run goes on, as a lone launch does
                    return

        threading.Thread(target=watch, daemon=True).start()
    try:
        status, rep = run_once(opts, stop, echo=lambda s: None)
    except Exception as exc:  # noqa: BLE001 - one broken run is reported, the sweep goes on
        status, rep = 3, {"docked": False, "reason": f"{type(exc).__name__}: {exc}"}
    finally:
        stop.set()
    return index, status, rep


def run_sweep(base: LaunchOptions, n: int, sweep_seed: int, jobs: int, stop: threading.Event | None = None,
              echo=lambda s: print(s, flush=True)) -> int:
    """Run the sweep on the campaign engine (harness.engine: a Dask LocalCluster of `jobs` worker processes on
    127.0.0.1, one launched run at a time each), write OUT/sweep.json, print the table. Exit 0 when every run
    completed (docked or not), 130 when interrupted (`stop` set: the runs in flight end early, no new one
    starts), 3 when a run could not be completed. A configuration error raises ConfigError."""
    stop = stop or threading.Event()
    from distributed import Event, as_completed

    from configs.autopilot import DEFAULT_AUTOPILOT, load_autopilot
    from harness.engine import cluster_client
    from harness.launch import effective_scenario

    load_autopilot(DEFAULT_AUTOPILOT)  # a configuration error is every run's: raise it once, before any run
    effective_scenario(replace(base, vary=(sweep_seed, 0)))
    out = Path(base.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    jobs = max(1, min(jobs, n))
    results: list[dict | None] = [None] * n
    name = f"auv-sweep-cancel-{out}-{sweep_seed}"
    with cluster_client(jobs) as client:
        cancel = Event(name, client=client)
        finished = threading.Event()

        def forward() -> None:  # Ctrl-C (the launcher's stop) reaches the runs in flight through the scheduler
            while not finished.is_set():
                if stop.wait(0.2):
                    with contextlib.suppress(Exception):  # the cluster already closing
                        cancel.set()
                    return

        threading.Thread(target=forward, daemon=True).start()
        futures = []
        for i in range(n):
            opts = replace(base, out=out / f"run_{i:03d}", vary=(sweep_seed, i), seed=None, progress="none",
                           gcs_out=[], mavproxy=False)
            futures.append(client.submit(launch_task, i, opts, name, key=f"auv-sweep-{out}-{sweep_seed}-{i}",
                                         pure=False))
        for fut in as_completed(futures):
            i, status, rep = fut.result()
            if rep.get("started") is False:
                continue  # cancelled before it started: not a run of the sweep
            e = _entry(i, status, rep, out / f"run_{i:03d}")
            results[i] = e
            ent = e.get("entrance") or {}
            echo(f"run {i:3d}: {'DOCKED' if e['docked'] else 'miss  '} {e['reason']}"
                 + (f"  lateral {ent['lateral_err_m']:+.2f} m  t {e['time_s']:.1f} s" if ent else ""))
        finished.set()
    done = [r for r in results if r is not None]
    summary = summarise(done)
    doc = {"runs": len(done), "docked": summary["docked"], "success_rate": summary["success_rate"],
           "requested_runs": n, "sweep_seed": sweep_seed, "jobs": jobs, "scenario": str(base.scenario),
           "time_limit_s": base.time_limit_s, "summary": summary, "results": done}
    tmp = out / "sweep.json.tmp"
    tmp.write_text(json.dumps(doc, indent=2, default=float))
    tmp.replace(out / "sweep.json")
    echo(table(done, summary))
    if stop.is_set():
        return EXIT_INTERRUPTED
    return 3 if any(r["exit_status"] not in (0, 1) for r in done) else 0
