"""The laws' robustness by design (benchmarks/robustness.py, docs/architecture.md): the gains designed on the
vehicle file hold the plants of the plant-deviation sweep, with the motion filter's lags; and the heading
reference carries the sway of a turn, so the feed-forward is the model's turning rudder."""
from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control.design_model import DesignModel, Subsystem
from autopilot.control.reference import RefState, heading_desired
from benchmarks.robustness import analyse
from configs.vehicle import load_vehicle


@pytest.fixture(scope="module")
def figures() -> dict:
    return analyse()


@pytest.mark.parametrize("sub", ["heading", "depth"])
def test_every_corner_of_the_plant_box_is_stable_with_margin(figures: dict, sub: str) -> None:
    for row in figures[sub]:
        if row["speed_m_s"] < 1.0:
            continue  # docking speed and above: what the mission flies
        assert row["abscissa_nominal_1_s"] < -0.05
        # the worst +-20 % corner keeps at least 60 % of the nominal decay rate
        assert row["abscissa_worst_1_s"] < 0.6 * row["abscissa_nominal_1_s"] < 0.0
        assert row["phase_margin_deg"] >= 45.0
        # the fin servo and the 20 ms tick are far inside it
        assert row["delay_margin_s"] >= 1.0
        low, high = row["gain_margin"]
        assert low < 0.5 and high > 2.0


def test_a_heavy_vehicle_is_held_within_the_planes_at_docking_speed(figures: dict) -> None:
    fin_max_deg = math.degrees(load_vehicle().fin_max_rad)
    for row in figures["depth"]:
        if row["speed_m_s"] >= 1.0:
            trim = row["buoyancy_trim_deg"]
            assert 0.0 < trim["pitch"] < 5.0  # heavy: nose up
            assert abs(trim["stern_plane"]) < 0.25 * fin_max_deg


def test_turn_sway_makes_the_reference_a_steady_turn_of_the_model() -> None:
    """With v_d from turn_sway, x_d_dot - A x_d is in B's range (the feed-forward is exact), and the rudder it
    asks for is the model's steady-turn rudder; with the paper's v_d = 0 it is a small part of it."""
    model = DesignModel(load_vehicle(), Subsystem.HEADING)
    sway = model.turn_sway()
    for u in (1.0, 1.5):
        a, b = model.linear(u)
        r = math.radians(1.0)
        # the steady turn of the linear model at r: [a00 b0; a10 b1] [v; delta] = -[a01; a11] r
        v_ss, delta_ss = np.linalg.solve([[a[0, 0], b[0, 0]], [a[1, 0], b[1, 0]]], [-a[0, 1] * r, -a[1, 1] * r])
        x_d, x_d_dot = heading_desired(RefState(0.3, r), u, 0.3, sway)
        assert x_d[0] == pytest.approx(v_ss, rel=1e-9)
        res = x_d_dot - a @ x_d
        ff = float(b[:, 0] @ res) / float(b[:, 0] @ b[:, 0])
        assert np.allclose(res, b[:, 0] * ff, atol=1e-12)
        assert ff == pytest.approx(delta_ss, rel=1e-9)
        x0, x0_dot = heading_desired(RefState(0.3, r), u, 0.3)
        ff0 = float(b[:, 0] @ (x0_dot - a @ x0)) / float(b[:, 0] @ b[:, 0])
        assert abs(ff0) < 0.2 * abs(delta_ss)  # what the paper's reference left to the feedback
    with pytest.raises(ValueError):
        DesignModel(load_vehicle(), Subsystem.DEPTH).turn_sway()


@pytest.mark.parametrize("plant, max_err_deg", [({}, 0.8), ({"yaw_sway_scale": 1.2, "rudder_scale": 0.8}, 1.4)])
def test_the_vehicle_follows_a_turning_reference_closely(plant: dict, max_err_deg: float) -> None:
    """The 6-DOF vehicle (the design's file, and the plant sweep's hardest corner) flown by Steering through a
    30 deg turn at the docking speed, the reference at 1 deg/s (the mean of the terminal phase's): the heading
    stays within max_err_deg of the reference. With the paper's v_d = 0, which left the turning rudder to the
    feedback, it fell 1.4 and 2.0 deg behind."""
    from autopilot.steering import Steering
    from configs.control import load_control
    from configs.scenario import PlantConfig
    from sitl.vehicle.dynamics import SixDofModel, still_water

    vehicle = load_vehicle()
    sim = SixDofModel(PlantConfig.from_groups(plant).apply(vehicle))
    steering = Steering(vehicle, load_control())
    steering.heading_ref_omega, steering.heading_ref_rate_max = 0.5, math.radians(1.0)
    x = sim.trim_state(1.0, depth_m=8.0, psi_rad=0.0)
    env = still_water()
    cmd = np.array([0.0, 0.0, 0.0, 0.0, x[16]])
    target = math.radians(30.0)
    errs, dt = [], 0.02
    for i in range(int(60.0 / dt)):
        out = steering.step(i * dt, target, 8.0, psi=x[11], r=x[5], theta=x[10], q=x[4], depth=x[8],
                            v_r=x[1], w_r=x[2], u_r=x[0])
        cmd[0], cmd[1] = out.rudder_rad, out.stern_rad
        errs.append(abs(math.remainder(x[11] - steering.ref_h.y, 2 * math.pi)))
        for _ in range(2):
            x = sim.step(x, cmd, env, dt / 2)
    assert abs(math.degrees(x[11]) - 30.0) < 0.5  # it gets there
    assert math.degrees(max(errs)) < max_err_deg


@pytest.mark.parametrize("law", ["sdre_hosmc", "hosmc"])
def test_a_set_point_turning_steadily_is_tracked_by_the_heading_reference_without_lag_when_its_rate_is_given(
        law: str) -> None:
    """The heading reference's rate command is omega (target - y) within its rate limit: a set-point turning at
    2 deg/s (a docking path's 35 m loop at 1.2 m/s) leaves it rate / omega behind (13 deg at control.toml's
    0.15 rad/s), which the vehicle then flew outside the loop (sweep seed 613 nominal #26). With the
    set-point's rate fed forward (Steering.step's psi_d_rate) the lag is gone, on the compiled SDRE-HOSMC step
    and on the Python path alike."""
    from autopilot.steering import Steering
    from configs.control import load_control

    control = load_control()
    assert control.heading.ref_omega == pytest.approx(0.15) and math.degrees(control.heading.ref_rate_max) >= 2.5
    rate, dt = math.radians(2.0), 0.02
    lags = {}
    for ff in (0.0, rate):
        steering = Steering(load_vehicle(), control, law)
        t = 0.0
        for i in range(int(80.0 / dt)):
            t = i * dt
            ref = steering.ref_h
            psi = 0.0 if ref is None else ref.y  # the vehicle on its reference: only the reference matters here
            steering.step(t, math.remainder(rate * t, 2 * math.pi), 8.0, psi=psi, r=rate, theta=0.0, q=0.0,
                          depth=8.0, v_r=0.0, w_r=0.0, u_r=1.2, psi_d_rate=ff)
        lags[ff] = math.degrees(math.remainder(rate * t - steering.ref_h.y, 2 * math.pi))
        assert math.degrees(steering.ref_h.y_dot) == pytest.approx(2.0, abs=0.05)
    assert lags[0.0] == pytest.approx(math.degrees(rate / control.heading.ref_omega), abs=0.5)  # 13.3 deg
    assert abs(lags[rate]) < 0.1


def test_a_set_point_rate_beyond_the_reference_s_rate_limit_is_held_to_it() -> None:
    """A kink's rate (90 deg over a 10 m leg at 1.5 m/s: 13.5 deg/s) fed forward unbounded would shift the
    reference's target by 90 deg; it is held within the rate limit, so the target moves by rate_max / omega."""
    from autopilot.steering import Steering
    from configs.control import load_control

    control = load_control()
    refs = []
    for ff in (control.heading.ref_rate_max, math.radians(13.5)):
        steering = Steering(load_vehicle(), control, "hosmc")
        for i in range(200):
            steering.step(i * 0.02, 0.0, 8.0, psi=0.0, r=0.0, theta=0.0, q=0.0, depth=8.0, v_r=0.0, w_r=0.0,
                          u_r=1.5, psi_d_rate=ff)
        refs.append(steering.ref_h)
    assert refs[0] == refs[1]
