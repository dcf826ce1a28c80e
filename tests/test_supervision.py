"""Pure fault detection (autopilot.supervision) and the simulator's fault hooks (sitl.faults), with numbers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.supervision import Failsafes, FinSupervisor, SensorSupervisor
from configs.scenario import FaultSpec, load_scenario, parse_fault
from drivers.fin_codec import FAULT_ACTUATOR
from sitl.faults import FaultInjector
from sitl.world import World


def test_fin_supervisor_mismatch_and_actuator_bit():
    f = FinSupervisor(0.5, math.radians(5.0), 2.0)
    assert f.actuator_fault_bit == FAULT_ACTUATOR  # one protocol fact in two places: checked here
    cmd = (0.0, 0.0, 0.0, 0.0)
    for k in range(150):  # 6 deg off for 3 s at 50 Hz
        f.on_status(0.02 * k, (math.radians(6.0), 0.0, 0.0, 0.0), cmd, 0)
        if f.fault:
            break
    assert f.fault.startswith("fin position mismatch") and 0.02 * k == pytest.approx(2.0)
    g = FinSupervisor(0.5, math.radians(5.0), 2.0)
    g.on_status(1.0, cmd, cmd, FAULT_ACTUATOR)
    assert g.fault == "the fin node reports an actuator fault"


def _full_rudder(yaw_rate_deg_s, seconds: float, *, speed: float = 1.3, rudder_deg: float = 20.0,
                 wrap_from_deg: float = 170.0, prop_speed: float = 1.3) -> tuple[FinSupervisor, float | None]:
    """Full rudder (positive: a port turn for the NPS AUV's Ndr < 0) held while the heading turns at the rate
    given (deg/s, or a function of time; crossing +-180 deg on the way); the fault and when it came."""
    f = FinSupervisor(0.5, math.radians(5.0), 2.0, steer_check_s=10.0, steer_min_turn_rad=math.radians(5.0),
                      rudder_sign=-1.0, fin_max_rad=math.radians(20.0))
    rate = yaw_rate_deg_s if callable(yaw_rate_deg_s) else (lambda _t: yaw_rate_deg_s)
    yaw = math.radians(wrap_from_deg)
    for k in range(int(seconds / 0.02)):
        t = 0.02 * k
        yaw += math.radians(rate(t)) * 0.02
        f.on_steering(t, math.radians(rudder_deg), math.atan2(math.sin(yaw), math.cos(yaw)), speed, prop_speed)
        if f.fault:
            return f, t
    return f, None


def test_a_rudder_without_effect_is_found_after_the_check_time_and_a_working_one_never():
    assert _full_rudder(-3.4, 30.0)[1] is None  # a working rudder: 3.4 deg/s its way (to port), even across 180
    assert _full_rudder(-1.2, 30.0)[1] is None  # slow: 6 deg in each 5 s
    # a turn the other way reversed: +3.4 deg/s at first, the rudder's way after 5 s (-8.5 deg net at 10 s)
    assert _full_rudder(lambda t: 3.4 - 1.36 * t if t < 5.0 else -3.4, 30.0)[1] is None
    f, t = _full_rudder(0.02, 30.0)  # lost: the heading stands
    assert t == pytest.approx(10.0) and f.fault.startswith("rudder without effect: full rudder for 10 s")
    assert _full_rudder(-0.6, 30.0)[1] == pytest.approx(10.0)  # 3 deg in 5 s: the lost rudder's drift
    assert _full_rudder(+3.4, 30.0)[1] == pytest.approx(10.0)  # turning the wrong way is no effect either
    assert _full_rudder(0.0, 30.0, speed=0.5)[1] is None  # below steerage way a rudder cannot turn anything
    # braking (propeller astern, or ahead slower than steerage way) takes the rudder's authority: not judged
    assert _full_rudder(0.0, 30.0, prop_speed=-0.9)[1] is None
    assert _full_rudder(0.0, 30.0, prop_speed=0.5)[1] is None
    assert _full_rudder(0.0, 30.0, prop_speed=0.7)[1] == pytest.approx(10.0)  # at steerage way it is
    assert _full_rudder(0.0, 30.0, rudder_deg=17.0)[1] is None  # not saturated: the heading loop is in charge


def test_stuck_depth_sensor_is_found_after_n_identical_samples_not_before():
    s = SensorSupervisor(stuck_samples=20, prop_ratio=0.4, prop_s=20.0)
    rng = np.random.default_rng(1)
    for p in 1800.0 + rng.normal(0.0, 2.0, 1000):  # a working sensor: never
        s.on_pressure(float(p))
    assert s.depth_fault is None
    moved = [s.on_pressure(1812.5) for _ in range(19)]
    assert moved[0] and not any(moved[1:]) and s.depth_fault is None
    s.on_pressure(1812.5)
    assert s.depth_fault == "depth sensor stuck: 20 samples at 1812.50 hPa"


def test_propulsion_loss_needs_the_speed_below_the_ratio_for_the_whole_time():
    s = SensorSupervisor(stuck_samples=20, prop_ratio=0.4, prop_s=20.0)
    for k in range(300):  # half thrust: 0.7 of the model's speed, never a fault
        s.on_speed(0.2 * k, 1.05, 1.5)
    assert s.prop_fault is None
    for k in range(99):  # below 0.6 m/s for 19.6 s
        s.on_speed(100.0 + 0.2 * k, 0.5, 1.5)
    assert s.prop_fault is None
    s.on_speed(100.0 + 0.2 * 100, 0.5, 1.5)
    assert s.prop_fault.startswith("propulsion lost: 0.50 m/s over ground against 1.50 m/s")
    slow_start = SensorSupervisor(20, 0.4, 20.0)
    for k in range(200):  # from rest the model's prediction starts low too: no fault below 0.3 m/s
        slow_start.on_speed(0.2 * k, 0.0, 0.25)
    assert slow_start.prop_fault is None


def test_failsafes_name_the_new_faults():
    fs = Failsafes(30.0, 15.0, 50.0, {"nav": "surface", "fin": "surface", "depth": "surface",
                                      "depth_sensor": "surface", "propulsion": "hold"})
    new = fs.evaluate(nav_initialised=True, since_range_s=0.0, nav_sigma_m=1.0, depth_m=60.0, fin_fault=None,
                      depth_fault="stuck", prop_fault="lost")
    assert [(n, a) for n, a, _ in new] == [("depth_sensor", "surface"), ("propulsion", "hold")]  # stuck: no limit


def test_fault_injector_hooks():
    inj = FaultInjector((parse_fault("fin_jam@10:fin=0,angle_deg=15"),
                         parse_fault("prop_degraded@10:thrust_factor=0.25"),
                         parse_fault("fin_offset@10+5:fin=1,offset_deg=2")), hpa_per_m=100.55)
    cmd = np.array([0.1, 0.0, 0.0, 0.0, 1000.0])
    assert inj.water_command(5.0, cmd) is cmd
    w = inj.water_command(12.0, cmd)
    assert w[0] == pytest.approx(math.radians(15.0)) and w[1] == pytest.approx(math.radians(2.0))
    assert w[4] == pytest.approx(500.0)  # thrust ~ n^2: x 0.25 is half the speed
    m = inj.measured(12.0, w, cmd)
    assert m[0] == pytest.approx(math.radians(15.0)) and m[1] == pytest.approx(0.0) and m[4] == pytest.approx(1000.0)
    assert inj.water_command(16.0, cmd)[1] == 0.0  # the offset lasted 5 s
    assert inj.node_faults(12.0) == 0
    assert FaultInjector((FaultSpec("actuator_fault", 1.0),), 100.0).node_faults(2.0) == FAULT_ACTUATOR


def test_world_sensor_faults():
    base = load_scenario()
    from dataclasses import replace

    sc = replace(base, faults=(parse_fault("depth_stuck@1"), parse_fault("heading_step@1:step_deg=10"),
                               parse_fault("dvl_lost@1")))
    clean, faulty = World(base), World(sc)
    depths, yaws = [], []
    for _ in range(200):
        a, b = clean.sense(), faulty.sense()
        if b.readings.depth is not None and b.t_s >= 1.0:
            depths.append(b.readings.depth.pressure_hpa)
        if a.readings.ahrs is not None and b.t_s >= 1.0:
            yaws.append(math.degrees(b.readings.ahrs.yaw_rad - a.readings.ahrs.yaw_rad))
        if b.readings.dvl is not None and b.t_s >= 1.0:
            assert not b.readings.dvl.valid
        cmd = np.array([0.0, 0.05, 0.0, 0.0, 1200.0])
        clean.advance(cmd)
        faulty.advance(cmd)
    assert len(depths) > 10 and len(set(depths)) == 1
    assert np.allclose(yaws, 10.0)
