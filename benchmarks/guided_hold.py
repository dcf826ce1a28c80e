"""GUIDED hold benchmark: the vehicle sent to a point at a depth from the first tick, in the in-process lockstep
harness (harness.inproc.run_scenario), and judged on the truth from its arrival to the time limit.

    python -m benchmarks.guided_hold [--seeds 1,2,3] [--variations 6] [--plant-variations 0] [--still]
                                     [--default] [--point -50,30] [--depth 5] [--time-limit 900] [--jobs 2]

Cases: variations 0..V-1 of each sweep seed (configs/scenarios/sweep.toml), the same of the plant family
(sweep_plant.toml: buoyancy errors), with --still the default scenario without its current, with --default the
default scenario itself. One line per case: the current at the end, the arrival, the largest distance from the
point after it, the largest depth error once the depth was reached (within 0.25 m), whether the hold gave the point
up for the depth (circling) or touched something, and the least clearance from the chart. Then the share of the
sweep cases in a current within 5 m with its Wilson 95 % interval, split at a current of 0.16 m/s (the plant
family's are counted apart: circling or touched). Tune on sweep seeds 1-3 only; report others
(docs/ground_station.md has the figures).
"""
from __future__ import annotations

import argparse
import math
import re
import sys
import tempfile
from dataclasses import replace
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

from configs.scenario import DEFAULT_SCENARIO, Scenario, load_scenario
from geometry.planar import distance_to_obstacle
from harness.families import wilson
from harness.inproc import run_scenario, sweep_scenario

WITHIN_M = 5.0  # the hold asked for (issue 15: "holds within 5 m")
STRONG_M_S = 0.16  # currents from this up: a weathervane the rudder can steer


def _still() -> Scenario:
    """The default scenario with no current (the hold is then the drift)."""
    text = DEFAULT_SCENARIO.read_text()
    text = re.sub(r"(?m)^speed_m_s = 0\.2$", "speed_m_s = 0.0", text)
    text = re.sub(r"(?m)^gm_sigma_m_s = 0\.03", "gm_sigma_m_s = 0.0", text)
    with tempfile.TemporaryDirectory() as tmp:  # the vehicle file is named relative to configs/, not to this
        path = Path(tmp) / "still.toml"
        path.write_text(text)
        return load_scenario(path)


def case_scenario(case: str) -> Scenario:
    """'default', 'still', 'S#I' (sweep seed S, variation I) or 'plantS#I'."""
    if case == "default":
        return load_scenario(DEFAULT_SCENARIO)
    if case == "still":
        return _still()
    plant = case.startswith("plant")
    seed, index = case.removeprefix("plant").split("#")
    if plant:
        return sweep_scenario(int(seed), int(index), DEFAULT_SCENARIO, DEFAULT_SCENARIO.parent / "sweep_plant.toml")
    return sweep_scenario(int(seed), int(index))


def fly(case: str, point: tuple[float, float], depth_m: float, limit_s: float) -> dict[str, Any]:
    """One case to the time limit (or the judge's end): the figures of its hold."""
    from autopilot.core import Mode

    sc = case_scenario(case)
    sc = replace(sc, run=replace(sc.run, time_limit_s=limit_s), judge=replace(sc.judge, time_limit_s=limit_s))
    rows: list[tuple[float, ...]] = []

    def probe(world, ap, out) -> None:
        if not rows:
            ap.set_mode(Mode.GUIDED)
            ap.set_guided_target(point[0], point[1], depth_m)
        x, c = world.x, world.current_ned
        rows.append((world.t_s, x[6], x[7], x[8], c[0], c[1]))

    res = run_scenario(sc, probe=probe, truth=False)
    a = np.array(rows)
    t, dist = a[:, 0], np.hypot(a[:, 1] - point[0], a[:, 2] - point[1])
    reached = np.nonzero(np.abs(a[:, 3] - depth_m) <= 0.25)[0]
    arrived = [s for s, e in res["events"] if e.startswith("guided: arrived")]
    circling = [s for s, e in res["events"] if e.startswith("guided") and e.endswith("circling")]
    k0 = int(np.searchsorted(t, arrived[0])) if arrived else len(t)
    return {
        "case": case, "reason": res["reason"], "current_m_s": float(math.hypot(a[-1, 4], a[-1, 5])),
        "arrived_s": arrived[0] if arrived else None, "circling_s": circling[0] if circling else None,
        "max_off_m": float(dist[k0:].max()) if k0 < len(t) else math.nan,
        "depth_err_m": float(np.abs(a[reached[0]:, 3] - depth_m).max()) if len(reached) else math.nan,
        "clearance_m": float(min((distance_to_obstacle(a[:, 1:3], ob).min() for ob in sc.obstacles),
                                 default=math.inf)),
    }


def held(r: dict[str, Any]) -> bool:
    """Arrived and held within WITHIN_M to the end, the point never given up, nothing touched."""
    return (r["reason"] == "time_limit" and r["arrived_s"] is not None and r["circling_s"] is None
            and r["max_off_m"] <= WITHIN_M)


def summarise(results: list[dict[str, Any]]) -> dict[str, tuple[int, int, float, float]]:
    """(held, cases, Wilson low, high) over all the cases with a current, and split at STRONG_M_S."""
    def share(rs: list[dict[str, Any]]) -> tuple[int, int, float, float]:
        k = sum(1 for r in rs if held(r))
        lo, hi = wilson(k, len(rs))
        return k, len(rs), lo, hi

    # the plant family's buoyancy errors make the hold give the point up for the depth by design: not counted
    current = [r for r in results if r["current_m_s"] > 0.0 and not r["case"].startswith("plant")]
    return {"all": share(current), "strong": share([r for r in current if r["current_m_s"] >= STRONG_M_S]),
            "weak": share([r for r in current if r["current_m_s"] < STRONG_M_S])}


def _line(r: dict[str, Any]) -> str:
    if r["reason"] != "time_limit":
        what = f"TOUCHED ({r['reason']})"
    elif r["circling_s"] is not None:
        what = f"circling from {r['circling_s']:.0f} s (the depth)"
    elif r["arrived_s"] is None:
        what = "never arrived"
    else:
        what = f"arrived {r['arrived_s']:.0f} s, within {r['max_off_m']:.2f} m"
    return (f"{r['case']:14s} current {r['current_m_s']:.2f} m/s  depth err {r['depth_err_m']:.2f} m  "
            f"clearance {r['clearance_m']:5.1f} m  {what}")


def _run(args: tuple[str, tuple[float, float], float, float]) -> dict[str, Any]:
    return fly(*args)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--variations", type=int, default=6)
    ap.add_argument("--plant-variations", type=int, default=0)
    ap.add_argument("--still", action="store_true")
    ap.add_argument("--default", action="store_true", help="also the default scenario (0.2 m/s current)")
    ap.add_argument("--point", default="-50,30", help="north,east (m) about the navigation origin")
    ap.add_argument("--depth", type=float, default=5.0)
    ap.add_argument("--time-limit", type=float, default=900.0)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    n, e = (float(v) for v in a.point.split(","))
    seeds = [int(s) for s in a.seeds.split(",") if s]
    cases = [f"{s}#{i}" for s in seeds for i in range(a.variations)]
    cases += [f"plant{s}#{i}" for s in seeds for i in range(a.plant_variations)]
    cases += ["still"] if a.still else []
    cases += ["default"] if a.default else []
    work = [(c, (n, e), a.depth, a.time_limit) for c in cases]
    with Pool(max(1, a.jobs)) as pool:
        results = pool.map(_run, work, chunksize=1)
    for r in results:
        print(_line(r))
    plant = [r for r in results if r["case"].startswith("plant")]
    if plant:
        circling = sum(1 for r in plant if r["reason"] == "time_limit" and r["circling_s"] is not None)
        touched = sum(1 for r in plant if r["reason"] != "time_limit")
        print(f"plant family: {circling}/{len(plant)} gave the point up for the depth and circled, "
              f"{touched} touched something")
    for name, (k, m, lo, hi) in summarise(results).items():
        if m:
            print(f"{name:6s} currents: {k}/{m} within {WITHIN_M:.0f} m, "
                  f"Wilson 95 % [{100 * lo:.1f}, {100 * hi:.1f}] %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
