"""Cost of one simulation step of the SITL environment (sitl.ocean, sitl.lbl, sitl.sensors, sitl.dock,
sitl.judge) over the default scenario, per component and all together.

    python -m benchmarks.sitl_env [--json out/sitl_env.json] [--steps N] [--repeats 3]

The vehicle flies a plausible approach, precomputed before timing: from the scenario's start at 1.5 m/s
along a rounded path between the obstacles (its centre passes at least 7 m from them) to the valley 64.5 m
in front of the dock, then down the dock's axis, following the true (wandering) dock, into the entrance
(the judge decides "docked" at the end); depth from 8 m to the dock's 10 m, small roll and pitch
oscillations. Every step calls, as the simulator loop does:

    st = dock.update(t, pos); lbl.set_beacon_positions(st.beacons_ned); lbl.update(t, pos)
    sensors.update(t, x); current.update(t); judge.update(t, x, st.pose)

Per-component figures time each call alone (the "lbl" figure includes set_beacon_positions); "all" is a
second pass over the same trajectory (fresh, identically seeded components) timing the whole step with one
pair of clock reads. Medians over the steps (the typical step: no ping, no report), means (every event
included) and 99th percentiles, in microseconds, with the clock's own cost subtracted; the best median of
`repeats` passes. env_rtf = step / median "all" (the environment alone; the C 6-DOF step adds ~2 us).
"""
from __future__ import annotations

import argparse
import gc
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.common import finish
from configs.scenario import Scenario, load_scenario
from geometry.angles import wrap_pi
from geometry.frames import dock_to_ned

COMPONENTS = ("dock", "lbl", "sensors", "current", "judge")
WAYPOINTS = ((15.0, 100.0), (85.0, 200.0))  # between the start and the valley, >= 10 m clear of the obstacles
SPEED_M_S = 1.5


def _chaikin(pts: np.ndarray, n: int) -> np.ndarray:
    for _ in range(n):
        q = 0.75 * pts[:-1] + 0.25 * pts[1:]
        r = 0.25 * pts[:-1] + 0.75 * pts[1:]
        mid = np.empty((2 * len(q), 2))
        mid[0::2], mid[1::2] = q, r
        pts = np.vstack([pts[:1], mid, pts[-1:]])
    return pts


def trajectory(scenario: Scenario) -> list[np.ndarray]:
    """Truth states (17,) at every step of the approach, until the bow is 1 m past the entrance."""
    from sitl.dock import DockPlatform
    from sitl.vehicle.kinematics import rotation_body_to_ned

    dt = scenario.run.step_s
    half = 0.5 * scenario.vehicle.length_m
    d = scenario.dock
    h0 = d.axis_heading_rad
    mean = d.mean_position_ned
    valley = dock_to_ned([-64.5, 0.0, 0.0], mean, h0)[:2]
    start = scenario.vehicle.position_ned[:2]
    axis = np.array([math.cos(h0), math.sin(h0)])
    # rounded corners (Chaikin); the last 30 m run straight along the mean axis through the valley
    path = _chaikin(np.array([start, *WAYPOINTS, valley - 25.0 * axis, valley, valley + 5.0 * axis]), 5)
    seg = np.hypot(*np.diff(path, axis=0).T)
    s_path = np.r_[0.0, np.cumsum(seg)]
    s_valley = s_path[-1] - 5.0
    dock = DockPlatform(d, scenario.rng("dock"))  # the same wander as the benchmarked dock (a pure function of t)
    bows: list[np.ndarray] = []
    heads: list[float] = []
    k = 0
    while True:
        t = k * dt
        s = SPEED_M_S * t
        depth = 8.0 + (d.depth_m - 8.0) * min(1.0, s / 100.0)
        if s <= s_valley:
            cg = np.array([np.interp(s, s_path, path[:, 0]), np.interp(s, s_path, path[:, 1])])
            ahead = np.array([np.interp(s + 1.0, s_path, path[:, 0]), np.interp(s + 1.0, s_path, path[:, 1])])
            psi = math.atan2(ahead[1] - cg[1], ahead[0] - cg[0])
            bow = np.array([*(cg + half * np.array([math.cos(psi), math.sin(psi)])), depth])
        else:
            # down the axis: blend from the mean axis to the true (wandering) one over the first 30 m
            x_d = -64.5 + half + (s - s_valley)
            w = min(1.0, (s - s_valley) / 30.0)
            w = w * w * (3.0 - 2.0 * w)
            pose = dock.pose(t)
            on_mean = dock_to_ned([x_d, 0.0, 0.0], mean, h0)
            on_true = pose.to_ned([x_d, 0.0, 0.0])
            bow = (1.0 - w) * on_mean + w * on_true
            bow[2] = depth
            dh = wrap_pi(pose.heading_rad - h0)
            psi = h0 + w * dh
            if x_d > 1.0:
                break
        bows.append(bow)
        heads.append(psi)
        k += 1
    bows_a = np.array(bows)
    heads_a = np.unwrap(np.array(heads))
    n = len(bows_a)
    ts = np.arange(n) * dt
    roll = math.radians(2.0) * np.sin(2.0 * math.pi * ts / 7.0)
    pitch = math.radians(1.0) * np.sin(2.0 * math.pi * ts / 11.0)
    states = []
    for i in range(n):
        cp, sp, ct, st = math.cos(heads_a[i]), math.sin(heads_a[i]), math.cos(pitch[i]), math.sin(pitch[i])
        pos = bows_a[i] - half * np.array([cp * ct, sp * ct, -st])
        states.append(pos)
    pos_a = np.array(states)
    vel = np.gradient(pos_a, dt, axis=0)
    rates = np.gradient(np.c_[roll, pitch, heads_a], dt, axis=0)
    out = []
    for i in range(n):
        x = np.zeros(17)
        rot = rotation_body_to_ned(roll[i], pitch[i], heads_a[i])
        x[0:3] = rot.T @ vel[i]
        x[3:6] = rates[i]  # Euler rates stand in for body rates (small angles)
        x[6:9] = pos_a[i]
        x[9:12] = [roll[i], pitch[i], wrap_pi(heads_a[i])]
        out.append(x)
    return out


def _components(scenario: Scenario):
    from sitl.dock import DockPlatform
    from sitl.judge import DockingJudge
    from sitl.lbl import LblNetwork
    from sitl.ocean import OceanCurrent
    from sitl.sensors import SensorSuite

    s = scenario
    return (DockPlatform.from_scenario(s), LblNetwork.from_scenario(s), SensorSuite.from_scenario(s),
            OceanCurrent.from_scenario(s), DockingJudge.from_scenario(s))


def _clock_ns() -> int:
    clk = time.perf_counter_ns
    samples = []
    for _ in range(20000):
        a = clk()
        b = clk()
        samples.append(b - a)
    return int(statistics.median(samples))


def _pass_components(scenario, xs, dt):
    dock, lbl, sens, cur, judge = _components(scenario)
    clk = time.perf_counter_ns
    n = len(xs)
    rec = {c: [0] * n for c in COMPONENTS}
    r_dock, r_lbl, r_sens, r_cur, r_judge = (rec[c] for c in COMPONENTS)
    result = None
    for k, x in enumerate(xs):
        t = k * dt
        pos = x[6:9]
        t0 = clk()
        st = dock.update(t, pos)
        t1 = clk()
        lbl.set_beacon_positions(st.beacons_ned)
        lbl.update(t, pos)
        t2 = clk()
        sens.update(t, x)
        t3 = clk()
        cur.update(t)
        t4 = clk()
        res = judge.update(t, x, st.pose)
        t5 = clk()
        r_dock[k], r_lbl[k], r_sens[k], r_cur[k], r_judge[k] = t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4
        if res is not None and result is None:
            result = (k, res)
    return rec, result, lbl.pings


def _pass_all(scenario, xs, dt):
    dock, lbl, sens, cur, judge = _components(scenario)
    clk = time.perf_counter_ns
    rec = [0] * len(xs)
    for k, x in enumerate(xs):
        t = k * dt
        pos = x[6:9]
        t0 = clk()
        st = dock.update(t, pos)
        lbl.set_beacon_positions(st.beacons_ned)
        lbl.update(t, pos)
        sens.update(t, x)
        cur.update(t)
        judge.update(t, x, st.pose)
        rec[k] = clk() - t0
    return rec


def _stats(ns: list[int], clock_ns: int) -> dict:
    a = np.maximum(np.array(ns, dtype=float) - clock_ns, 0.0) * 1e-3
    return {"median_us": float(np.median(a)), "mean_us": float(a.mean()), "p99_us": float(np.percentile(a, 99)),
            "max_us": float(a.max())}


def measure(steps: int | None = None, repeats: int = 3, scenario: Scenario | None = None) -> dict:
    """Per-step cost (us) of each environment component and of all together over the default scenario's
    approach (the first `steps` steps of it when given). Best median of `repeats` passes per figure."""
    if steps is not None and steps < 1:
        raise ValueError("steps must be >= 1")
    if repeats < 1:
        raise ValueError("repeats must be >= 1")
    scenario = scenario if scenario is not None else load_scenario()
    dt = scenario.run.step_s
    xs = trajectory(scenario)
    if steps is not None:
        xs = xs[:steps]
    clock_ns = _clock_ns()
    best: dict[str, dict] = {}
    judged = None
    pings = 0
    gc_was = gc.isenabled()
    try:
        for _ in range(repeats):
            gc.collect()
            rec, judged, pings = _pass_components(scenario, xs, dt)
            rec["all"] = _pass_all(scenario, xs, dt)
            for name, ns in rec.items():
                s = _stats(ns, clock_ns)
                if name not in best or s["median_us"] < best[name]["median_us"]:
                    best[name] = s
    finally:
        if gc_was:
            gc.enable()
    med_all = best["all"]["median_us"]
    return {
        "scenario": scenario.path,
        "step_s": dt,
        "steps": len(xs),
        "simulated_s": len(xs) * dt,
        "repeats": repeats,
        "clock_overhead_ns": clock_ns,
        "lbl_pings": pings,
        "judge": None if judged is None else {"step": judged[0], "reason": judged[1].reason,
                                              "time_s": judged[1].time_s},
        "components": best,
        "all_median_us": med_all,
        "all_mean_us": best["all"]["mean_us"],
        "env_rtf_median": dt / (med_all * 1e-6) if med_all > 0 else math.inf,
        "env_rtf_mean": dt / (best["all"]["mean_us"] * 1e-6) if best["all"]["mean_us"] > 0 else math.inf,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, help="write the figures here")
    ap.add_argument("--steps", type=int, default=None, help="time only the first N steps of the approach")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    r = measure(steps=args.steps, repeats=args.repeats)
    j = r["judge"]
    judged = "undecided" if j is None else f"{j['reason']} at {j['time_s']:.2f} s"
    print(f"SITL environment step, {r['steps']} steps ({r['simulated_s']:.0f} s simulated, {r['lbl_pings']} LBL pings,"
          f" judge: {judged}), best of {r['repeats']}")
    print(f"{'component':10s} {'median us':>10s} {'mean us':>9s} {'p99 us':>9s} {'max us':>9s}")
    for name in (*COMPONENTS, "all"):
        s = r["components"][name]
        print(f"{name:10s} {s['median_us']:10.2f} {s['mean_us']:9.2f} {s['p99_us']:9.2f} {s['max_us']:9.1f}")
    print(f"env_rtf {r['env_rtf_median']:.0f} at the median step, {r['env_rtf_mean']:.0f} on the mean"
          f" (dt = {r['step_s']} s; clock overhead {r['clock_overhead_ns']} ns subtracted)")
    return finish(args.json, r)


if __name__ == "__main__":
    sys.exit(main())
