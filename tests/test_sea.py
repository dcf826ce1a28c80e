"""A sea that is not the design model: the scenario's [plant] deviations, the fixed dock with a cross
current, USBL and dock-report faults, LBL multipath outliers, the sweep families (configs/scenarios/) and
the `extends` of scenario and sweep files."""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from benchmarks.docking import load_families, summarise, wilson
from configs.scenario import (
    PLANT_GROUPS,
    BeaconConfig,
    LblConfig,
    PlantConfig,
    component_rng,
    load_scenario,
)
from configs.schema import CONFIG_DIR, ConfigError
from configs.sweep import load_sweep
from harness.variations import vary_scenario
from sitl.dock import DockPlatform
from sitl.lbl import LblNetwork
from sitl.vehicle.dynamics import SixDofModel, still_water
from sitl.world import World

SCEN = CONFIG_DIR / "scenarios"


@pytest.fixture(scope="module")
def base():
    return load_scenario()


def _scenario_file(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(f'extends = "{SCEN / "dock.toml"}"\n{body}')
    return p


# ------------------------------------------------------------------------------------------------ plant


def test_plant_section_scales_groups_buoyancy_and_fins(tmp_path, base):
    p = _scenario_file(tmp_path, "[plant]\nrudder_scale = 0.8\nyaw_sway_scale = 1.2\nnet_buoyancy_n = 100.0\n"
                                 "surge_drag_scale = 1.1\nfin_offset_deg = [1.0, -0.5, 0.0, 0.0]\n"
                                 "[plant.derivatives]\nNr = 1.5\n")
    s = load_scenario(p)
    scale = dict(s.plant.derivative_scale)
    assert scale["Ydr"] == scale["Ndr"] == 0.8
    assert scale["Yv"] == 1.2 and scale["Nr"] == pytest.approx(1.8)  # group and single multiply
    assert set(scale) == set(PLANT_GROUPS["rudder_scale"]) | set(PLANT_GROUPS["yaw_sway_scale"])
    v = s.plant.apply(s.vehicle.config)
    nominal = base.vehicle.config
    assert v.hydro["Ndr"].value == pytest.approx(0.8 * nominal.hydro["Ndr"].value)
    assert v.weight_n - v.buoyancy_n == pytest.approx(100.0) and v.surge_drag_scale == 1.1
    assert s.plant.fin_offset_rad == pytest.approx((math.radians(1.0), math.radians(-0.5), 0.0, 0.0))
    assert s.vehicle.config.hydro["Ndr"].value == nominal.hydro["Ndr"].value  # what the autopilot would read
    assert base.plant.nominal and base.plant.apply(nominal) is nominal


@pytest.mark.parametrize("body, key", [
    ("[plant]\nrudder_scale = 0.0\n", "plant.rudder_scale"),
    ("[plant]\nrudder = 0.8\n", "plant.rudder"),
    ("[plant.derivatives]\nNfoo = 1.1\n", "plant.derivatives.Nfoo"),
    ("[plant]\nfin_offset_deg = [1.0, 2.0]\n", "plant.fin_offset_deg"),
])
def test_bad_plant_entries_name_the_key(tmp_path, body, key):
    with pytest.raises(ConfigError) as e:
        load_scenario(_scenario_file(tmp_path, body))
    assert e.value.key == key


def test_net_buoyancy_and_surge_drag_act_on_the_model(base):
    """Net buoyancy and surge drag in the 6-DOF model, the C kernel equal to the Python RK4."""
    nominal = base.vehicle.config
    w = nominal.weight_n
    heavy = SixDofModel(PlantConfig(net_buoyancy_n=0.005 * w).apply(nominal))
    ref = SixDofModel(nominal)
    x0 = ref.trim_state(1.5, depth_m=10.0, psi_rad=0.0)
    x0[16] = nominal.propeller_rpm_for_speed(1.5)
    cmd = np.array([0.0, 0.0, 0.0, 0.0, x0[16]])
    # level at rest in the trim: the extra weight pushes down by m_inv (W - B) in heave
    dw = heavy.derivative(x0, cmd, still_water())[2] - ref.derivative(x0, cmd, still_water())[2]
    assert dw == pytest.approx(heavy.m_inv[2, 2] * 0.005 * w, rel=0.05) and dw > 0.0
    for plant in (PlantConfig(net_buoyancy_n=0.005 * w), PlantConfig(surge_drag_scale=1.2)):
        m = SixDofModel(plant.apply(nominal))
        a, b = x0.copy(), x0.copy()
        for _ in range(500):
            a, b = m.step(a, cmd, still_water(), 0.02), m.step_python(b, cmd, still_water(), 0.02)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    # the steady speed goes as 1 / sqrt(drag factor) (thrust = drag), held level by the pitch loop's absence:
    # only the surge equation matters on a straight, level run, so integrate it alone
    drag = SixDofModel(PlantConfig(surge_drag_scale=1.2).apply(nominal))
    x_prop_ref, _ = ref.propeller_factor(1.5, x0[16])
    x_prop, _ = drag.propeller_factor(1.5 / math.sqrt(1.2), x0[16])
    assert abs(x_prop_ref) < 1e-9 and abs(x_prop) < 1e-6


def test_fin_offset_turns_the_vehicle_and_the_servo_reports_without_it(base):
    sc = replace(base, plant=PlantConfig(fin_offset_rad=(math.radians(1.0), 0.0, 0.0, 0.0)))
    world, ref = World(sc), World(base)
    cmd = np.array([0.0, 0.0, 0.0, 0.0, base.vehicle.propeller_rpm]).astype(float)
    for _ in range(1500):  # 30 s with the rudder commanded to zero
        for w in (world, ref):
            w.sense()
            w.advance(cmd)
    assert world.x[12] == pytest.approx(math.radians(1.0), abs=1e-6)  # the water sees the offset
    assert world.measured_actuators()[0] == pytest.approx(0.0, abs=1e-6)  # the servo reads zero
    assert abs(world.x[11] - ref.x[11]) > math.radians(5.0)  # and the heading walks away
    assert ref.measured_actuators()[0] == ref.x[12] == 0.0  # no offset: the servo reads what the water sees


# ------------------------------------------------------------------------------------------------ acoustics


def _usbl_dock(**usbl) -> DockPlatform:
    cfg = load_scenario().dock
    cfg = replace(cfg, drift_m=0.0, yaw_rad=0.0, usbl=replace(cfg.usbl, **usbl))
    return DockPlatform(cfg, component_rng(5, "dock"), component_rng(5, "usbl"), component_rng(5, "dock_faults"))


def test_usbl_latency_outliers_and_dropouts():
    dock = _usbl_dock(latency_s=0.4, outlier_rate=0.1, dropout_rate=0.2)
    rel = np.array([-30.0, 10.0, 0.0])
    vehicle = dock.config.mean_position_ned + rel
    got = [(k * 0.02, f) for k in range(100_000) if (f := dock.update(k * 0.02, vehicle).usbl) is not None]
    n_slots = 2000  # 1 Hz over 2000 s
    assert abs(len(got) - 0.8 * n_slots) < 4 * math.sqrt(n_slots * 0.16)
    assert all(t == pytest.approx(f.time_s + 0.4, abs=1e-9) for t, f in got)  # delivered 0.4 s late
    err = np.array([f.range_m for _, f in got]) - np.linalg.norm(rel)
    bad = err > 0.5  # 5 sigma of the range noise
    assert abs(bad.sum() - 0.1 * len(got)) < 4 * math.sqrt(len(got) * 0.09)
    assert dock.usbl_outliers >= bad.sum() and err.max() <= 10.0 + 0.5


def test_lost_dock_reports():
    cfg = replace(load_scenario().dock, report_loss_rate=0.3, report_period_s=1.0)
    dock = DockPlatform(cfg, component_rng(6, "dock"), component_rng(6, "usbl"), component_rng(6, "dock_faults"))
    got = sum(dock.update(k * 0.5, [0.0, 0.0, 0.0]).report is not None for k in range(4000))
    assert got + dock.reports_lost + len(dock._reports) == 2000  # the last may still be on its way
    assert abs(dock.reports_lost - 600) < 4 * math.sqrt(2000 * 0.21)


def test_lbl_multipath_outliers_follow_the_reflection_geometry():
    b = (300.0, 0.0, 10.0)
    cfg = LblConfig(beacons=(BeaconConfig(1, b, False),), ping_period_s=1.0, range_sigma_m=0.0, outlier_rate=0.5,
                    dropout_rate=0.0, multipath_share=1.0, water_depth_m=50.0)
    net = LblNetwork(cfg, component_rng(7, "lbl"))
    p = np.array([0.0, 0.0, 10.0])
    out = [r for k in range(20_001) for r in net.update(k * 0.05, p) if r.truth_outlier]
    err = np.array([r.range_m - r.truth_range_m for r in out])
    d = 300.0
    surface = 0.5 * (math.hypot(d, 20.0) - d)  # the beacon mirrored in the surface: 20 m of height
    floor = 0.5 * (math.hypot(d, 80.0) - d)  # mirrored in the floor at 50 m: 80 m
    near_s, near_f = np.isclose(err, surface, atol=1e-6), np.isclose(err, floor, atol=1e-6)
    assert near_s.any() and near_f.any() and (near_s | near_f).all()  # both kinds, nothing else
    assert abs(near_s.mean() - 0.5) < 0.1 and 2.0 < floor < 20.0 and surface < 1.0
    # share 0: the uniform gross errors of before, bit for bit the same stream
    legacy = LblNetwork(replace(cfg, multipath_share=0.0), component_rng(7, "lbl"))
    old = [r for k in range(2001) for r in legacy.update(k * 0.05, p) if r.truth_outlier]
    assert all(20.0 <= r.range_m - r.truth_range_m <= 700.0 for r in old)


# ------------------------------------------------------------------------------------------------ sweeps


def test_families_load_and_vary_what_they_say(base):
    fams = load_families()
    assert list(fams) == ["nominal", "plant", "fixed_dock", "acoustics", "all"]
    nominal = load_sweep(fams["nominal"][1])
    assert nominal.plant is None and nominal.acoustics is None and nominal.current_cross_m_s is None
    assert vary_scenario(base, 1, 0, nominal).plant.nominal
    fixed = load_scenario(fams["fixed_dock"][0])
    for name in ("fixed_dock", "all"):
        r = load_sweep(fams[name][1])
        for i in range(20):
            s = vary_scenario(fixed, 2, i, r)
            assert s.dock.axis_heading_rad == fixed.dock.axis_heading_rad and s.dock.drift_m == 0.0
            rel = s.current.direction_rad - (s.dock.axis_heading_rad + math.pi)
            cross = s.current.speed_m_s * math.sin(rel)
            along = s.current.speed_m_s * math.cos(rel)
            assert 0.03 - 1e-9 <= abs(cross) <= 0.1 + 1e-9 and along > 0.0  # across, and against the entrance
    rp = load_sweep(fams["plant"][1])
    w = base.vehicle.config.weight_n
    for i in range(20):
        s = vary_scenario(base, 3, i, rp)
        scale = dict(s.plant.derivative_scale)
        assert all(0.8 <= f <= 1.2 for f in scale.values()) and len(set(scale.values())) == 4  # one per group
        assert 0.8 <= s.plant.surge_drag_scale <= 1.2 and abs(s.plant.net_buoyancy_n) <= 0.005 * w
        assert max(abs(x) for x in s.plant.fin_offset_rad) <= math.radians(1.0)
        # the draws the nominal sweep makes are the same with the plant section (own random streams)
        n = vary_scenario(base, 3, i, nominal)
        assert (n.vehicle, n.current, n.run.seed) == (s.vehicle, s.current, s.run.seed)
    ra = load_sweep(fams["acoustics"][1])
    s = vary_scenario(base, 1, 4, ra)
    assert 0.0 <= s.dock.usbl.dropout_rate <= 0.3 and 0.0 <= s.dock.usbl.latency_s <= 0.5
    assert 0.5 <= s.lbl.multipath_share <= 1.0 and 0.05 <= s.lbl.outlier_rate <= 0.15
    assert s.lbl.water_depth_m == base.sensors.dvl.water_depth_m


def test_extends_merges_tables_replaces_arrays_and_refuses_circles(tmp_path):
    p = _scenario_file(tmp_path, "[[obstacles]]\ncenter_m = [60.0, 50.0]\nradius_m = 30.0\n[dock]\ndrift_m = 0.0\n")
    s = load_scenario(p)
    assert len(s.obstacles) == 1 and s.dock.drift_m == 0.0 and s.dock.north_m == 260.0
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text('extends = "b.toml"\n')
    b.write_text('extends = "a.toml"\n')
    with pytest.raises(ConfigError, match="circle"):
        load_sweep(a)
    bad = tmp_path / "c.toml"
    bad.write_text(f'extends = "{SCEN / "sweep.toml"}"\n[current]\ncross_m_s = [0.0, 0.2]\n')
    with pytest.raises(ConfigError) as e:
        load_sweep(bad)  # more across than the slowest current
    assert e.value.key == "current.cross_m_s"


def test_wilson_interval_and_summary():
    lo, hi = wilson(19, 20)
    assert (round(lo, 3), round(hi, 3)) == (0.764, 0.991)
    lo, hi = wilson(200, 200)
    assert hi == 1.0 and 0.98 < lo < 0.985
    runs = [{"docked": i < 3, "reason": "docked" if i < 3 else ("obstacle" if i == 3 else "lateral"),
             "entrance": {"lateral_err_m": 0.1 * i if i != 3 else math.nan, "heading_err_deg": 1.0},
             "time_s": 300.0, "detail": "", "index": i,
             "events": [(1.0, "docking abort: x")] if i == 2 else [(5.0, "AHRS heading stepped +5.0 deg")] * (i == 1),
             "failsafes": {"nav": 90.0} if i == 4 else {},
             "fin_tv_deg_s": {"rudder": 2.0, "stern": 1.0}} for i in range(5)]
    f = summarise(runs)
    assert f["docked"] == 3 and f["obstacle_contacts"] == 1 and f["platform_contacts"] == 0
    assert f["first_attempt_rate"] == pytest.approx(0.4) and f["attempts_mean"] == pytest.approx(1.2)
    assert f["lateral_err_m"]["max"] == pytest.approx(0.4)  # the contact does not count as a crossing
    assert f["failsafe_runs"] == 1 and f["sensor_steps"] == 1  # false alarms: the families schedule no fault


# ------------------------------------------------------------------------------------------------ the start


def test_turning_circle_of_the_nps_auv():
    """The figures sitl/vehicle/turning.py and sweep.toml state (full rudder at 1.5 m/s)."""
    from configs.vehicle import load_vehicle
    from sitl.vehicle.turning import hard_turn_track, turning_circle

    c = turning_circle(load_vehicle(), 1.5)
    assert c.advance_m == pytest.approx(23.7, abs=0.1) and c.tactical_diameter_m == pytest.approx(32.5, abs=0.1)
    assert c.transfer_m == pytest.approx(16.9, abs=0.1) and c.time_180_s == pytest.approx(42.8, abs=0.1)
    track = hard_turn_track(load_vehicle(), 1.5, reaction_s=2.0)
    assert track[40, 0] == pytest.approx(3.0, abs=0.05) and abs(track[40, 1]) < 1e-6  # 2 s straight at 1.5 m/s
    assert track[-1, 1] > 30.0  # then to starboard


def test_the_start_rule_keeps_a_hard_turn_clear(base):
    """Every start the nominal sweep draws leaves room for a hard turn to one side (sweep.toml [start])."""
    from harness.variations import _turn_ok

    r = load_sweep()
    assert r.start_turn_margin_m == 5.0 and r.start_reaction_s == 2.0
    for i in range(40):
        s = vary_scenario(base, 2, i, r)
        assert _turn_ok(base, s.vehicle.north_m, s.vehicle.east_m, s.vehicle.heading_rad, r)
    # heading straight at obstacle 0 (a 30 m circle at N 60 E 50) from 22 m: no hard turn clears it
    ob = base.obstacles[0]
    psi = math.atan2(50.0 - 6.0, 60.0 - 31.8)
    assert not _turn_ok(base, 60.0 - 52.0 * math.cos(psi), 50.0 - 52.0 * math.sin(psi), psi, r)
    assert ob.distance((60.0 - 52.0 * math.cos(psi), 50.0 - 52.0 * math.sin(psi))) == pytest.approx(22.0)
@pytest.mark.slow
def test_worst_start_the_rule_allows_does_not_touch(base):
    """Nearest obstacle 0 the rule allows, heading straight for its centre at cruise speed, with only the
    position prior (no LBL fix yet): the vehicle turns away and no obstacle is touched in the first 90 s."""
    from benchmarks.inproc import run_scenario
    from harness.variations import _turn_ok

    r = load_sweep()
    cn, ce = base.obstacles[0].center
    brg = math.atan2(ce - base.vehicle.east_m, cn - base.vehicle.north_m)  # from the start towards the centre

    def start(d: float) -> tuple[float, float]:  # d: distance of the centre
        return cn - d * math.cos(brg), ce - d * math.sin(brg)

    lo, hi = 30.0, 120.0  # bisect the closest start the rule allows on this line
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _turn_ok(base, *start(mid), brg, r) else (mid, hi)
    n, e = start(hi)
    assert base.obstacles[0].distance((n, e)) < 45.0  # a close start: the rule, not the old 20 m, decides
    sc = replace(base, vehicle=replace(base.vehicle, north_m=n, east_m=e, heading_rad=brg),
                 run=replace(base.run, time_limit_s=90.0), judge=replace(base.judge, time_limit_s=90.0))
    res = run_scenario(sc, truth=False)
    assert res["reason"] == "time_limit", res["detail"]
