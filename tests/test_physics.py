"""Physics of the 6-DOF NPS AUV model (sitl.vehicle.dynamics)."""
from __future__ import annotations

import numpy as np
import pytest

from sitl.vehicle.dynamics import ACT, N_STATE, Environment, SixDofModel, still_water

U0 = 1.6336  # m/s, the reference note's linearisation speed (1300 rpm)

# ../shared/reference/nps-auv.md, linear subsystems at u0 = 1.6336 m/s, rho = 1025, right heave sign.
REF_HEADING_A = np.array([[-0.24647, -0.56070], [-0.04992, -0.51939]])
REF_HEADING_B = np.array([0.10134, -0.12445])
REF_DEPTH_A = np.array([[-0.32793, -0.25793, 0.00759], [0.26720, -0.88385, -0.06554]])
REF_DEPTH_B = np.array([-0.09937, -0.16143])


@pytest.fixture(scope="module")
def model(vehicle) -> SixDofModel:
    return SixDofModel(vehicle)


def simulate(model: SixDofModel, x: np.ndarray, cmd: np.ndarray, seconds: float, dt: float = 0.02,
             env: Environment | None = None) -> np.ndarray:
    env = env or still_water()
    out = [x]
    for _ in range(int(round(seconds / dt))):
        x = model.step(x, cmd, env, dt)
        out.append(x)
    return np.array(out)


def numeric_jacobian(f, x0: np.ndarray) -> np.ndarray:
    cols = []
    for k in range(len(x0)):
        h = 1e-6 * max(1.0, abs(x0[k]))
        d = np.zeros_like(x0)
        d[k] = h
        cols.append((f(x0 + d) - f(x0 - d)) / (2 * h))
    return np.array(cols).T


def test_equilibrium_speed_is_linear_in_rpm(model, vehicle):
    # u0 = 1.2566e-3 n[rpm]: the straight run is an exact equilibrium at that speed ...
    for rpm in (600.0, 1000.0, 1300.0, 1500.0):
        u0 = 1.2566e-3 * rpm
        x = model.trim_state(u0)
        assert x[16] == pytest.approx(rpm, rel=1e-4)
        xdot = model.derivative(x, x[ACT], still_water())
        assert np.abs(xdot[:6]).max() < 1e-5 * u0
    # ... and the vehicle converges to it from rest.
    x = np.zeros(N_STATE)
    x[16] = 1000.0
    traj = simulate(model, x, np.array([0, 0, 0, 0, 1000.0]), 400.0, dt=0.05)
    assert traj[-1, 0] == pytest.approx(1.2566, rel=3e-3)


def test_straight_level_run_holds(model):
    """Neutral fins at 1300 rpm from a disturbed start settle into a straight, level run."""
    x = model.trim_state(1.2, depth_m=10.0)
    x[10] = np.radians(2.0)  # pitch
    x[5] = 0.01  # yaw rate
    cmd = np.array([0, 0, 0, 0, 1300.0])
    traj = simulate(model, x, cmd, 120.0)
    end = traj[-1]
    assert end[0] == pytest.approx(U0, abs=0.02)
    assert np.abs(end[1:6]).max() < 2e-3  # v, w, p, q, r
    assert abs(np.degrees(end[9])) < 0.1 and abs(np.degrees(end[10])) < 0.1  # roll, pitch
    last_20s = traj[-1000:]
    assert np.ptp(last_20s[:, 11]) < np.radians(0.5)  # heading steady
    assert np.ptp(last_20s[:, 8]) < 0.05  # depth steady (level)
    # the initial 2 deg pitch and 0.43 m/s speed deficit move the level run by a bounded amount (measured 0.6 m)
    assert abs(end[8] - 10.0) < 1.0


def test_fin_force_and_moment_signs(model):
    env = still_water()
    base = model.trim_state(U0)
    tau0 = model.generalized_force(base, env)
    delta = np.radians(5.0)
    expectations = {
        12: {1: +1, 5: -1},  # rudder: +Y, -N
        13: {2: -1, 4: -1},  # stern plane: -Z, -M (nose down)
        14: {2: -1, 4: +1},  # port bow plane: -Z, +M (nose up)
        15: {2: -1, 4: +1},  # starboard bow plane
    }
    for idx, signs in expectations.items():
        x = base.copy()
        x[idx] = delta
        dtau = model.generalized_force(x, env) - tau0
        for dof, sign in signs.items():
            assert np.sign(dtau[dof]) == sign, (idx, dof, dtau)
            assert abs(dtau[dof]) > 10.0
    # and the motion that follows: +rudder turns to port, +stern plane pitches the nose down and dives
    cmd = base[ACT].copy()
    cmd[0] = delta
    turn = simulate(model, base, cmd, 10.0)
    assert turn[-1, 5] < -0.005 and turn[-1, 11] < -0.02
    cmd = base[ACT].copy()
    cmd[1] = delta
    dive = simulate(model, base, cmd, 10.0)
    assert dive[-1, 10] < -0.02 and dive[-1, 8] > 0.2


def test_linear_subsystems_match_reference(model):
    """Numeric Jacobian at u0 = 1.6336 m/s against the reference note, to 1e-3.

    The decoupled subsystems of eqs. (11) and (12) restrict the 6-DOF model to sway-yaw and heave-pitch:
    the Jacobian of its generalized force, divided by the matching block of M."""
    x0 = model.trim_state(U0)
    env = still_water()
    G = numeric_jacobian(lambda x: model.generalized_force(x, env), x0)
    M = model.m_rb + model.m_a
    h, d = [1, 5], [2, 4]
    a_head = np.linalg.solve(M[np.ix_(h, h)], G[np.ix_(h, h)])
    b_head = np.linalg.solve(M[np.ix_(h, h)], G[h, 12])
    a_depth = np.linalg.solve(M[np.ix_(d, d)], G[np.ix_(d, [2, 4, 10])])
    b_depth = np.linalg.solve(M[np.ix_(d, d)], G[d, 13])
    np.testing.assert_allclose(a_head, REF_HEADING_A, atol=1e-3)
    np.testing.assert_allclose(b_head, REF_HEADING_B, atol=1e-3)
    np.testing.assert_allclose(a_depth, REF_DEPTH_A, atol=1e-3)
    np.testing.assert_allclose(b_depth, REF_DEPTH_B, atol=1e-3)
    # The heave sign: Z_q + m u0 (Newton), not Z_q - m u0.
    zq = model.cfg.dim("Zq") * U0
    assert G[2, 4] == pytest.approx(zq + model.cfg.mass_kg * U0, rel=1e-6)
    # The full 17-state Jacobian keeps the roll coupling through M (sway-roll m z_G, products of inertia):
    # still within 5e-3 of the decoupled matrices, and the kinematic rows are exact.
    J = numeric_jacobian(lambda x: model.derivative(x, x0[ACT], env), x0)
    np.testing.assert_allclose(J[np.ix_(h, h)], REF_HEADING_A, atol=5e-3)
    np.testing.assert_allclose(J[np.ix_(d, [2, 4, 10])], REF_DEPTH_A, atol=5e-3)
    assert J[10, 4] == pytest.approx(1.0) and J[8, 10] == pytest.approx(-U0) and J[8, 2] == pytest.approx(1.0)
    # Adding C_A(nu_r) built from M_A (Fossen's construction) would double count the measured Munk moment
    # (see the module docstring): the yaw-from-sway coefficient moves far from the data set's.
    ca = numeric_jacobian(lambda nu: added_mass_coriolis(model.m_a, nu), x0[:6])
    a_with_ca = np.linalg.solve(M[np.ix_(h, h)], G[np.ix_(h, h)] - ca[np.ix_(h, h)])
    assert a_head[1, 0] == pytest.approx(-0.04992, abs=1e-4)
    assert a_with_ca[1, 0] < -0.3  # about -0.333 1/s: not the vehicle of the reference note


def added_mass_coriolis(m_a: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C_A(nu) nu from M_A (Fossen 2011, eq. 6.43), only to show what adding it would do."""
    a = m_a @ nu
    return np.concatenate([np.cross(nu[3:], a[:3]), np.cross(nu[:3], a[:3]) + np.cross(nu[3:], a[3:])])


def test_unpowered_vehicle_slows_down_and_settles(model):
    x = model.trim_state(U0, depth_m=20.0)
    cmd = np.zeros(5)
    traj = simulate(model, x, cmd, 600.0, dt=0.05)
    u = traj[:, 0]
    assert np.all(np.diff(u) <= 1e-9)  # monotonic deceleration
    assert u[-1] < 0.2 and u[-1] > 0.0
    assert np.abs(np.degrees(traj[:, 9:11])).max() < 1.0  # roll and pitch stay small
    assert np.abs(traj[-1, 1:6]).max() < 1e-3
    assert abs(traj[-1, 8] - 20.0) < 1.0  # neutrally buoyant: no sinking


def test_drifts_with_the_current(model):
    """At rest in a 0.2 m/s beam current the vehicle is carried along with the water.

    Sway and heave relative to the water die out; the surge part decays slowly (quadratic drag only, and the
    data set's positive X_vv turns some of the initial sway into forward speed)."""
    env = Environment(np.array([0.0, 0.2, 0.0]), np.zeros(6))
    x = model.trim_state(0.0, depth_m=10.0)
    traj = simulate(model, x, np.zeros(5), 600.0, dt=0.05, env=env)
    end = traj[-1]
    vel_ned = (end[6:9] - traj[-21, 6:9]) / 1.0
    assert vel_ned[1] == pytest.approx(0.2, abs=0.03)  # carried along with the current
    rot_psi = end[11]
    v_r = end[1] - (-np.sin(rot_psi) * 0.0 + np.cos(rot_psi) * 0.2)
    assert abs(v_r) < 0.005 and abs(end[2]) < 0.005
    rel = np.linalg.norm(np.diff(traj[:, 6:9], axis=0) / 0.05 - [0.0, 0.2, 0.0], axis=1)
    assert rel[-1] < 0.5 * rel[0] and rel[-1] < 0.1


def test_rk4_converges_at_fourth_order(model):
    x = model.trim_state(U0)
    x[12] = np.radians(10.0)
    cmd = np.array([np.radians(-10.0), np.radians(5.0), 0, 0, 1300.0])
    ref = simulate(model, x, cmd, 4.0, dt=0.0025)[-1]
    e1 = np.abs(simulate(model, x, cmd, 4.0, dt=0.04)[-1][:12] - ref[:12]).max()
    e2 = np.abs(simulate(model, x, cmd, 4.0, dt=0.02)[-1][:12] - ref[:12]).max()
    assert e2 < e1 and e1 / e2 > 6.0  # rate-limited actuators are only piecewise smooth


def test_actuator_lag_rate_limit_and_saturation(model, vehicle):
    x = model.trim_state(U0)
    cmd = np.array([np.radians(45.0), 0, 0, 0, 1300.0])  # beyond the 20 deg limit
    traj = simulate(model, x, cmd, 3.0, dt=0.01)
    rudder = traj[:, 12]
    rate = np.diff(rudder) / 0.01
    assert rate.max() <= vehicle.fin_rate_rad_s * 1.0001
    assert rate.max() >= vehicle.fin_rate_rad_s * 0.999  # the rate limit is actually reached
    assert rudder.max() <= vehicle.fin_max_rad + 1e-12
    assert rudder[-1] == pytest.approx(vehicle.fin_max_rad, abs=np.radians(0.05))
    # small steps are lag-limited: 63 % after one time constant
    x = model.trim_state(U0)
    traj = simulate(model, x, np.array([np.radians(1.0), 0, 0, 0, 1300.0]), 0.1, dt=0.001)
    assert traj[-1, 12] == pytest.approx(np.radians(1.0) * (1 - np.exp(-1)), rel=0.01)


def test_a_neutral_hull_that_breaches_falls_back_and_never_leaves_the_water(model, vehicle):
    """A neutrally buoyant hull rising at 0.6 m/s with everything stopped: as it breaches it loses buoyancy and
    falls back below the surface, where (neutral) nothing brings it up again: only a reserve of buoyancy
    floats a vehicle."""
    h2 = 0.5 * vehicle.cf_height_m
    x = model.trim_state(0.0, depth_m=1.5)
    x[2] = -0.6  # heave, body z down: rising
    traj = simulate(model, x, np.zeros(5), 60.0)
    assert traj[:, 8].min() > 0.0  # the origin never leaves the water ...
    assert traj[:, 8].min() < h2 - 0.1  # ... though the hull breached
    assert traj[-1, 8] > h2 + 0.5  # and it sank back
@pytest.mark.slow
def test_a_positively_buoyant_hull_surfaces_and_floats_at_its_equilibrium_draught(vehicle):
    """B = 1.005 W (a typical reserve, and the sweep's +0.5 % bound): from 5 m at rest it rises and floats with
    the wet share W / B, i.e. at origin depth h W / B - h / 2; the Python and C paths agree."""
    from dataclasses import replace

    light = replace(vehicle, buoyancy_n=1.005 * vehicle.weight_n)
    h = vehicle.cf_height_m
    z_eq = h * light.weight_n / light.buoyancy_n - 0.5 * h
    for kernel in ("c", "python"):
        m = SixDofModel(light)
        if kernel == "python":
            m._ck = None
        traj = simulate(m, m.trim_state(0.0, depth_m=5.0), np.zeros(5), 100.0)
        assert traj[:, 8].min() > 0.0
        assert traj[-1, 8] == pytest.approx(z_eq, abs=0.01)
        assert np.ptp(traj[-250:, 8]) < 0.01
