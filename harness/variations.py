"""Seeded variations of a scenario for robustness sweeps: `vary_scenario(base, sweep_seed, index, ranges)`.

Pure and deterministic: the same (base, sweep_seed, index, ranges) always gives the same Scenario. Each varied
quantity has its own numpy Generator from SeedSequence((sweep_seed, index), spawn_key=crc32(name)), so widening
one range never changes another quantity's draw. What varies (ranges: configs/scenarios/sweep.toml):

- start: position uniform over a disc around the base start, heading base +- a bound; drawn again while the
  start is closer than min_clearance_m to an obstacle (or on the dock);
- current: speed uniform in an interval, direction base +- a bound; when the base dock weathervanes (its axis
  is the loader's default, into the mean current) and dock_weathervanes is set, the dock's mean axis turns
  with the current, its moored nodes (and their LBL transponders) with it, as load_scenario would place them;
  drawn again while an obstacle comes within approach_clearance_m of the final approach corridor;
- LBL: range noise sigma, outlier and dropout rates, each uniform in its interval;
- the dock's motion: drift bound, heading wander bound and wander time scale, each the base's times a factor;
- optionally ([current] cross_m_s) a current across a dock whose axis stays put: the cross component's size
  uniform in an interval, on either side, the rest against the entrance;
- optionally ([plant]) the simulated vehicle's deviations from its file: a factor per derivative group, the
  surge drag, the net buoyancy and the four fin offsets (configs.scenario.PlantConfig);
- optionally ([acoustics]) USBL dropouts, outliers and latency, lost dock reports and the share of LBL outliers
  that are surface or floor reflections;
- the run seed (every simulator random stream, among them the dock's wander sinusoids and all sensor noise).

The result passes the same geometry checks as load_scenario (the vehicle starts clear of every obstacle and
of the dock, no obstacle covers the dock's entrance).
"""
from __future__ import annotations

import math
import zlib
from dataclasses import replace
from typing import cast

import numpy as np

from configs.scenario import (
    PLANT_GROUPS,
    BeaconConfig,
    DockConfig,
    LblConfig,
    PlantConfig,
    Scenario,
)
from configs.sweep import AcousticRanges, PlantRanges, SweepRanges, load_sweep
from geometry.angles import wrap_pi
from geometry.frames import dock_to_ned, ned_to_dock
from sitl.vehicle.turning import cached_hard_turn_track

__all__ = ["vary_scenario", "variation_rng"]

_TWO_PI = 2.0 * math.pi


def variation_rng(sweep_seed: int, index: int, name: str) -> np.random.Generator:
    """The random stream of one varied quantity of variation `index` of sweep `sweep_seed`."""
    return np.random.default_rng(np.random.SeedSequence([int(sweep_seed), int(index)],
                                                        spawn_key=(zlib.crc32(name.encode()),)))




def _uniform(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    lo, hi = lo_hi
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)


def _turn_ok(base: Scenario, north: float, east: float, heading: float, r: SweepRanges) -> bool:
    """A hard turn from this start (sitl.vehicle.turning), to one side or the other, keeps the hull
    turn_margin_m from every obstacle."""
    if not math.isfinite(r.start_turn_margin_m) or not base.obstacles:
        return True
    v = base.vehicle
    track = cached_hard_turn_track(v.file, v.speed_m_s, r.start_reaction_s)
    need = r.start_turn_margin_m + v.length_m / 2.0 + base.judge.hull_radius_m
    c, s = math.cos(heading), math.sin(heading)
    for side in (1.0, -1.0):
        xs, ys = track[:, 0], side * track[:, 1]
        pts = np.column_stack([north + c * xs - s * ys, east + s * xs + c * ys])
        if all(min(ob.distance(q) for q in pts[::4]) >= need for ob in base.obstacles):
            return True
    return False


def _start_ok(base: Scenario, north: float, east: float, dock_pos: np.ndarray, dock_heading: float,
              clearance: float) -> bool:
    p = (north, east)
    half = base.vehicle.length_m / 2.0
    if any(ob.distance(p) < max(clearance, half + base.judge.hull_radius_m) for ob in base.obstacles):
        return False
    d = ned_to_dock([north, east, base.vehicle.depth_m], dock_pos, dock_heading)
    return bool(math.hypot(d[0], d[1]) >= base.vehicle.length_m + base.judge.platform_length_m)


def _approach_ok(base: Scenario, dock_heading: float, length_m: float, clearance_m: float) -> bool:
    mouth = base.dock.mean_position_ned
    length = max(length_m, 2.0 * base.vehicle.length_m)
    ahead = dock_to_ned([-length, 0.0, 0.0], mouth, dock_heading)
    near = dock_to_ned([-2.0 * base.vehicle.length_m, 0.0, 0.0], mouth, dock_heading)
    return all(ob.segment_distance(ahead, mouth) >= clearance_m and
               ob.segment_distance(near, mouth) >= base.judge.platform_width_m for ob in base.obstacles)


def vary_scenario(base: Scenario, sweep_seed: int, index: int, ranges: SweepRanges | None = None) -> Scenario:
    """Variation `index` of sweep `sweep_seed` of the base scenario (ranges: the loaded sweep.toml by default).
    ValueError for a negative seed or index, or when no valid start or current is found in max_draws draws."""
    for name, value in (("sweep_seed", sweep_seed), ("index", index)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"vary_scenario: {name} must be an integer >= 0, got {value!r}")
    r = ranges if ranges is not None else load_sweep()

    def rng(name: str) -> np.random.Generator:
        return variation_rng(sweep_seed, index, name)

    # current, and with it the dock's mean axis when the dock weathervanes
    cur = base.current
    dk = base.dock
    weathervanes = r.dock_weathervanes and abs(wrap_pi(dk.axis_heading_rad - (cur.direction_rad + math.pi))) < 1e-9
    g = rng("current")
    for _ in range(r.max_draws):
        speed = _uniform(g, r.current_speed_m_s)
        if r.current_cross_m_s is not None:  # across an axis that stays put, the rest against the entrance
            cross = _uniform(g, r.current_cross_m_s) * (1.0 if g.uniform() < 0.5 else -1.0)
            axis = dk.axis_heading_rad
            direction = wrap_pi(axis + math.pi + math.asin(cross / speed))
        else:
            direction = wrap_pi(cur.direction_rad + float(g.uniform(-1.0, 1.0)) * r.current_direction_rad)
            axis = wrap_pi(direction + math.pi) if weathervanes else dk.axis_heading_rad
        if _approach_ok(base, axis, r.approach_length_m, r.approach_clearance_m):
            break
    else:
        raise ValueError(f"vary_scenario: no current direction in {r.max_draws} draws keeps the dock's approach "
                         f"{r.approach_clearance_m} m clear of the obstacles ({r.path})")
    current = replace(cur, speed_m_s=speed, direction_rad=direction)

    g = rng("dock")
    dock = replace(dk, axis_heading_rad=axis,
                   drift_m=dk.drift_m * _uniform(g, r.dock_drift_scale),
                   yaw_rad=min(math.pi / 2.0, dk.yaw_rad * _uniform(g, r.dock_yaw_scale)),
                   wander_time_s=dk.wander_time_s * _uniform(g, r.dock_wander_time_scale))

    # LBL: the transponders on the dock's nodes sit where the (possibly turned) layout puts them
    g = rng("lbl")
    nodes = dock.node_positions_ned()
    beacons = tuple(BeaconConfig(b.id, cast("tuple[float, float, float]", tuple(float(x) for x in nodes[b.id])),
                                 True) if b.on_dock else b
                    for b in base.lbl.beacons)
    lbl = replace(base.lbl, beacons=beacons, range_sigma_m=_uniform(g, r.lbl_range_sigma_m),
                  outlier_rate=_uniform(g, r.lbl_outlier_rate), dropout_rate=_uniform(g, r.lbl_dropout_rate))

    # start pose
    v = base.vehicle
    g = rng("start")
    for _ in range(r.max_draws):
        rad = r.start_radius_m * math.sqrt(float(g.uniform()))
        ang = float(g.uniform(0.0, _TWO_PI))
        north, east = v.north_m + rad * math.cos(ang), v.east_m + rad * math.sin(ang)
        heading = wrap_pi(v.heading_rad + float(g.uniform(-1.0, 1.0)) * r.start_heading_rad)
        if (_start_ok(base, north, east, dock.mean_position_ned, dock.axis_heading_rad, r.start_min_clearance_m)
                and _turn_ok(base, north, east, heading, r)):
            break
    else:
        raise ValueError(f"vary_scenario: no start within {r.start_radius_m} m of the base start is "
                         f"{r.start_min_clearance_m} m clear of the obstacles in {r.max_draws} draws ({r.path})")
    vehicle = replace(v, north_m=north, east_m=east, heading_rad=heading)

    plant = base.plant if r.plant is None else _plant(rng("plant"), r.plant, base.vehicle.config.weight_n)
    if r.acoustics is not None:
        dock, lbl = _acoustics(rng("acoustics"), r.acoustics, dock, lbl)

    seed = int(rng("run").integers(0, 2**31 - 1))
    return replace(base, run=replace(base.run, seed=seed), vehicle=vehicle, current=current, lbl=lbl, dock=dock,
                   plant=plant)


def _plant(g: np.random.Generator, r: PlantRanges, weight_n: float) -> PlantConfig:
    groups = {name: _uniform(g, r.group_scale) for name in PLANT_GROUPS}
    drag = _uniform(g, r.surge_drag_scale)
    net = _uniform(g, r.net_buoyancy_frac) * weight_n
    offsets = tuple(float(x) * r.fin_offset_rad for x in g.uniform(-1.0, 1.0, 4))
    return PlantConfig.from_groups(groups, surge_drag_scale=drag, net_buoyancy_n=net,
                                   fin_offset_rad=offsets)  # type: ignore[arg-type]


def _acoustics(g: np.random.Generator, r: AcousticRanges, dock: DockConfig,
               lbl: LblConfig) -> tuple[DockConfig, LblConfig]:
    usbl = replace(dock.usbl, dropout_rate=_uniform(g, r.usbl_dropout_rate),
                   outlier_rate=_uniform(g, r.usbl_outlier_rate), latency_s=_uniform(g, r.usbl_latency_s))
    dock = replace(dock, usbl=usbl, report_loss_rate=_uniform(g, r.report_loss_rate))
    return dock, replace(lbl, multipath_share=_uniform(g, r.lbl_multipath_share))
