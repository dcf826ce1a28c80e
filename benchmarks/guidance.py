"""Guidance figures of the paper (section V, Figs. 4-8), sized to the 5.3 m NPS AUV:

- Fig. 4: grid potential-field homing around three and four obstacles from several starts;
- Fig. 5: level sets of the average vector field with three and four nodes;
- Fig. 6: the three stages of docking (field sum, centre valley, final docking);
- Fig. 7: the switching-weight trajectory, (0.8, 0.8, 0.5) then (1, 1, 1.3) at the docking node;
- Fig. 8: LoS following of the constant-weight and the switching-weight trajectory, flown in closed loop on the
  6-DOF model with SDRE-HOSMC heading and depth control at 50 Hz in a 0.2 m/s cross current.

    python -m benchmarks.guidance --json out/guidance.json --plots out/plots
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from benchmarks.common import finish
from benchmarks.flight import flight_metrics, fly_path
from configs.control import load_control
from configs.docking import DockingConfig, load_docking
from configs.homing import HomingConfig, load_homing
from configs.los import load_los
from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml
from configs.vehicle import load_vehicle
from geometry.planar import Circle, Polygon
from guidance.homing import HomingPlan, PotentialParams, Workspace, navigation_function, plan_home
from guidance.los import LosParams
from guidance.vector_field import (
    DockingPath,
    WeightSchedule,
    constant_schedule,
    decimate,
    field,
    field_minimum,
    generate_docking_path,
    level_set_grid,
    transform_nodes,
    weiszfeld,
)

SCENE = CONFIG_DIR / "benchmarks" / "guidance.toml"


@dataclass(frozen=True)
class Scene:
    workspace_m: tuple[float, float, float, float]
    goal: tuple[float, float]
    starts: list[tuple[float, float]]
    obstacles: dict[str, tuple]
    boxed_goal: tuple[float, float]
    boxed: tuple
    nodes3: np.ndarray
    nodes4: np.ndarray
    dock_index: int
    dock_heading_rad: float
    dock_starts: list[tuple[float, float, float]]
    replan_drift_m: float
    replan_yaw_rad: float
    replan_seed: int
    flight_start: tuple[float, float, float]
    depth_m: float
    rpm: float
    current_ned: np.ndarray
    control_rate_hz: float
    sim_dt_s: float
    replan_calls: int


def _obstacles(t: Table) -> tuple:
    circles = t.rows("circles", 3, default=[])
    polys = t.polygons("polygons", default=[])
    t.finish()
    for i, c in enumerate(circles):
        if c[2] <= 0:
            raise ConfigError(t.path, f"{t.key('circles')}[{i}]", "radius must be > 0")
    return tuple(Circle((c[0], c[1]), c[2]) for c in circles) + tuple(
        Polygon(tuple((v[0], v[1]) for v in p)) for p in polys)


def load_scene(path: Path | str = SCENE) -> Scene:
    """Read and validate the benchmark's scenes; misspelt or out-of-range entries raise ConfigError."""
    root = Table(read_toml(path), path)
    hom, dock, fl = root.table("homing"), root.table("docking"), root.table("flight")
    boxed = hom.table("boxed")
    three, four = hom.table("three"), hom.table("four")
    scene = Scene(
        workspace_m=cast("tuple[float, float, float, float]", tuple(hom.vector("workspace_m", 4))),
        goal=cast("tuple[float, float]", tuple(hom.vector("goal_m", 2))),
        starts=[cast("tuple[float, float]", tuple(p)) for p in hom.rows("starts_m", 2)],
        obstacles={},
        boxed_goal=cast("tuple[float, float]", tuple(boxed.vector("goal_m", 2))),
        boxed=_obstacles(boxed),
        nodes3=np.array(dock.rows("nodes3_m", 2)),
        nodes4=np.array(dock.rows("nodes4_m", 2)),
        dock_index=dock.integer("dock_index", 0, 15),
        dock_heading_rad=math.radians(dock.number("dock_heading_deg", -180.0, 180.0)),
        dock_starts=[(x, y, math.radians(h)) for x, y, h in dock.rows("starts", 3)],
        replan_drift_m=dock.number("replan_drift_m", 0.0, 100.0),
        replan_yaw_rad=math.radians(dock.number("replan_yaw_deg", 0.0, 90.0)),
        replan_seed=dock.integer("replan_seed", 0, 2**31 - 1),
        flight_start=(lambda s: (s[0], s[1], math.radians(s[2])))(fl.vector("start", 3)),
        depth_m=fl.number("depth_m", 0.0, 500.0),
        rpm=fl.number("propeller_rpm", 100.0, 1500.0),
        current_ned=np.array(fl.vector("current_ned_m_s", 3, -3.0, 3.0)),
        control_rate_hz=fl.number("control_rate_hz", 10.0, 200.0),
        sim_dt_s=fl.number("sim_dt_s", 1e-3, 0.1),
        replan_calls=fl.integer("replan_calls", 1, 100000),
    )
    scene.obstacles.update({"three": _obstacles(three), "four": _obstacles(four)})
    for t in (hom, dock, fl, root):
        t.finish()
    return scene


# -- homing (Fig. 4) ------------------------------------------------------------------------------------
def homing_section(scene: Scene, cfg: HomingConfig) -> tuple[dict, dict]:
    ws = Workspace(*scene.workspace_m, cfg.resolution_m)
    params = PotentialParams(**cfg.potential_kwargs())
    plans: dict[str, list[HomingPlan]] = {}
    times, clearances, reached, cases = [], [], 0, []
    for name, obs in scene.obstacles.items():
        plans[name] = []
        for s in scene.starts:
            t0 = time.perf_counter()
            plan = plan_home(s, scene.goal, obs, ws, cfg.safety_radius_m, params)
            ms = (time.perf_counter() - t0) * 1e3
            plans[name].append(plan)
            end_err = float(np.hypot(*(plan.waypoints[-1] - scene.goal))) if plan.found else math.inf
            ok = plan.found and end_err <= cfg.resolution_m
            reached += ok
            times.append(ms)
            clearances.append(plan.min_clearance_m)
            cases.append({"scene": name, "start": list(s), "found": plan.found, "goal_err_m": end_err,
                          "waypoints": len(plan.waypoints), "length_m": plan.length_m,
                          "min_clearance_m": plan.min_clearance_m, "plan_ms": ms})
    t0 = time.perf_counter()
    boxed = plan_home(scene.starts[0], scene.boxed_goal, scene.boxed, ws, cfg.safety_radius_m, params)
    boxed_ms = (time.perf_counter() - t0) * 1e3
    out = {
        "cases": len(cases),
        "reached": reached,
        "min_clearance_m": float(min(clearances)),
        "safety_radius_m": cfg.safety_radius_m,
        "max_plan_ms": float(max(times)),
        "no_path_detected": not boxed.found,
        "no_path_reason": boxed.reason,
        "no_path_ms": boxed_ms,
        "per_case": cases,
    }
    return out, {"plans": plans, "ws": ws, "params": params, "cfg": cfg}


# -- vector field (Figs. 5-7) -------------------------------------------------------------------------
def schedule_of(cfg: DockingConfig) -> WeightSchedule:
    return WeightSchedule(**cfg.schedule_args())


def docking_path(scene: Scene, cfg: DockingConfig, schedule: WeightSchedule, start, speed_m_s: float,
                 nodes: np.ndarray | None = None) -> DockingPath:
    return generate_docking_path((start[0], start[1]), start[2], scene.nodes3 if nodes is None else nodes, schedule,
                                 scene.dock_index, scene.dock_heading_rad, speed_m_s, cfg.step_s, cfg.turn_radius_m,
                                 cfg.max_time_s, cfg.arrive_radius_m, capture_radius_m=cfg.capture_radius_m)


def vector_field_section(scene: Scene, cfg: DockingConfig, speed_m_s: float) -> tuple[dict, dict]:
    n = len(scene.nodes3)
    equal = np.ones(n)
    eq_err = float(np.hypot(*(field_minimum(scene.nodes3, equal) - weiszfeld(scene.nodes3, equal))))
    eq4 = np.ones(len(scene.nodes4))
    eq4_err = float(np.hypot(*(field_minimum(scene.nodes4, eq4) - weiszfeld(scene.nodes4, eq4))))
    second_min = field_minimum(scene.nodes3, np.array(cfg.second_weights))
    to_dock = float(np.hypot(*(second_min - scene.nodes3[scene.dock_index])))
    sched = schedule_of(cfg)
    paths = [docking_path(scene, cfg, sched, s, speed_m_s=speed_m_s) for s in scene.dock_starts]
    head_errs = [abs(math.degrees(p.final_heading_err_rad)) for p in paths]
    # replanning with moving nodes: the dock drifts and yaws, replan from a pose part-way
    rng = np.random.default_rng(scene.replan_seed)
    base = paths[0]
    replan_ms = []
    for _ in range(scene.replan_calls):
        i = int(rng.integers(0, max(1, len(base.points) // 2)))
        moved = transform_nodes(scene.nodes3, *cast("tuple[float, float]",  # two draws: (dx, dy)
                                                    rng.uniform(-scene.replan_drift_m, scene.replan_drift_m, 2)),
                                rng.uniform(-scene.replan_yaw_rad, scene.replan_yaw_rad))
        t0 = time.perf_counter()
        generate_docking_path(base.points[i], base.headings[i], moved, sched, scene.dock_index,
                              scene.dock_heading_rad, speed_m_s, cfg.step_s, cfg.turn_radius_m, cfg.max_time_s,
                              cfg.arrive_radius_m, capture_radius_m=cfg.capture_radius_m)
        replan_ms.append((time.perf_counter() - t0) * 1e3)
    out = {
        "equal_weights_minimum_err_m": eq_err,
        "equal_weights_minimum_err_4_nodes_m": eq4_err,
        "first_set_minimum_m": field_minimum(scene.nodes3, np.array(cfg.first_weights)).tolist(),
        "second_set_minimum_to_dock_m": to_dock,
        "final_heading_err_deg": float(max(head_errs)),
        "final_heading_err_per_start_deg": head_errs,
        "reached": [bool(p.reached) for p in paths],
        "replan_ms_median": float(np.median(replan_ms)),
        "replan_ms_max": float(np.max(replan_ms)),
    }
    return out, {"paths": paths, "schedule": sched}


# -- LoS flights (Fig. 8) -------------------------------------------------------------------------------
def los_section(scene: Scene, cfg: DockingConfig, vehicle, control, los: LosParams) -> tuple[dict, dict]:
    speed = vehicle.prop_advance_k_m * scene.rpm * 2 * math.pi / 60
    dock = scene.nodes3[scene.dock_index]
    out, flights = {}, {}
    for name, sched in (("constant", constant_schedule(tuple(cfg.second_weights))), ("switching", schedule_of(cfg))):
        path = docking_path(scene, cfg, sched, scene.flight_start, speed_m_s=speed)
        wps = decimate(path.points, cfg.waypoint_spacing_m)
        f = fly_path(wps, scene.flight_start[2], scene.depth_m, vehicle, control, los, scene.current_ned,
                     rpm=scene.rpm, control_rate_hz=scene.control_rate_hz, sim_dt_s=scene.sim_dt_s)
        m = flight_metrics(f, dock, scene.dock_heading_rad)
        m["planned_final_heading_err_deg"] = abs(math.degrees(path.final_heading_err_rad))
        out[name] = m
        flights[name] = (path, wps, f)
    return out, flights


# -- plots ------------------------------------------------------------------------------------------------
def _draw_obstacles(ax, obstacles, color="0.4"):
    import matplotlib.patches as mp

    for ob in obstacles:
        if isinstance(ob, Circle):
            ax.add_patch(mp.Circle((ob.center[1], ob.center[0]), ob.radius_m, color=color, alpha=0.6))
        else:
            ax.add_patch(mp.Polygon([(v[1], v[0]) for v in ob.vertices], color=color, alpha=0.6))


def plot_all(scene: Scene, hom: dict, vf: dict, fl: dict, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    files: list[str] = []

    def save(fig, name):
        fig.tight_layout()
        files.append(str(out / name))
        fig.savefig(files[-1], dpi=110)
        plt.close(fig)

    # plots use east to the right and north up: (y, x)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, (name, label) in zip(axes, (("three", "(a) three obstacles"), ("four", "(b) four obstacles"))):
        obs = scene.obstacles[name]
        nf1, _, xc, yc = navigation_function(scene.goal, obs, hom["ws"], hom["cfg"].safety_radius_m, hom["params"])
        finite = np.where(np.isfinite(nf1), nf1, np.nan)
        ax.contour(yc, xc, finite.T, levels=25, linewidths=0.4, cmap="viridis")  # nf1 is (east, north)
        _draw_obstacles(ax, obs)
        for plan, s in zip(hom["plans"][name], scene.starts):
            ax.plot(plan.waypoints[:, 1], plan.waypoints[:, 0], "-", lw=1.5)
            ax.plot(s[1], s[0], "o", mfc="none", mec="k")
        ax.plot(scene.goal[1], scene.goal[0], "k+", ms=12, mew=2)
        ax.set_aspect("equal")
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.set_title(f"Fig. 4 {label}: potential-field homing")
    save(fig, "fig4_homing.png")

    lo, hi = scene.nodes4.min(axis=0), scene.nodes4.max(axis=0)
    pad = 0.3 * (hi - lo)
    xr, yr = (lo[0] - pad[0], hi[0] + pad[0]), (lo[1] - pad[1], hi[1] + pad[1])
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, nodes, label in zip(axes, (scene.nodes3, scene.nodes4), ("(a) three nodes", "(b) four nodes")):
        g = level_set_grid(nodes, np.ones(len(nodes)), xr, yr, 160)
        cs = ax.contour(g.y, g.x, g.q_norm, levels=20, linewidths=0.6, cmap="viridis")
        ax.clabel(cs, fontsize=6)
        ax.plot(nodes[:, 1], nodes[:, 0], "k.", ms=12)
        ax.set_aspect("equal")
        ax.set_title(f"Fig. 5 {label}: level sets of |Q|")
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
    save(fig, "fig5_level_sets.png")

    path = vf["paths"][0]
    sched = vf["schedule"]
    k_switch = path.switch_index or 0
    stages = [(0, k_switch, sched.first, "(a) field of all nodes, first weights"),
              (max(0, k_switch - 20), min(len(path.points), k_switch + 80), None, "(b) the centre valley, blending"),
              (k_switch, len(path.points), sched.second, "(c) final docking, second weights")]
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    allp = np.vstack([path.points, scene.nodes3])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    yy, xx = np.meshgrid(np.linspace(lo[1], hi[1], 25), np.linspace(lo[0], hi[0], 25))
    pts = np.column_stack([xx.ravel(), yy.ravel()])
    for ax, (i0, i1, w, label) in zip(axes, stages):
        q = field(pts, scene.nodes3, np.array(w if w is not None else sched.first))
        nq = np.linalg.norm(q, axis=1, keepdims=True) + 1e-12
        ax.quiver(pts[:, 1], pts[:, 0], q[:, 1] / nq[:, 0], q[:, 0] / nq[:, 0], color="0.6", scale=30)
        ax.plot(path.points[:, 1], path.points[:, 0], "-", color="0.8")
        ax.plot(path.points[i0:i1, 1], path.points[i0:i1, 0], "b-", lw=2)
        ax.plot(scene.nodes3[:, 1], scene.nodes3[:, 0], "k.", ms=12)
        ax.set_aspect("equal")
        ax.set_title(f"Fig. 6 {label}", fontsize=9)
    save(fig, "fig6_stages.png")

    fig, ax = plt.subplots(figsize=(7, 6))
    allp = np.vstack([p.points for p in vf["paths"]] + [scene.nodes3])
    lo, hi = allp.min(axis=0) - 20.0, allp.max(axis=0) + 20.0
    g = level_set_grid(scene.nodes3, np.array(sched.second), (lo[0], hi[0]), (lo[1], hi[1]), 120)
    ax.contour(g.y, g.x, g.u, levels=25, linewidths=0.4, cmap="viridis")
    for p in vf["paths"]:
        ax.plot(p.points[:, 1], p.points[:, 0], "-", lw=1.5)
        if p.switch_index is not None:
            ax.plot(p.points[p.switch_index, 1], p.points[p.switch_index, 0], "rx")
    ax.plot(scene.nodes3[:, 1], scene.nodes3[:, 0], "k.", ms=12)
    ax.set_aspect("equal")
    ax.set_title("Fig. 7: switching weights (0.8, 0.8, 0.5) -> (1, 1, 1.3); x: switch")
    save(fig, "fig7_switching.png")

    fig, axes = plt.subplots(1, 2, figsize=(12, 6))
    for ax, name in zip(axes, ("constant", "switching")):
        path, wps, f = fl[name]
        ax.plot(path.points[:, 1], path.points[:, 0], "k--", lw=1, label="planned")
        ax.plot(wps[:, 1], wps[:, 0], "k.", ms=3)
        ax.plot(f.xy[:, 1], f.xy[:, 0], "b-", lw=1.5, label="6-DOF, LoS + SDRE-HOSMC")
        ax.plot(scene.nodes3[:, 1], scene.nodes3[:, 0], "ro", ms=6)
        ax.set_aspect("equal")
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.legend(loc="best", fontsize=8)
        ax.set_title(f"Fig. 8 ({'a' if name == 'constant' else 'b'}) {name} weights, 0.2 m/s cross current")
    save(fig, "fig8_los.png")
    return files


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--plots", type=Path)
    ap.add_argument("--scene", type=Path, default=SCENE)
    args = ap.parse_args(argv)
    scene = load_scene(args.scene)
    vehicle, control = load_vehicle(), load_control()
    dcfg = load_docking()
    los = LosParams(**cast("dict[str, Any]", load_los()))  # load_los checks the names and types
    speed = vehicle.prop_advance_k_m * scene.rpm * 2 * math.pi / 60
    hom, hom_data = homing_section(scene, load_homing())
    print(f"homing   cases {hom['cases']} reached {hom['reached']}  min clearance {hom['min_clearance_m']:.2f} m "
          f"(safety {hom['safety_radius_m']:.1f})  max plan {hom['max_plan_ms']:.1f} ms  "
          f"boxed-in goal detected: {hom['no_path_detected']} ({hom['no_path_ms']:.1f} ms)")
    vf, vf_data = vector_field_section(scene, dcfg, speed)
    print(f"field    equal-weight minimum err {vf['equal_weights_minimum_err_m']:.2e} m  second-set minimum to dock "
          f"{vf['second_set_minimum_to_dock_m']:.2e} m  final heading err {vf['final_heading_err_deg']:.2f} deg  "
          f"replan median {vf['replan_ms_median']:.2f} ms")
    los_out, flights = los_section(scene, dcfg, vehicle, control, los)
    for name, m in los_out.items():
        print(f"los      {name:9s} xte rms {m['xte_rms_m']:.2f} m  max {m['xte_max_m']:.2f} m  final dist "
              f"{m['final_dist_to_dock_m']:.2f} m  final heading err {m['final_heading_err_deg']:.2f} deg  "
              f"({m['flight_time_s']:.0f} s flown)")
    result: dict[str, Any] = {"homing": hom, "vector_field": vf, "los": los_out}
    if args.plots:
        result["plots"] = plot_all(scene, hom_data, vf_data, flights, args.plots)
    return finish(args.json, result)


if __name__ == "__main__":
    sys.exit(main())
