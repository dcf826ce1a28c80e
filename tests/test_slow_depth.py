"""The stern plane below its control reversal speed (autopilot.control.slow_depth): the reversal itself, in the
design model and in the 6-DOF plant, and the slow depth law's behaviour."""
from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control.design_model import DesignModel, Subsystem
from autopilot.control.slow_depth import SlowDepth, reversal_speed, steady_gain, vertical_speed
from configs.control import load_control


@pytest.fixture(scope="module")
def law(vehicle) -> SlowDepth:
    return SlowDepth(vehicle, load_control().slow_depth)


def test_the_plane_reverses_at_0_4_m_s_in_the_design_model(vehicle):
    model = DesignModel(vehicle, Subsystem.DEPTH)
    u_rev = reversal_speed(model)
    assert 0.38 < u_rev < 0.42, u_rev  # 0.399 m/s
    assert steady_gain(model, 0.2) < 0.0 < steady_gain(model, 1.5)  # below it ds > 0 lifts; at cruise it dives
    assert steady_gain(model, u_rev) == pytest.approx(0.0, abs=2e-3)


@pytest.mark.parametrize("u0", [0.2, 0.7])
def test_the_6dof_plant_rises_below_the_reversal_and_dives_above_it_on_the_same_plane(vehicle, u0):
    """The plant (sitl.vehicle.dynamics), not the design model: held at +10 deg of stern plane for 300 s, the
    hull goes the way, and at about the speed, that steady_gain says."""
    from sitl.vehicle.dynamics import SixDofModel, still_water

    plant, env = SixDofModel(vehicle), still_water()
    x = plant.trim_state(u0, depth_m=20.0)
    ds = math.radians(10.0)
    cmd = np.array([0.0, ds, 0.0, 0.0, x[16]])
    z = []
    for _k in range(int(300.0 / 0.05)):
        x = plant.step(x, cmd, env, 0.05)
        z.append(x[8])
    z_dot = (z[-1] - z[-2001]) / 100.0  # the last 100 s
    expected = steady_gain(DesignModel(vehicle, Subsystem.DEPTH), u0) * ds
    assert math.copysign(1.0, z_dot) == math.copysign(1.0, expected), (z_dot, expected)
    assert z_dot == pytest.approx(expected, rel=0.35), (z_dot, expected)


def test_the_law_acts_only_well_below_the_reversal(law):
    assert 0.05 < law.min_speed_m_s < 0.12 and 0.3 < law.max_speed_m_s < 0.38, (law.min_speed_m_s,
                                                                                 law.max_speed_m_s)
    out = law.step(0.0, 5.0, 4.0, 0.0, 0.6)  # 1 m shallow at 0.6 m/s: not its speed
    assert not out.active and out.stern_rad == 0.0
    law.reset()


def test_shallow_of_the_depth_it_puts_the_plane_trailing_edge_up_slewed(law):
    law.reset()
    out = [law.step(0.1 * k, 5.0, 4.7, 0.0, 0.15) for k in range(301)]  # 0.3 m shallow at 0.15 m/s, 30 s
    ds = np.array([o.stern_rad for o in out])
    assert all(o.active for o in out)
    assert np.all(ds <= 0.0) and ds[-1] < -math.radians(15.0)  # ds < 0 dives below the reversal
    assert np.abs(np.diff(ds)).max() <= math.radians(1.0) * 0.1 + 1e-12  # rate_limit_deg_s
    assert ds.min() >= -law.fin_max_rad
    law.reset()


def test_the_law_holds_a_heave_model_against_a_steady_lift(law):
    """The hull's heave at 0.1 m/s (tau z_ddot + z_dot = G ds + d) with the cross-flow lift of a crabbing hull,
    a steady rise d = -0.006 m/s: without the plane it leaves the 1 m band in ~3 min (and the hold gave the
    point up); with the law it stays within 0.5 m and comes back within 5 cm (the integral)."""
    law.reset()
    u, dt, d = 0.1, 0.1, -0.006
    tau = law._m33 / (law._zw * u)
    g = law.gain(u)
    z, z_dot, ds = 5.0, 0.0, 0.0
    depths = []
    for k in range(int(1500.0 / dt)):
        ds = law.step(k * dt, 5.0, z, z_dot, u).stern_rad
        z_dot += dt * (g * ds + d - z_dot) / tau
        z += dt * z_dot
        depths.append(z)
    err = np.abs(np.array(depths) - 5.0)
    assert err.max() < 0.5, err.max()
    assert err[-3000:].max() < 0.05, err[-3000:].max()
    law.reset()


def test_a_gap_starts_the_law_afresh(law):
    law.reset()
    for k in range(200):
        law.step(0.1 * k, 5.0, 4.98, 0.0, 0.15)  # 2 cm shallow: the plane not saturated
    assert law.integral_m_s > 0.0 and law.stern_rad < 0.0
    out = law.step(100.0, 5.0, 5.0, 0.0, 0.15)  # 80 s later
    assert out.stern_rad == 0.0 and law.integral_m_s == 0.0
    law.reset()


def test_vertical_speed_of_a_pitched_hull():
    assert vertical_speed(1.0, 0.0, math.radians(10.0)) == pytest.approx(-math.sin(math.radians(10.0)))  # nose up
    assert vertical_speed(0.0, 0.2, 0.0) == pytest.approx(0.2)
