"""Docking robustness benchmark: the families of configs/scenarios/families.toml (the nominal sweep, plant
deviations, a fixed dock with a cross current, poor acoustics, all together), N seeded variations each, in
the in-process harness (harness.engine.run_many, the engine of `auv-campaign` and `benchmarks.inproc --sweep`).

    python -m benchmarks.docking --runs 20 --seed 11 [--families nominal,all] [--jobs 2] [--json PATH]
                                 [--plot PATH]

Prints one line per run and a table per family and overall: runs, docked, success rate with its Wilson 95 %
interval, first-attempt success, obstacle and platform contacts, entrance errors (|lateral| m, |heading| deg:
mean, 95th percentile, max), attempts, time to dock, and the commanded fins' total variation (deg/s over
the run). `--json` writes {"overall": F, "families": {NAME: F}, "runs": [...]}; `--plot` a PNG of the
entrance errors against the judge's window. Tune on sweep seeds 1-3 only; report others.
"""
from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import write_json
from harness.engine import run_many
from harness.families import (
    DEFAULT_FAMILIES,
    NO_CROSSING,
    attempts,
    load_families,
    spread,
    wilson,
)
from harness.inproc import Job

# the autopilot's events of a re-referenced sensor step (autopilot.core, nav.step_check)
SENSOR_STEP_EVENTS = ("AHRS heading stepped", "depth reading stepped")


def _stats(xs: Sequence[float]) -> dict[str, float]:
    """harness.families.spread, NaN when there is nothing (the benchmark's JSON and table print NaN)."""
    return spread(xs) or {"mean": math.nan, "p95": math.nan, "max": math.nan}


def summarise(results: Sequence[dict]) -> dict[str, Any]:
    """The figures of a set of runs (the JSON's F)."""
    n = len(results)
    docked = [r for r in results if r["docked"]]
    first = [r for r in docked if attempts(r) == 1]
    lo, hi = wilson(len(docked), n)
    crossed = [r for r in results if math.isfinite(r["entrance"]["lateral_err_m"])
               and r["reason"] not in NO_CROSSING]
    t_dock = _stats([r["time_s"] for r in docked])
    return {
        "runs": n,
        "docked": len(docked),
        "success_rate": len(docked) / n if n else math.nan,
        "wilson_low": lo,
        "wilson_high": hi,
        "first_attempt_rate": len(first) / n if n else math.nan,
        "obstacle_contacts": sum(r["reason"] == "obstacle" for r in results),
        "platform_contacts": sum(r["reason"] == "platform" for r in results),
        "floor_contacts": sum(r["reason"] == "floor" for r in results),
        "time_limits": sum(r["reason"] == "time_limit" for r in results),
        "lateral_err_m": _stats([abs(r["entrance"]["lateral_err_m"]) for r in crossed]),
        "heading_err_deg": _stats([abs(r["entrance"]["heading_err_deg"]) for r in crossed]),
        "attempts_mean": float(np.mean([attempts(r) for r in results])) if n else math.nan,
        "time_to_dock_s": {"mean": t_dock["mean"], "p95": t_dock["p95"]},
        "fin_tv_deg_s": {k: _stats([r["fin_tv_deg_s"][k] for r in results])["mean"] for k in ("rudder", "stern")},
        # the families schedule no fault: a failsafe or a sensor step found in one of their runs is a false alarm
        "failsafe_runs": sum(bool(r["failsafes"]) for r in results),
        "sensor_steps": sum(e.startswith(SENSOR_STEP_EVENTS) for r in results for _, e in r["events"]),
        "misses": [{"index": r["index"], "reason": r["reason"], "detail": r["detail"]}
                   for r in results if not r["docked"]],
    }


def _row(name: str, f: dict) -> str:
    return (f"{name:<11} {f['docked']:>3}/{f['runs']:<3} {100 * f['success_rate']:5.1f} % "
            f"[{100 * f['wilson_low']:5.1f}, {100 * f['wilson_high']:5.1f}]  "
            f"first {100 * f['first_attempt_rate']:5.1f} %"
            f"  contacts obst {f['obstacle_contacts']} plat {f['platform_contacts']} "
            f"floor {f['floor_contacts']}  |lat| "
            f"{f['lateral_err_m']['mean']:.2f}/{f['lateral_err_m']['p95']:.2f}/{f['lateral_err_m']['max']:.2f} m  "
            f"|hdg| {f['heading_err_deg']['mean']:.1f}/{f['heading_err_deg']['p95']:.1f}/"
            f"{f['heading_err_deg']['max']:.1f} deg  attempts {f['attempts_mean']:.2f}  "
            f"t {f['time_to_dock_s']['mean']:.0f}"
            f" s  fin TV {f['fin_tv_deg_s']['rudder']:.1f}/{f['fin_tv_deg_s']['stern']:.1f} deg/s"
            f"  false alarms {f['failsafe_runs']}/{f['sensor_steps']}")


def plot_entrance(results: Sequence[dict], path: Path, lateral_window_m: float, heading_tol_deg: float) -> None:
    """Entrance errors (lateral, heading) of every run that crossed the entrance plane, by family, against
    the judge's window."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    ax.add_patch(plt.Rectangle((-lateral_window_m, -heading_tol_deg), 2 * lateral_window_m, 2 * heading_tol_deg,
                               fill=False, ls="--", color="k", label="window"))
    for fam in dict.fromkeys(r["family"] for r in results):
        rs = [r for r in results if r["family"] == fam and math.isfinite(r["entrance"]["lateral_err_m"])]
        ax.scatter([r["entrance"]["lateral_err_m"] for r in rs], [r["entrance"]["heading_err_deg"] for r in rs],
                   s=14, label=fam, alpha=0.8)
    ax.set_xlabel("lateral error at the entrance plane (m)")
    ax.set_ylabel("heading error (deg)")
    ax.set_xlim(-2.0 * lateral_window_m, 2.0 * lateral_window_m)
    ax.set_ylim(-2.0 * heading_tol_deg, 2.0 * heading_tol_deg)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Docking benchmark: entrance errors")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.docking", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=20, help="runs per family")
    p.add_argument("--seed", type=int, default=11, help="the sweep seed (tune on 1-3 only)")
    p.add_argument("--families", default=None, help="comma-separated family names (default: all)")
    p.add_argument("--families-file", type=Path, default=DEFAULT_FAMILIES)
    p.add_argument("--jobs", type=int, default=2, help="worker processes (more than 1: a Dask LocalCluster)")
    p.add_argument("--law", default=None, help="control law (default from configs/control.toml)")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--plot", type=Path, default=None)
    args = p.parse_args(argv)
    fams = load_families(args.families_file)
    names = list(fams) if args.families is None else args.families.split(",")
    unknown = [n for n in names if n not in fams]
    if unknown:
        p.error(f"unknown families {unknown}; known: {list(fams)}")
    jobs = [Job(n, args.seed, i, str(fams[n][0]), str(fams[n][1]), args.law) for n in names for i in range(args.runs)]
    results: list[dict] = []
    for r in run_many(jobs, args.jobs):
        results.append(r)
        e = r["entrance"]
        print(f"{r['family']:<11} #{r['index']:<3} {'DOCKED' if r['docked'] else 'miss  '} {r['reason']:<16} "
              f"lat {e['lateral_err_m']:+6.2f} m hdg {e['heading_err_deg']:+6.1f} deg t {r['time_s']:6.1f} s "
              f"attempts {attempts(r)}  {'' if r['docked'] else r['detail']}", flush=True)
    out = {"sweep_seed": args.seed, "runs_per_family": args.runs,
           "families": {n: summarise([r for r in results if r["family"] == n]) for n in names},
           "overall": summarise(results)}
    print()
    for n in names:
        print(_row(n, out["families"][n]))
    print(_row("overall", out["overall"]))
    if args.json is not None:
        out["runs"] = [{k: v for k, v in r.items() if k not in ("events", "modes")} for r in results]
        write_json(args.json, out, allow_nan=True)
    if args.plot is not None:
        from configs.scenario import load_scenario

        j = load_scenario(fams[names[0]][0]).judge
        plot_entrance(results, args.plot, j.lateral_window_m, math.degrees(j.heading_tol_rad))
    return 0


if __name__ == "__main__":
    sys.exit(main())
