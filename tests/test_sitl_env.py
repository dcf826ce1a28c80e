"""The simulator's environment: scenario loader, ocean current, LBL network, sensors, dock and docking judge.

Statistical tolerances are stated next to each check: sample standard deviations within 10 % (with N
samples the relative standard error of a sample std is about 1 / sqrt(2 N), so N >= 1000 makes 10 % more
than 4 standard errors), rates within 4 binomial standard deviations, all with fixed seeds (deterministic).
"""
from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from configs.scenario import (
    DEFAULT_SCENARIO,
    AhrsConfig,
    BeaconConfig,
    CurrentConfig,
    DepthSensorConfig,
    DockConfig,
    DockNode,
    DvlConfig,
    JudgeConfig,
    LblConfig,
    UsblConfig,
    component_rng,
    load_scenario,
)
from configs.schema import ConfigError
from geometry.frames import ned_to_dock
from geometry.planar import Circle, Polygon
from sitl.dock import DockPlatform, DockPose
from sitl.judge import DockingJudge, segment_box_distance
from sitl.lbl import BeaconPositions, LblNetwork
from sitl.ocean import OceanCurrent
from sitl.sensors import Ahrs, DepthSensor, Dvl, NormalBlock, RateSchedule, SensorSuite
from sitl.vehicle.kinematics import rotation_body_to_ned


@pytest.fixture(scope="module")
def scenario():
    return load_scenario()


def binomial_ok(k: int, n: int, p: float, z: float = 4.0) -> bool:
    return abs(k - n * p) <= z * math.sqrt(n * p * (1.0 - p))


# ------------------------------------------------------------------------------------------------ scenario


def test_default_scenario_geometry(scenario):
    s = scenario
    assert s.run.step_s == 0.02 and s.run.time_limit_s > 0
    assert s.vehicle.length_m == pytest.approx(5.3)
    # the dock points into the mean current (0.2 m/s): the final approach runs against it
    assert s.current.speed_m_s == pytest.approx(0.2)
    axis = np.array([math.cos(s.dock.axis_heading_rad), math.sin(s.dock.axis_heading_rad), 0.0])
    assert float(axis @ s.current.mean_ned) == pytest.approx(-0.2)
    # three nodes, the docking node at the dock, 120 deg at the dock between the other two
    nodes = s.dock.node_positions_ned()
    assert set(nodes) == {1, 2, 3} and s.dock.docking_node_id == 3
    np.testing.assert_allclose(nodes[3], s.dock.mean_position_ned)
    u1, u2 = nodes[1] - nodes[3], nodes[2] - nodes[3]
    assert math.degrees(math.acos(u1 @ u2 / np.linalg.norm(u1) / np.linalg.norm(u2))) == pytest.approx(120.0, abs=0.01)
    assert [b.id for b in s.lbl.beacons] == [1, 2, 3] and all(b.on_dock for b in s.lbl.beacons)
    # the start: about 300 m from the dock, on its -x side within 45 deg of the axis
    sd = ned_to_dock(s.vehicle.position_ned, s.dock.mean_position_ned, s.dock.axis_heading_rad)
    dist = math.hypot(sd[0], sd[1])
    assert 250.0 <= dist <= 350.0
    assert sd[0] < 0 and math.degrees(math.atan2(abs(sd[1]), -sd[0])) <= 45.0
    # obstacles: circles and a polygon, 15-40 m
    circles = [o for o in s.obstacles if isinstance(o, Circle)]
    polys = [o for o in s.obstacles if isinstance(o, Polygon)]
    assert len(s.obstacles) >= 3 and circles and polys
    assert all(15.0 <= c.radius_m <= 40.0 for c in circles)
    assert all(15.0 <= np.ptp(p.array, axis=0).max() <= 80.0 for p in polys)
    assert s.judge.obstacles == s.obstacles and s.judge.time_limit_s == s.run.time_limit_s


def test_default_scenario_needs_and_has_a_free_corridor(scenario):
    """The obstacles block the straight line to the dock and to the valley; the homing planner with a 10 m
    safety radius finds a way to the valley (the first weight set's minimum), and the final approach from
    the valley to the dock is clear."""
    from geometry.planar import segment_clearance
    from guidance.homing import PotentialParams, Workspace, plan_home
    from guidance.vector_field import field_minimum

    s = scenario
    obs = list(s.obstacles)  # the chart's obstacles are the planner's (geometry.planar)
    start = s.vehicle.position_ned[:2]
    dock = s.dock.mean_position_ned[:2]
    nodes = np.array([p[:2] for p in s.dock.node_positions_ned().values()])
    valley = field_minimum(nodes, np.array([0.8, 0.8, 0.5]))  # configs/docking.toml's first weight set
    vd = ned_to_dock([*valley, s.dock.depth_m], s.dock.mean_position_ned, s.dock.axis_heading_rad)
    assert vd[0] == pytest.approx(-64.5, abs=1.0) and abs(vd[1]) < 1e-6
    assert segment_clearance(start, dock, obs) < 10.0
    assert segment_clearance(start, valley, obs) < 10.0
    ws = Workspace(-60.0, 360.0, -160.0, 420.0, 2.0)
    plan = plan_home(start, valley, obs, ws, 10.0, PotentialParams())
    assert plan.found, plan.reason
    assert plan.min_clearance_m >= 10.0 - 1e-9
    assert segment_clearance(valley, dock, obs) > 40.0


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = DEFAULT_SCENARIO.read_text()
    assert re.search(old, text, flags=re.M), old
    p = tmp_path / "scenario.toml"
    p.write_text(re.sub(old, new, text, count=1, flags=re.M))
    return p


@pytest.mark.parametrize(
    "old, new, key, problem",
    [
        (r"^range_sigma_m = 0.5", "range_sigma_m = -0.5", "lbl.range_sigma_m", "out of range"),
        (r"^outlier_rate = 0.05", "outlier_rate = 1.5", "lbl.outlier_rate", "out of range"),
        (r"^hull_radius_m = 0.3", "hull_radius_m = 0.3\nhul_radius = 1.0", "judge.hul_radius", "unknown key"),
        (r"^step_s = 0.02", "step_s = 0.1", "sensors.ahrs.rate_hz", "faster than the simulation step"),
        (r"^seed = \d+", 'seed = "x"', "run.seed", "expected an integer"),
        (r'^file = "vehicles/nps_auv.toml"', 'file = "vehicles/none.toml"', "vehicle.file", "not found"),
        (r"^speed_m_s = 1.5", "speed_m_s = 1.5\npropeller_rpm = 1000.0", "vehicle.speed_m_s", "exactly one"),
        (r"^docking_node_id = 3", "docking_node_id = 7", "dock.docking_node_id", "not one of"),
        (r"^center_m = \[60.0, 50.0\]", "center_m = [0.0, 0.0]", "obstacles[0]", "starts inside"),
        (r"^vertices_m = .*$", "vertices_m = [[110.0, 85.0], [148.0, 95.0]]", "obstacles[3].vertices_m", "at least 3"),
        (r"^vertices_m = .*$", "vertices_m = [[0, 100], [30, 130], [30, 100], [0, 120]]", "obstacles[3].vertices_m",
         "not simple"),
        (r"^speed_max_m_s = 2.0", "speed_max_m_s = 0.2", "judge.speed_max_m_s", "larger than"),
        (r"^enabled = true", "enabled = 1", "dock.usbl.enabled", "true or false"),
        (r"^position_m = \[-150.0, -259.8, 0.0\]", "position_m = [-150.0, -259.8]", "dock.nodes[0].position_m",
         "list of 3"),
    ],
)
def test_bad_entries_name_key_and_file(tmp_path, old, new, key, problem):
    p = _variant(tmp_path, old, new)
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert exc.value.key == key, str(exc.value)
    assert exc.value.path == str(p)
    assert problem in exc.value.problem


def test_fixed_beacons_and_dock_heading_override(tmp_path):
    p = _variant(
        tmp_path,
        r"^max_range_m = 4000.0.*$",
        "max_range_m = 4000.0\n[[lbl.fixed]]\nid = 10\nposition_m = [0.0, 300.0, 50.0]",
    )
    s = load_scenario(p)
    assert [(b.id, b.on_dock) for b in s.lbl.beacons] == [(1, True), (2, True), (3, True), (10, False)]
    p = _variant(tmp_path, r"^# axis_heading_deg = 20.0.*$", "axis_heading_deg = 45.0")
    assert load_scenario(p).dock.axis_heading_rad == pytest.approx(math.radians(45.0))
    p = _variant(tmp_path, r"^max_range_m = 4000.0.*$",
                 "max_range_m = 4000.0\n[[lbl.fixed]]\nid = 2\nposition_m = [0.0, 0.0, 0.0]")
    with pytest.raises(ConfigError, match=r"lbl\.fixed\[0\]\.id"):
        load_scenario(p)


# ------------------------------------------------------------------------------------------------ current


def test_gauss_markov_current_variance_and_correlation_time():
    """tau 10 s, sigma 0.1 m/s sampled every 2 s for 2e5 s (1e5 samples, ~1e4 correlation times): the sample
    variance has a relative standard error of ~1 % (AR(1), rho = exp(-0.2)) and the lag-1 estimate of tau
    ~1.1 %, so 5 % tolerances are > 4 standard errors."""
    cfg = CurrentConfig(speed_m_s=0.2, direction_rad=math.radians(200.0), gm_tau_s=10.0, gm_sigma_m_s=0.1)
    oc = OceanCurrent(cfg, component_rng(1, "current"))
    dt, n = 2.0, 100_000
    c = np.array([oc.update(k * dt) for k in range(n)])
    assert np.all(c[:, 2] == 0.0)
    b = c[:, :2] - cfg.mean_ned[:2]
    np.testing.assert_allclose(b.mean(axis=0), 0.0, atol=4 * 0.1 * math.sqrt(10.0 / n))
    var = b.var(axis=0)
    np.testing.assert_allclose(var, 0.01, rtol=0.05)
    for axis in range(2):
        x = b[:, axis]
        rho1 = float(np.mean(x[1:] * x[:-1]) / np.mean(x * x))
        assert -dt / math.log(rho1) == pytest.approx(10.0, rel=0.05)
        rho5 = float(np.mean(x[5:] * x[:-5]) / np.mean(x * x))  # lag 10 s = tau
        assert rho5 == pytest.approx(math.exp(-1.0), abs=0.03)


def test_current_without_gauss_markov_is_constant_and_time_must_not_go_back():
    cfg = CurrentConfig(speed_m_s=0.2, direction_rad=math.radians(90.0), gm_tau_s=300.0, gm_sigma_m_s=0.0)
    oc = OceanCurrent(cfg, component_rng(1, "current"))
    for t in (0.0, 1.0, 100.0):
        np.testing.assert_allclose(oc.update(t), [0.0, 0.2, 0.0], atol=1e-15)
    with pytest.raises(ValueError):
        oc.update(50.0)


# ------------------------------------------------------------------------------------------------ LBL


def _lbl_config(**kw) -> LblConfig:
    beacons = tuple(
        BeaconConfig(i + 1, (300.0 * math.cos(a), 300.0 * math.sin(a), 40.0), False)
        for i, a in enumerate(np.linspace(0.0, 2 * math.pi, 8, endpoint=False))
    )
    base = dict(beacons=beacons, ping_period_s=0.5, range_sigma_m=0.5, outlier_rate=0.0, dropout_rate=0.0)
    base.update(kw)
    return LblConfig(**base)


def _run_lbl(net: LblNetwork, t_end: float, dt: float, pos=lambda t: np.array([0.0, 0.0, 10.0]), t0: float = 0.0,
             beacons=None) -> list:
    out = []
    for k in range(int(round(t_end / dt)) + 1):
        t = t0 + k * dt
        if beacons is not None:
            net.set_beacon_positions(beacons(t))
        out += net.update(t, pos(t))
    return out


def test_lbl_range_noise_sigma():
    net = LblNetwork(_lbl_config(), component_rng(3, "lbl"))
    ranges = _run_lbl(net, 200.0, 0.05)  # 401 pings x 8 beacons
    assert len(ranges) >= 3000
    err = np.array([r.range_m - r.truth_range_m for r in ranges])
    assert err.std() == pytest.approx(0.5, rel=0.10)
    assert abs(err.mean()) < 4 * 0.5 / math.sqrt(len(err))
    # a still vehicle: the TWTT is exactly 2 d / c
    d = np.array([np.linalg.norm(np.array(net.beacon_positions()[r.beacon_id]) - [0, 0, 10]) for r in ranges])
    np.testing.assert_allclose([r.truth_range_m for r in ranges], d, atol=1e-9)
    assert all(r.sigma_m == 0.5 and not r.truth_outlier for r in ranges)


def test_lbl_outlier_and_dropout_rates():
    net = LblNetwork(_lbl_config(outlier_rate=0.05, dropout_rate=0.10), component_rng(4, "lbl"))
    ranges = _run_lbl(net, 400.0, 0.05)
    sent = net.pings * 8
    assert net.pings == 801
    assert binomial_ok(sent - len(ranges), sent, 0.10)  # dropouts
    out = [r for r in ranges if r.truth_outlier]
    assert binomial_ok(len(out), len(ranges), 0.05)
    gross = np.array([r.range_m - r.truth_range_m for r in out])
    assert gross.min() >= 20.0 - 3.0 and gross.max() <= 700.0 + 3.0
    assert gross.mean() == pytest.approx(360.0, abs=4 * 680.0 / math.sqrt(12 * len(gross)))


def test_lbl_twtt_and_reception_time_for_a_moving_vehicle():
    """Straight line at 2 m/s: the exact TWTT solves c tau = d0 + |w + v tau| (w = p0 - b), i.e.
    tau = 2 (c d0 + w.v) / (c^2 - |v|^2); the network must match it and stamp the reply in the step that
    contains the arrival."""
    c, dt = 1500.0, 0.02
    v = np.array([1.2, -1.6, 0.0])  # 2 m/s
    p0 = np.array([10.0, 20.0, 8.0])
    net = LblNetwork(_lbl_config(range_sigma_m=0.0, ping_period_s=2.0, sound_speed_m_s=c), component_rng(5, "lbl"))
    ranges = _run_lbl(net, 60.0, dt, lambda t: p0 + v * t)
    assert len(ranges) == 30 * 8  # the 31st ping's replies are still travelling
    errs, moved = [], []
    for r in ranges:
        b = np.array(net.beacon_positions()[r.beacon_id])
        w = p0 + v * r.ping_time_s - b
        d0 = float(np.linalg.norm(w))
        tau = 2.0 * (c * d0 + w @ v) / (c * c - v @ v)
        errs.append(r.truth_twtt_s - tau)
        moved.append(abs(c * tau / 2 - d0))
        assert r.range_m == pytest.approx(c * tau / 2, abs=1e-6)
        assert 0.0 <= r.time_s - (r.ping_time_s + tau) < dt
        assert r.ping_time_s == pytest.approx(round(r.ping_time_s / 2.0) * 2.0)
    assert max(abs(e) for e in errs) < 1e-8  # measured 5e-10 s
    assert max(moved) > 0.2  # the motion matters: up to ~0.4 m of range during the ~0.4 s round trip


def test_lbl_twtt_for_a_moving_beacon_and_a_close_vehicle():
    """A beacon moving at 3 m/s and a vehicle at 2 m/s: c tau1 = |b(t_p + tau1) - p(t_p)|, then
    c tau2 = |p(t_p + tau1 + tau2) - b(t_p + tau1)| (solved here by brentq); and a vehicle 5 m from a beacon,
    whose whole round trip (7 ms) falls within one 0.02 s step."""
    from scipy.optimize import brentq

    c, dt = 1500.0, 0.02
    v, u = np.array([1.2, -1.6, 0.0]), np.array([0.0, 3.0, 0.0])
    p0, b0 = np.array([10.0, 20.0, 8.0]), np.array([-200.0, 250.0, 30.0])
    cfg = LblConfig(beacons=(BeaconConfig(1, tuple(b0), True),), ping_period_s=2.0, range_sigma_m=0.0, outlier_rate=0.0,
                    dropout_rate=0.0)
    net = LblNetwork(cfg, component_rng(5, "lbl"))
    ranges = _run_lbl(net, 30.0, dt, lambda t: p0 + v * t, beacons=lambda t: {1: b0 + u * t})
    assert len(ranges) == 15
    for r in ranges:
        tp = r.ping_time_s
        t1 = brentq(lambda s, tp=tp: c * s - np.linalg.norm(b0 + u * (tp + s) - p0 - v * tp), 0.0, 2.0, xtol=1e-13)
        bb = b0 + u * (tp + t1)
        t2 = brentq(lambda s, t0=tp + t1, bb=bb: c * s - np.linalg.norm(p0 + v * (t0 + s) - bb), 0.0, 2.0,
                    xtol=1e-13)
        assert r.truth_twtt_s == pytest.approx(t1 + t2, abs=1e-9)
        assert 0.0 <= r.time_s - (tp + t1 + t2) < dt
    net = LblNetwork(replace(cfg, beacons=(BeaconConfig(1, (5.0, 0.0, 10.0), False),)), component_rng(5, "lbl"))
    ranges = _run_lbl(net, 10.0, dt)
    assert len(ranges) == 5
    assert all(r.truth_range_m == pytest.approx(5.0, abs=1e-9) and r.time_s == pytest.approx(r.ping_time_s + dt)
               for r in ranges)


def test_lbl_beacons_move_and_publish():
    cfg = _lbl_config(range_sigma_m=0.0, ping_period_s=1.0)
    net = LblNetwork(cfg, component_rng(6, "lbl"))
    net.set_beacon_positions({1: [100.0, 0.0, 10.0]})
    r = [x for x in _run_lbl(net, 2.0, 0.02) if x.beacon_id == 1]
    assert r[0].truth_range_m == pytest.approx(100.0, abs=1e-9)
    assert r[0].beacon_pos_ned == cfg.beacons[0].position_ned  # published position unchanged until published
    net.publish_beacon_positions({1: [100.0, 0.0, 10.0]})
    r = [x for x in _run_lbl(net, 2.0, 0.02, t0=3.0) if x.beacon_id == 1]
    assert r[-1].beacon_pos_ned == (100.0, 0.0, 10.0)
    with pytest.raises(KeyError):
        net.set_beacon_positions({99: [0.0, 0.0, 0.0]})


# ------------------------------------------------------------------------------------------------ seeds


def _streams(seed: int, scenario) -> list:
    s = replace(scenario, run=replace(scenario.run, seed=seed))
    oc, lbl = OceanCurrent.from_scenario(s), LblNetwork.from_scenario(s)
    sens, dock = SensorSuite.from_scenario(s), DockPlatform.from_scenario(s)
    x = np.zeros(17)
    x[6:9] = [230.0, 170.0, 10.0]
    out = []
    for k in range(300):
        t = k * 0.02
        st = dock.update(t, x[6:9])
        lbl.set_beacon_positions(st.beacons_ned)
        out.append((tuple(oc.update(t)), lbl.update(t, x[6:9]), sens.update(t, x), st.pose, st.report, st.usbl))
    return out


def test_same_seed_same_streams_different_seed_differs(scenario):
    a, b, c = _streams(11, scenario), _streams(11, scenario), _streams(12, scenario)
    assert a == b
    assert a != c
    # every component differs with the seed
    assert a[-1][0] != c[-1][0]  # current
    assert a[-1][3] != c[-1][3]  # dock wander
    assert [s[2].ahrs for s in a] != [s[2].ahrs for s in c]
    la = [r for s in a for r in s[1]]
    lc = [r for s in c for r in s[1]]
    assert la and lc and la != lc
    # streams are independent per component name
    assert component_rng(11, "lbl").random() != component_rng(11, "ahrs").random()


# ------------------------------------------------------------------------------------------------ dock


def _dock_config(**kw) -> DockConfig:
    base = dict(
        north_m=260.0, east_m=180.0, depth_m=10.0, axis_heading_rad=math.radians(20.0),
        nodes=(DockNode(1, (-150.0, -259.8, 0.0)), DockNode(2, (-150.0, 259.8, 0.0)), DockNode(3, (0.0, 0.0, 0.0))),
        docking_node_id=3, drift_m=1.0, yaw_rad=math.radians(20.0), wander_time_s=120.0,
    )
    base.update(kw)
    return DockConfig(**base)


def test_dock_wander_bounded_smooth_and_moving():
    cfg = _dock_config()
    dock = DockPlatform(cfg, component_rng(7, "dock"))
    ts = np.arange(0.0, 20_000.0, 1.0)
    poses = [dock.pose(t) for t in ts]
    off = np.array([[p.north_m - 260.0, p.east_m - 180.0] for p in poses])
    yaw = np.array([(p.heading_rad - cfg.axis_heading_rad + math.pi) % (2 * math.pi) - math.pi for p in poses])
    r = np.hypot(off[:, 0], off[:, 1])
    assert r.max() <= 1.0 + 1e-12 and np.abs(yaw).max() <= math.radians(20.0) + 1e-12
    assert r.max() > 0.8 and np.abs(yaw).max() > math.radians(14.0)  # uses most of the bounds
    assert off.std(axis=0).min() > 0.2 and yaw.std() > math.radians(4.0)
    assert all(p.down_m == 10.0 for p in poses)
    # smooth: the analytic rates match finite differences, and they are slow
    vel = np.array([[p.north_rate_m_s, p.east_rate_m_s, p.heading_rate_rad_s] for p in poses])
    fd = np.diff(np.c_[off, np.unwrap(yaw)], axis=0)
    np.testing.assert_allclose(fd, 0.5 * (vel[1:] + vel[:-1]), atol=2e-3)
    assert np.abs(vel[:, :2]).max() < 0.2 and np.abs(vel[:, 2]).max() < math.radians(3.0)
@pytest.mark.slow
def test_dock_nodes_translate_with_the_drift_but_keep_the_mean_heading():
    """The nodes are moored around the dock: they move with its drift (translation, within drift_m of
    their mean positions, at the drift's speed) but not with its yaw wander: their layout stays fixed in
    the frame of the dock's mean heading while the entrance axis yaws by up to +-20 deg."""
    cfg = _dock_config()
    dock = DockPlatform(cfg, component_rng(8, "dock"))
    mean_nodes = cfg.node_positions_ned()
    net = LblNetwork(
        LblConfig(beacons=tuple(BeaconConfig(i, tuple(p), True) for i, p in mean_nodes.items()),
                  range_sigma_m=0.0, outlier_rate=0.0, dropout_rate=0.0, ping_period_s=1.0),
        component_rng(8, "lbl"),
    )
    vehicle = np.array([200.0, 150.0, 10.0])
    moved, yawed, swing, node_speed = 0.0, 0.0, 0.0, 0.0
    prev = None
    for k in range(0, 20_000, 4):  # 400 s at 0.02 s, every 4th step
        t = k * 0.02
        st = dock.update(t, vehicle)
        nodes, pose = st.beacons_ned, st.pose
        assert set(nodes) == {1, 2, 3} and len(nodes) == 3
        np.testing.assert_allclose(nodes[3], pose.position_ned, atol=1e-12)  # the docking node is the dock
        drift = pose.position_ned - cfg.mean_position_ned
        for i in (1, 2):
            # translation with the drift: the same offset as the dock origin's
            np.testing.assert_allclose(nodes[i] - mean_nodes[i], drift, atol=1e-9)
            # the layout in the frame of the MEAN heading, at the drifting origin
            np.testing.assert_allclose(ned_to_dock(nodes[i], pose.position_ned, cfg.axis_heading_rad),
                                       cfg.nodes[i - 1].position_dock, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(nodes[1] - nodes[2]), 519.6, atol=1e-9)
        assert np.linalg.norm(nodes[1] - mean_nodes[1]) <= cfg.drift_m + 1e-12
        moved = max(moved, float(np.linalg.norm(nodes[2] - mean_nodes[2])))
        yawed = max(yawed, abs((pose.heading_rad - cfg.axis_heading_rad + math.pi) % (2 * math.pi) - math.pi))
        # seen from the yawing entrance axis, the nodes swing (the axis turns, the layout does not)
        swing = max(swing, float(np.linalg.norm(pose.to_dock(nodes[1]) - cfg.nodes[0].position_dock)))
        if prev is not None:
            node_speed = max(node_speed, float(np.linalg.norm(nodes[1] - prev)) / 0.08)
        prev = nodes[1].copy()
        net.set_beacon_positions(nodes)
        for r in net.update(t, vehicle):
            # the reply leaves the node where it was when the ping reached it (the vehicle is still)
            at_node = r.ping_time_s + r.truth_twtt_s / 2.0
            node = dock.node_positions(dock.pose(at_node))[r.beacon_id]
            assert r.truth_range_m == pytest.approx(np.linalg.norm(node - vehicle), abs=0.01)
    assert moved > 0.5  # the nodes drift (most of the 1 m bound)
    assert yawed > math.radians(10.0)  # while the entrance axis yaws
    assert swing > 50.0  # which would have swung a rigidly attached node 300 m away by tens of metres
    assert node_speed < 0.2  # the drift's speed, not the 2.5 m/s of a node turning with the heading


def test_dock_reports_latency_and_noise():
    cfg = _dock_config(report_period_s=1.0, report_latency_s=0.5, report_position_sigma_m=0.3,
                       report_heading_sigma_rad=math.radians(0.5))
    dock = DockPlatform(cfg, component_rng(9, "dock"))
    reps = []
    for k in range(2400):
        st = dock.update(k * 0.5, [0.0, 0.0, 0.0])
        if st.report:
            reps.append(st.report)
    assert len(reps) == 2400 // 2
    assert all(r.time_s == pytest.approx(r.measured_time_s + 0.5) for r in reps)
    assert [r.measured_time_s for r in reps[:3]] == [0.0, 1.0, 2.0]
    err_n = np.array([r.position_ned[0] - dock.pose(r.measured_time_s).north_m for r in reps])
    err_h = np.array([(r.heading_rad - dock.pose(r.measured_time_s).heading_rad + math.pi) % (2 * math.pi) - math.pi
                      for r in reps])
    assert err_n.std() == pytest.approx(0.3, rel=0.10)
    assert err_h.std() == pytest.approx(math.radians(0.5), rel=0.10)
    r = reps[0]
    ids = [i for i, _ in r.nodes]
    assert ids == [1, 2, 3] and r.docking_node_id == 3
    for r in reps:
        nodes = dict(r.nodes)
        np.testing.assert_allclose(nodes[3], r.position_ned, atol=1e-9)  # at the reported position
        # the mean-heading layout at the reported position: the heading noise moves no node
        for node in cfg.nodes:
            np.testing.assert_allclose(ned_to_dock(nodes[node.id], r.position_ned, cfg.axis_heading_rad),
                                       node.position_dock, atol=1e-9)


def test_usbl_rate_range_limit_and_noise():
    usbl = UsblConfig(True, 50.0, 1.0, 0.1, math.radians(1.0), math.radians(1.0))
    cfg = _dock_config(drift_m=0.0, yaw_rad=0.0, usbl=usbl)
    dock = DockPlatform(cfg, component_rng(10, "dock"), component_rng(10, "usbl"))
    rel = np.array([-30.0, 10.0, -2.0])  # 30 m behind, 10 m east, 2 m above
    vehicle = cfg.mean_position_ned + rel
    fixes = [f for k in range(12_000) if (f := dock.update(k * 0.1, vehicle).usbl) is not None]
    assert len(fixes) == 1200  # 1 Hz over 1200 s
    rng_err = np.array([f.range_m for f in fixes]) - np.linalg.norm(rel)
    brg_err = np.array([f.bearing_rad for f in fixes]) - math.atan2(rel[1], rel[0])
    brg_err = (brg_err + math.pi) % (2 * math.pi) - math.pi
    elev = np.array([f.elevation_rad for f in fixes])
    assert rng_err.std() == pytest.approx(0.1, rel=0.10) and abs(rng_err.mean()) < 0.02
    assert brg_err.std() == pytest.approx(math.radians(1.0), rel=0.10)
    assert elev.mean() == pytest.approx(math.atan2(2.0, math.hypot(30.0, 10.0)), abs=0.002)  # above: positive
    far = DockPlatform(cfg, component_rng(10, "dock"), component_rng(10, "usbl"))
    assert all(far.update(k * 0.02, cfg.mean_position_ned + [-60.0, 0.0, 0.0]).usbl is None for k in range(500))
    off = DockPlatform(replace(cfg, usbl=replace(cfg.usbl, enabled=False)), component_rng(10, "dock"))
    assert all(off.update(k * 0.02, vehicle).usbl is None for k in range(500))


# ------------------------------------------------------------------------------------------------ judge

POSE = DockPose(0.0, 260.0, 180.0, 10.0, math.radians(20.0))
L = 5.3


def _state_from_bow(bow_dock, heading_off_rad, vel_dock, pitch_rad=0.0, pose=POSE) -> np.ndarray:
    """A truth state whose bow point sits at bow_dock (dock frame), heading = dock axis + offset, moving
    with vel_dock (dock frame, over ground)."""
    psi = pose.heading_rad + heading_off_rad
    rot = rotation_body_to_ned(0.0, pitch_rad, psi)
    bow = pose.to_ned(bow_dock)
    pos = bow - rot[:, 0] * L / 2
    v_ned = pose.to_ned(vel_dock) - pose.position_ned
    x = np.zeros(17)
    x[0:3] = rot.T @ v_ned
    x[6:9] = pos
    x[9:12] = [0.0, pitch_rad, psi]
    return x


def _fly(judge, bow0, vel, heading_off=0.0, pitch=0.0, dt=0.02, t_end=60.0, pose=POSE):
    bow0, vel = np.asarray(bow0, float), np.asarray(vel, float)
    for k in range(int(round(t_end / dt)) + 1):
        t = k * dt
        res = judge.update(t, _state_from_bow(bow0 + vel * t, heading_off, vel, pitch, pose), pose)
        if res is not None:
            return res
    return None


def test_judge_docks_inside_the_window():
    res = _fly(DockingJudge(JudgeConfig()), [-20.0, 0.2, -0.1], [1.0, 0.0, 0.0], heading_off=math.radians(5.0))
    assert res.docked and res.reason == "docked"
    assert res.time_s == pytest.approx(20.0, abs=1e-9)
    assert res.lateral_err_m == pytest.approx(0.2) and res.vertical_err_m == pytest.approx(-0.1)
    assert res.heading_err_deg == pytest.approx(5.0) and res.speed_m_s == pytest.approx(1.0)
    # the result sticks
    j = DockingJudge(JudgeConfig())
    r1 = _fly(j, [-2.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    assert j.update(100.0, np.zeros(17), POSE) is r1


@pytest.mark.parametrize(
    "bow0, vel, heading_deg, pitch_deg, reason",
    [
        ([-20.0, 0.8, 0.0], [1.0, 0.0, 0.0], 0.0, 0.0, "lateral"),
        ([-20.0, 0.0, 0.7], [1.0, 0.0, 0.0], 0.0, 0.0, "vertical"),
        ([-20.0, 0.0, 0.0], [2.5, 0.0, 0.0], 0.0, 0.0, "too_fast"),
        ([-2.0, 0.0, 0.0], [0.1, 0.0, 0.0], 0.0, 0.0, "too_slow"),
        ([-20.0, 0.0, 0.0], [1.0, 0.0, 0.0], 15.0, 0.0, "heading"),  # crabbing along the axis, 15 deg off
        ([-20.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0, 20.0, "pitch"),
        ([-20.0, -0.8, 0.0], [1.0, 0.0, 0.0], -15.0, 0.0, "lateral+heading"),
    ],
)
def test_judge_entry_failures(bow0, vel, heading_deg, pitch_deg, reason):
    res = _fly(DockingJudge(JudgeConfig()), bow0, vel, math.radians(heading_deg), math.radians(pitch_deg))
    assert res is not None and not res.docked
    assert res.reason == reason
    assert res.lateral_err_m == pytest.approx(bow0[1]) and res.vertical_err_m == pytest.approx(bow0[2])
    assert res.heading_err_deg == pytest.approx(heading_deg)
    assert res.speed_m_s == pytest.approx(vel[0])


def test_judge_entry_speed_is_relative_to_the_dock():
    moving = replace(POSE, north_rate_m_s=0.5 * math.cos(POSE.heading_rad),
                     east_rate_m_s=0.5 * math.sin(POSE.heading_rad))
    res = _fly(DockingJudge(JudgeConfig()), [-10.0, 0.0, 0.0], [2.2, 0.0, 0.0], pose=moving)
    assert res.docked and res.speed_m_s == pytest.approx(1.7)


def test_judge_obstacles_platform_and_time_limit():
    # an obstacle on the approach line (a circle, then a polygon), 100 m before the dock
    centre = POSE.to_ned([-100.0, 0.0, 0.0])
    circ = Circle((float(centre[0]), float(centre[1])), 5.0)
    res = _fly(DockingJudge(JudgeConfig(obstacles=(circ,))), [-150.0, 0.0, 0.0], [1.5, 0.0, 0.0], t_end=200.0)
    assert res.reason == "obstacle" and res.obstacle_index == 0 and not res.docked
    # the bow reaches the circle (x = -105) minus the hull radius
    assert res.time_s == pytest.approx((150.0 - 105.0 - 0.3) / 1.5, abs=0.03)
    sq = POSE.to_ned([[-110.0, -30.0, 0.0], [-100.0, -30.0, 0.0], [-100.0, 30.0, 0.0], [-110.0, 30.0, 0.0]])
    poly = Polygon(tuple((float(p[0]), float(p[1])) for p in sq))
    res = _fly(DockingJudge(JudgeConfig(obstacles=(circ, poly))), [-150.0, 20.0, 0.0], [1.5, 0.0, 0.0], t_end=200.0)
    assert res.reason == "obstacle" and res.obstacle_index == 1
    # a hull passing 0.35 m from the circle's edge is clear
    assert _fly(DockingJudge(JudgeConfig(obstacles=(circ,), time_limit_s=150.0)), [-150.0, 5.65, 0.0], [1.5, 0.0, 0.0],
                t_end=150.0).reason == "time_limit"
    # the platform: coming from starboard sideways into the box (x = 3 m behind the entrance plane)
    res = _fly(DockingJudge(JudgeConfig()), [3.0 + L / 2, 10.0, 0.0], [0.0, -1.0, 0.0], heading_off=math.radians(-90.0),
               t_end=30.0)
    assert res.reason == "platform" and not res.docked
    # passing the plane beside the platform (5 m to port) is no entry; running along the box's side 0.2 m
    # clear of it is no collision; the run then times out
    j = DockingJudge(JudgeConfig(time_limit_s=40.0))
    res = _fly(j, [-20.0, -5.0, 0.0], [1.0, 0.0, 0.0], t_end=60.0)
    assert res.reason == "time_limit" and res.time_s == pytest.approx(40.0)
    res = _fly(DockingJudge(JudgeConfig(time_limit_s=40.0)), [-20.0, -2.5, 0.0], [1.0, 0.0, 0.0], t_end=60.0)
    assert res.reason == "time_limit"
    res = _fly(DockingJudge(JudgeConfig(time_limit_s=40.0)), [-20.0, -2.2, 0.0], [1.0, 0.0, 0.0], t_end=60.0)
    assert res.reason == "lateral"  # inside the face inflated by the hull radius: it hits the face
    # time limit for a vehicle that never arrives
    j = DockingJudge(JudgeConfig(time_limit_s=10.0))
    x = _state_from_bow([-50.0, 0.0, 0.0], 0.0, [0.0, 0.0, 0.0])
    assert all(j.update(k * 0.5, x, POSE) is None for k in range(20))
    res = j.update(10.0, x, POSE)
    assert res.reason == "time_limit" and res.time_s == 10.0 and res.lateral_err_m == pytest.approx(0.0)


def test_segment_box_distance():
    lo, hi = np.zeros(3), np.array([6.0, 4.0, 2.0])
    assert segment_box_distance([-1.0, 2.0, 1.0], [-3.0, 2.0, 1.0], lo, hi) == pytest.approx(1.0)
    assert segment_box_distance([-1.0, -1.0, 1.0], [7.0, -1.0, 1.0], lo, hi) == pytest.approx(1.0)
    assert segment_box_distance([3.0, 2.0, 1.0], [30.0, 2.0, 1.0], lo, hi) == 0.0
    assert segment_box_distance([-3.0, 2.0, 5.0], [9.0, 2.0, 5.0], lo, hi) == pytest.approx(3.0)


# ------------------------------------------------------------------------------------------------ sensors


def _truth(t: float) -> np.ndarray:
    x = np.zeros(17)
    x[0:6] = [1.5, 0.1, -0.05, 0.01, -0.02, 0.03]
    x[6:12] = [10.0, 20.0, 12.0, 0.05, -0.1, math.pi - 1e-3]  # yaw next to the wrap
    return x


def test_sensors_deliver_at_their_rates():
    cfg = load_scenario().sensors
    suite = SensorSuite(cfg, component_rng(1, "ahrs"), component_rng(1, "depth"), component_rng(1, "dvl"))
    counts = {"ahrs": [], "depth": [], "dvl": []}
    for k in range(500):  # 10 s at 0.02 s
        r = suite.update(k * 0.02, _truth(k * 0.02))
        for name in counts:
            if getattr(r, name) is not None:
                counts[name].append(getattr(r, name).time_s)
    assert [len(counts[n]) for n in ("ahrs", "depth", "dvl")] == [500, 100, 50]
    np.testing.assert_allclose(np.diff(counts["depth"]), 0.1, atol=1e-9)
    np.testing.assert_allclose(np.diff(counts["dvl"]), 0.2, atol=1e-9)
    odd = Dvl(DvlConfig(rate_hz=3.0), component_rng(1, "dvl"))  # 1/3 s is no multiple of the step
    assert sum(odd.update(k * 0.02, _truth(0.0)) is not None for k in range(500)) == 30


def test_ahrs_noise_bias_and_wrap():
    sig = (math.radians(0.1), math.radians(0.2), math.radians(0.5))
    cfg = AhrsConfig(rate_hz=50.0, angle_sigma_rad=sig, angle_bias_rad=(0.0, 0.0, math.radians(0.3)),
                     rate_sigma_rad_s=(0.001, 0.002, 0.003), rate_bias_rad_s=(0.0005, 0.0, 0.0))
    ahrs = Ahrs(cfg, component_rng(2, "ahrs"))
    x = _truth(0.0)
    s = [ahrs.update(k * 0.02, x) for k in range(5000)]
    ang = np.array([[a.roll_rad, a.pitch_rad, a.yaw_rad] for a in s])
    assert np.all(ang[:, 2] >= -math.pi) and np.all(ang[:, 2] < math.pi)
    assert np.any(ang[:, 2] < 0.0)  # some yaw readings wrapped past +pi
    err = (ang - x[9:12] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(err.std(axis=0), sig, rtol=0.10)
    np.testing.assert_allclose(err.mean(axis=0), [0.0, 0.0, math.radians(0.3)], atol=4 * max(sig) / math.sqrt(5000))
    rates = np.array([[a.p_rad_s, a.q_rad_s, a.r_rad_s] for a in s]) - x[3:6]
    np.testing.assert_allclose(rates.std(axis=0), [0.001, 0.002, 0.003], rtol=0.10)
    assert rates[:, 0].mean() == pytest.approx(0.0005, abs=4 * 0.001 / math.sqrt(5000))
    # a drifting bias: random walk of 0.01 rad/sqrt(s) on yaw -> after 100 s the bias has moved ~0.1 rad
    walk = Ahrs(replace(cfg, angle_sigma_rad=(0.0, 0.0, 0.0), angle_bias_walk_rad_sqrt_s=(0.0, 0.0, 0.01)),
                component_rng(3, "ahrs"))
    yaw = [walk.update(k * 0.02, _truth(0.0) * 0.0).yaw_rad for k in range(5000)]
    assert np.std(np.diff(yaw)) == pytest.approx(0.01 * math.sqrt(0.02), rel=0.10)


def test_depth_sensor_pressure_and_depth():
    cfg = DepthSensorConfig(rate_hz=10.0, sigma_hpa=2.0)
    ds = DepthSensor(cfg, component_rng(2, "depth"))
    s = [ds.update(k * 0.1, _truth(0.0)) for k in range(3000)]
    p = np.array([d.pressure_hpa for d in s])
    expected = 1013.25 + 1025.0 * 9.81 * 12.0 / 100.0
    assert p.mean() == pytest.approx(expected, abs=4 * 2.0 / math.sqrt(3000))
    assert p.std() == pytest.approx(2.0, rel=0.10)
    depth = np.array([d.depth_m for d in s])
    np.testing.assert_allclose(depth, (p - 1013.25) * 100.0 / (1025.0 * 9.81))
    assert depth.mean() == pytest.approx(12.0, abs=0.005)


def test_dvl_noise_and_bottom_lock():
    dvl = Dvl(DvlConfig(rate_hz=5.0, sigma_m_s=0.01, water_depth_m=50.0, max_altitude_m=80.0), component_rng(2, "dvl"))
    s = [dvl.update(k * 0.2, _truth(0.0)) for k in range(3000)]
    assert all(d.valid for d in s)
    v = np.array([d.velocity_body_m_s for d in s]) - _truth(0.0)[0:3]
    np.testing.assert_allclose(v.std(axis=0), 0.01, rtol=0.10)
    assert s[0].altitude_m == pytest.approx(38.0)
    high = Dvl(DvlConfig(rate_hz=5.0, water_depth_m=200.0, max_altitude_m=80.0), component_rng(2, "dvl"))
    d = high.update(0.0, _truth(0.0))
    assert not d.valid and math.isnan(d.velocity_body_m_s[0]) and math.isnan(d.altitude_m)
    lossy = Dvl(DvlConfig(rate_hz=5.0, lock_loss_rate=0.2), component_rng(3, "dvl"))
    lost = sum(not lossy.update(k * 0.2, _truth(0.0)).valid for k in range(3000))
    assert binomial_ok(lost, 3000, 0.2)


def test_dvl_water_track_is_the_velocity_through_the_water_from_its_own_stream():
    """Water track: the body velocity less the current in body axes, with its own noise, and turning it on
    leaves the bottom-track samples as they were (their random stream is untouched)."""
    x = _truth(0.0).copy()
    x[9:12] = (0.0, 0.0, math.pi / 2)  # heading east, level
    current = np.array([0.2, 0.0, 0.0])  # setting north: in body axes 0.2 m/s to port
    quiet = Dvl(DvlConfig(rate_hz=5.0, water_track=True, water_sigma_m_s=0.0), component_rng(2, "dvl"),
                component_rng(2, "dvl_water"))
    w = quiet.water_sample(0.0, x.tolist(), current)
    assert w is not None and w.valid and math.isnan(w.altitude_m)
    np.testing.assert_allclose(w.velocity_body_m_s, (x[0], x[1] + 0.2, x[2]), atol=1e-12)
    noisy = Dvl(DvlConfig(rate_hz=5.0, water_track=True, water_sigma_m_s=0.02), component_rng(2, "dvl"),
                component_rng(2, "dvl_water"))
    plain = Dvl(DvlConfig(rate_hz=5.0), component_rng(2, "dvl"), component_rng(2, "dvl_water"))
    assert plain.water_sample(0.0, x.tolist(), current) is None  # off by default
    bottom_a, bottom_b, water = [], [], []
    for k in range(3000):
        bottom_a.append(noisy._sample(k * 0.2, x.tolist()).velocity_body_m_s)
        water.append(noisy.water_sample(k * 0.2, x.tolist(), current).velocity_body_m_s)
        bottom_b.append(plain._sample(k * 0.2, x.tolist()).velocity_body_m_s)
    assert bottom_a == bottom_b
    err = np.array(water) - np.array([x[0], x[1] + 0.2, x[2]])
    np.testing.assert_allclose(err.std(axis=0), 0.02, rtol=0.10)
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=4 * 0.02 / math.sqrt(3000))
    # the suite takes one with every DVL sample when it is given the current, none without it
    cfg = load_scenario().sensors
    assert cfg.dvl.water_track  # the default scenario's DVL has water track
    suite = SensorSuite.from_scenario(load_scenario())
    r = suite.update(0.0, _truth(0.0), np.zeros(3))
    assert r.dvl is not None and r.dvl_water is not None
    assert SensorSuite.from_scenario(load_scenario()).update(0.0, _truth(0.0)).dvl_water is None


# ------------------------------------------------------------------------------------------------ speed helpers


def test_normal_block_is_the_generators_normal_stream_and_uniforms_are_uniform():
    ref = component_rng(5, "x").standard_normal(1000)
    for size in (1, 7, 256, 4096):
        blk = NormalBlock(component_rng(5, "x"), size)
        got = []
        for k in range(200):
            got += blk.take(1 + k % 5) if k % 3 else [blk.one()]
        np.testing.assert_array_equal(got, ref[: len(got)])  # block size does not change the sequence
    u = np.array([NormalBlock.uniform(z) for z in component_rng(6, "x").standard_normal(20_000)])
    assert u.min() > 0.0 and u.max() < 1.0
    # Kolmogorov-Smirnov distance against U(0, 1): 1.63 / sqrt(n) is the 1 % critical value
    d = np.max(np.abs(np.sort(u) - (np.arange(1, u.size + 1) - 0.5) / u.size))
    assert d < 1.63 / math.sqrt(u.size)


def test_rate_schedule_fast_path_matches_the_exact_rule():
    rng = np.random.default_rng(3)
    for period, offset in ((0.02, 0.0), (0.1, 0.0), (1.0 / 3.0, 0.0), (2.0, 0.7), (10.0, 0.0)):
        for dt in (0.02, 0.013, 0.5):
            sched = RateSchedule(period, offset)
            k = 0
            for i in range(3000):
                t = i * dt + (rng.uniform(-1e-10, 1e-10) if i % 7 == 0 else 0.0)
                n = math.floor((t - offset + 1e-9) / period)  # the rule, without the fast path
                expected = n >= k
                if expected:
                    k = n + 1
                assert sched.due(t) == expected, (period, offset, dt, t)


def test_beacon_positions_mapping_and_lazy_hand_over():
    bp = BeaconPositions((10.0, 20.0, 5.0), ((1, 1.0, 0.0, 0.0), (2, 0.0, -2.0, 1.0)))
    assert list(bp) == [1, 2] and len(bp) == 2 and 2 in bp and 3 not in bp
    np.testing.assert_array_equal(bp[2], [10.0, 18.0, 6.0])
    assert bp[2] is bp[2] and dict(bp.items()).keys() == {1, 2}
    cfg = _lbl_config(range_sigma_m=0.0, ping_period_s=1.0)
    net = LblNetwork(cfg, component_rng(6, "lbl"))
    net.set_beacon_positions(BeaconPositions((100.0, 0.0, 10.0), ((1, 0.0, 0.0, 0.0),)))
    np.testing.assert_array_equal(net.beacon_positions()[1], [100.0, 0.0, 10.0])
    net.set_beacon_positions(BeaconPositions((50.0, 0.0, 10.0), ((1, 0.0, 0.0, 0.0),)))
    net.set_beacon_positions({2: [0.0, 70.0, 10.0]})  # a plain mapping after a hand-over: both apply
    pos = net.beacon_positions()
    np.testing.assert_array_equal(pos[1], [50.0, 0.0, 10.0])
    np.testing.assert_array_equal(pos[2], [0.0, 70.0, 10.0])
    r = {x.beacon_id: x for x in _run_lbl(net, 1.0, 0.02)}
    assert r[1].truth_range_m == pytest.approx(math.hypot(50.0, 0.0), abs=1e-9)
    assert r[2].truth_range_m == pytest.approx(70.0, abs=1e-9)
    with pytest.raises(KeyError):
        net.set_beacon_positions(BeaconPositions((0.0, 0.0, 0.0), ((99, 0.0, 0.0, 0.0),)))
    with pytest.raises(ValueError):
        net.set_beacon_positions({1: [math.nan, 0.0, 0.0]})
@pytest.mark.slow
def test_environment_benchmark_runs_and_the_judge_sees_the_docking():
    from benchmarks.sitl_env import COMPONENTS, measure, trajectory

    s = load_scenario()
    xs = trajectory(s)
    assert 10_000 < len(xs) < 20_000  # ~260 s at 1.5 m/s
    r = measure(steps=300, repeats=1, scenario=s)
    assert r["steps"] == 300 and set(r["components"]) == {*COMPONENTS, "all"}
    assert all(v["median_us"] >= 0.0 for v in r["components"].values())
    # the whole approach ends with a docking (the trajectory follows the wandering dock into its entrance)
    judge = DockingJudge.from_scenario(s)
    dock = DockPlatform.from_scenario(s)
    res = None
    for k, x in enumerate(xs):
        res = judge.update(k * s.run.step_s, x, dock.update(k * s.run.step_s, x[6:9]).pose)
        if res is not None:
            break
    assert res is not None and res.docked, res

@pytest.mark.slow
def test_judge_obstacle_early_outs_miss_no_contact(scenario):
    """Random wandering runs among the default obstacles: the judge (bounding circles, clear disc) reports
    the obstacle at the first step where the brute-force capsule test finds contact, and never before."""
    obs = scenario.obstacles
    far_dock = DockPose(0.0, 5000.0, 5000.0, 10.0, 0.0)
    rng = np.random.default_rng(11)
    hits = 0
    centres = [np.array(o.center) if isinstance(o, Circle) else o.array.mean(axis=0) for o in obs]
    for run in range(20):
        judge = DockingJudge(JudgeConfig(obstacles=obs))
        pos = np.array([rng.uniform(0.0, 200.0), rng.uniform(0.0, 220.0), 10.0])
        while min(o.distance(pos) for o in obs) < 4.0:
            pos[:2] = rng.uniform(0.0, 200.0), rng.uniform(0.0, 220.0)
        aim = centres[run % len(centres)] - pos[:2]  # roughly towards an obstacle, then wandering
        psi = math.atan2(aim[1], aim[0]) + rng.normal(0.0, 0.3)
        expected = None
        for k in range(3000):
            psi += rng.normal(0.0, 0.05)
            pos = pos + 0.5 * np.array([math.cos(psi), math.sin(psi), 0.0])
            x = np.zeros(17)
            x[6:9], x[11] = pos, psi
            half = 0.5 * L * np.array([math.cos(psi), math.sin(psi), 0.0])
            touch = [i for i, o in enumerate(obs) if o.segment_distance(pos - half, pos + half) < 0.3]
            res = judge.update(k * 0.02, x, far_dock)
            if touch:
                expected = touch[0]
                assert res is not None and res.reason == "obstacle" and res.obstacle_index == expected, (run, k)
                hits += 1
                break
            assert res is None, (run, k, res)
    assert 10 <= hits < 20, hits  # most runs end on an obstacle, some pass


def test_judge_sea_floor_contact():
    """Sinking level at 0.5 m/s from 10 m over a 20 m floor: the hull (radius 0.3 m) touches it at 19.4 s; at
    0.4 m above the floor it is clear."""
    res = _fly(DockingJudge(JudgeConfig(water_depth_m=20.0)), [-100.0, 0.0, 0.0], [0.0, 0.0, 0.5], t_end=40.0)
    assert res.reason == "floor" and not res.docked and res.time_s == pytest.approx(19.4, abs=0.03)
    j = DockingJudge(JudgeConfig(water_depth_m=20.3 + 0.4, time_limit_s=30.0))
    assert _fly(j, [-100.0, 0.0, 10.0], [0.0, 0.0, 0.0], t_end=40.0).reason == "time_limit"
