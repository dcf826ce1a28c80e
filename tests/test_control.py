"""Design models and control laws of autopilot/control."""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from autopilot.control import make_law
from autopilot.control.design_model import DesignModel, Subsystem
from autopilot.control.reference import RefState, reference_step
from configs.control import LAWS, load_control
from sitl.vehicle.dynamics import SixDofModel, still_water


@pytest.fixture(scope="module")
def control():
    return load_control()


def _sim_subsystem(vehicle, u0: float, sub: Subsystem) -> tuple[np.ndarray, np.ndarray]:
    """The 6-DOF simulator's Jacobian restricted to a subsystem (the decoupling of eqs. 11-12)."""
    model = SixDofModel(vehicle)
    x0 = model.trim_state(u0)
    env = still_water()
    f = lambda x: model.generalized_force(x, env)  # noqa: E731
    cols = []
    for k in range(len(x0)):
        d = np.zeros_like(x0)
        h = 1e-6 * max(1.0, abs(x0[k]))
        d[k] = h
        cols.append((f(x0 + d) - f(x0 - d)) / (2 * h))
    G = np.array(cols).T
    M = model.m_rb + model.m_a
    dofs, states, fin = ([1, 5], [1, 5], 12) if sub is Subsystem.HEADING else ([2, 4], [2, 4, 10], 13)
    mb = M[np.ix_(dofs, dofs)]
    return np.linalg.solve(mb, G[np.ix_(dofs, states)]), np.linalg.solve(mb, G[dofs, fin])


@pytest.mark.parametrize("u0", [1.0, 1.6336, 1.885])
@pytest.mark.parametrize("sub", [Subsystem.HEADING, Subsystem.DEPTH])
def test_design_model_matches_the_simulator_at_every_speed(vehicle, u0, sub):
    a, b = DesignModel(vehicle, sub).linear(u0)
    a_sim, b_sim = _sim_subsystem(vehicle, u0, sub)
    ncols = a_sim.shape[1]
    np.testing.assert_allclose(a[:2, :ncols], a_sim, atol=1e-6)
    np.testing.assert_allclose(b[:2, 0], b_sim, atol=1e-6)
    if sub is Subsystem.DEPTH:
        assert a[3, 0] == 1.0 and a[3, 2] == pytest.approx(-u0)  # z_dot = w - u0 theta


def test_sdc_form_reproduces_the_nonlinear_terms(vehicle):
    dm = DesignModel(vehicle, Subsystem.DEPTH)
    x = np.array([0.1, 0.02, math.radians(30.0), 3.0])
    a, _ = dm.sdc(x, 1.5)
    z_dot = (a @ x)[3]
    assert z_dot == pytest.approx(0.1 * math.cos(x[2]) - 1.5 * math.sin(x[2]), rel=1e-12)
    a0, _ = dm.linear(1.5)
    assert abs(a[1, 2]) < abs(a0[1, 2])  # restoring falls off as sin(theta)/theta
    assert a[0, 0] < a0[0, 0]  # cross-flow drag adds damping with |w|


@pytest.mark.parametrize("sub", [Subsystem.HEADING, Subsystem.DEPTH])
def test_smc_surface_is_the_left_null_vector(vehicle, control, sub):
    law = make_law("smc_sat", sub, vehicle, control)
    a, b = law.model.linear(1.64)  # on a 0.02 m/s bin of the speed schedule
    srf = law.surface(1.6336)
    ac = a - b @ srf.k[None, :]
    np.testing.assert_allclose(srf.h @ ac, 0.0, atol=1e-9)
    poles = control.heading.poles if sub is Subsystem.HEADING else control.depth.poles
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(ac).real), np.sort(poles), atol=1e-6)
    assert srf.h[law.model.output] == 1.0


def _inputs(sub: Subsystem):
    if sub is Subsystem.HEADING:
        return np.array([0.05, 0.01, 0.3]), np.array([0.0, 0.0, 0.0])
    return np.array([0.02, 0.0, 0.05, 12.0]), np.array([0.0, 0.0, 0.0, 10.0])


@pytest.mark.parametrize("name", LAWS)
@pytest.mark.parametrize("sub", [Subsystem.HEADING, Subsystem.DEPTH])
def test_laws_are_pure_and_respect_fin_limits(vehicle, control, name, sub):
    x, xd = _inputs(sub)
    law = make_law(name, sub, vehicle, control)
    s0 = law.initial_state()
    o1, s1 = law.update(s0, 0.0, x, xd, 1.6)
    o1b, s1b = make_law(name, sub, vehicle, control).update(s0, 0.0, x, xd, 1.6)
    assert o1 == o1b and s1 == s1b  # same state and inputs, same command and next state
    assert s0 == law.initial_state()  # the input state is not mutated
    for scale in (1.0, 50.0, -50.0):
        state = law.initial_state()
        for i in range(200):
            out, state = law.update(state, i * 0.02, x * scale, xd, 1.6)
            assert abs(out.fin_rad) <= vehicle.fin_max_rad + 1e-15
    # a small error in the other sense gives a command of the other sign
    o_pos, _ = make_law(name, sub, vehicle, control).update(s0, 0.0, x * 0.1 + xd * 0.9, xd, 1.6)
    o_neg, _ = make_law(name, sub, vehicle, control).update(s0, 0.0, -x * 0.1 + xd * 1.1, xd, 1.6)
    assert o_pos.fin_rad * o_neg.fin_rad < 0


def test_heading_error_is_wrapped(vehicle, control):
    law = make_law("smc_tanh", Subsystem.HEADING, vehicle, control)
    s = law.initial_state()
    near, _ = law.update(s, 0.0, np.array([0.0, 0.0, math.radians(179.0)]), np.array([0, 0, math.radians(-179.0)]), 1.6)
    small, _ = law.update(s, 0.0, np.array([0.0, 0.0, math.radians(-2.0)]), np.zeros(3), 1.6)
    assert near.sigma == pytest.approx(small.sigma, abs=1e-9)


def test_sdre_gain_is_the_lqr_gain_of_the_sdc_model(vehicle, control):
    law = make_law("sdre_hosmc", Subsystem.DEPTH, vehicle, control)
    x = np.array([0.05, 0.01, math.radians(10.0), 8.0])
    state = law.initial_state()
    for i, speed in enumerate(np.linspace(1.2, 1.8, 30)):
        _, state = law.update(state, i * 0.02, x, np.array([0, 0, 0, 10.0]), speed)
        a, b = law.augmented(x, speed)
        p = scipy.linalg.solve_continuous_are(a, b, np.diag(control.depth.sdre_q), np.array([[control.depth.sdre_r]]))
        k = b.T @ p / control.depth.sdre_r
        np.testing.assert_allclose(law.last_gain, k[0], rtol=1e-8, atol=1e-12)
        assert np.linalg.eigvals(a - b @ k).real.max() < 0
    assert law.solver.fallback_solves == 1 and law.solver.fast_solves == 29


@pytest.mark.parametrize("name", ["hosmc", "sdre_hosmc"])
def test_integrators_do_not_wind_up_while_saturated(vehicle, control, name):
    law = make_law(name, Subsystem.HEADING, vehicle, control)
    x, xd = np.array([0.0, 0.0, 1.5]), np.zeros(3)  # a huge, persistent heading error
    state = law.initial_state()
    for i in range(3000):  # 60 s at 50 Hz, fin pinned at the limit
        out, state = law.update(state, i * 0.02, x, xd, 1.6)
    assert abs(out.fin_rad) == pytest.approx(vehicle.fin_max_rad)
    # the clamp: |nu| <= |gain| fin_max, gain = h^T b for super-twisting on the SMC surface, 1 on the SDRE one
    gain = abs(law.surface(1.6).hb) if name == "hosmc" else 1.0
    assert abs(state.e_int) < 0.2 and abs(state.nu) <= gain * vehicle.fin_max_rad + 1e-12
    # on release the command leaves the limit at once (no stored windup holding it there)
    out, _ = law.update(state, 60.0, np.zeros(3), xd, 1.6)
    assert abs(out.fin_rad) < 0.5 * vehicle.fin_max_rad


def test_reference_model_is_rate_limited_smooth_and_converges():
    s = RefState(0.0, 0.0)
    dt, omega, rate = 0.02, 0.1, 0.3
    states = []
    for _ in range(6000):  # 120 s
        s = reference_step(s, 10.0, dt, omega, rate)
        states.append(s)
    rates = np.array([r.y_dot for r in states])
    acc = np.array([0.0] + [r.y_ddot for r in states])
    assert rates.max() <= 1.05 * rate and rates.max() >= 0.99 * rate  # the limit is reached, barely exceeded
    assert s.y == pytest.approx(10.0, abs=5e-3)
    # no acceleration jump at the step (it would kick the fins through q_d = -z_ddot_d / u)
    max_acc = 4.0 * omega * rate
    assert np.abs(np.diff(acc)).max() <= dt * 8.0 * omega * max_acc * 1.0001
    assert abs(acc[1]) < 0.02 * max_acc
    s = reference_step(RefState(math.radians(179.0), 0.0), math.radians(-179.0), 0.02, 0.15, 0.05, angular=True)
    assert s.y_ddot > 0  # the short way round


def test_bad_control_file(tmp_path):
    from configs.control import DEFAULT_CONTROL
    from configs.schema import ConfigError

    bad = tmp_path / "control.toml"
    bad.write_text(DEFAULT_CONTROL.read_text().replace('law = "sdre_hosmc"', 'law = "pid"'))
    with pytest.raises(ConfigError, match="'law'.*not one of"):
        load_control(bad)
    bad.write_text(DEFAULT_CONTROL.read_text().replace("sdre_r = 20.0", "sdre_r = -1.0", 1))
    with pytest.raises(ConfigError, match=r"heading\.sdre_r.*out of range"):
        load_control(bad)
    bad.write_text(DEFAULT_CONTROL.read_text().replace("poles = [0.0, -0.35, -0.40]", "poles = [-0.1, -0.35, -0.40]"))
    with pytest.raises(ConfigError, match="exactly one pole must be 0"):
        load_control(bad)


@pytest.mark.parametrize("sub", [Subsystem.HEADING, Subsystem.DEPTH])
def test_sdc_rows_are_sdc_bit_for_bit(vehicle, sub):
    dm = DesignModel(vehicle, sub)
    rng = np.random.default_rng(2)
    for _ in range(2000):
        x = rng.normal(size=dm.n) * np.array([0.3, 0.1, 0.4, 10.0][: dm.n])
        u = float(rng.uniform(0.2, 2.5))
        a, b = dm.sdc(x, u)
        a_dyn, b_dyn = dm.sdc_rows(x.tolist(), u)
        nd = a_dyn.shape[1]
        assert np.array_equal(a_dyn, a[:2, :nd]) and np.array_equal(b_dyn, b[:2, 0])
        assert not a[:2, nd:].any() and not b[2:].any()


@pytest.mark.parametrize("sub", [Subsystem.HEADING, Subsystem.DEPTH])
def test_sdre_update_equals_the_array_form(vehicle, control, sub):
    """SdreHosmc.update on floats against the array form it replaced (np.append, model.sdc, BLAS dot products),
    run side by side with the same solver history: the same gains and CARE solutions bit for bit, the outputs
    within 1e-12 (only the summation order of the dot products differs)."""
    from autopilot.control.base import LawState, tracking_error
    from autopilot.control.hosmc import _anti_windup, super_twisting_step

    fast, ref = make_law("sdre_hosmc", sub, vehicle, control), make_law("sdre_hosmc", sub, vehicle, control)
    n = ref.model.n

    def reference(state, t_s, x, x_d, speed, x_d_dot):
        dt = 0.0 if state.t_s is None else max(0.0, t_s - state.t_s)
        e = tracking_error(sub, x, x_d)
        xa = np.append(e, state.e_int)
        a_, b_ = ref.model.sdc(x, max(speed, ref.min_speed))
        a = np.zeros((n + 1, n + 1))
        a[:n, :n], a[n, ref.model.output] = a_, 1.0
        b = np.zeros((n + 1, 1))
        b[:n] = b_
        p, k = ref.solver.solve(a, b)
        pb = p @ b[:, 0]
        u_eq = -float(k[0] @ xa)
        if x_d_dot is not None:
            bb = b[:n, 0]
            u_eq += float(bb @ (x_d_dot - a[:n, :n] @ x_d)) / float(bb @ bb)
        sigma = float(pb @ xa) / float(b[:, 0] @ pb)
        v, nu_next = super_twisting_step(sigma, state.nu, dt, ref.k1, ref.k2)
        total = u_eq + v
        fin = float(np.clip(total, -ref.fin_max, ref.fin_max))
        nu_next = _anti_windup(state.nu, nu_next, total, 1.0, ref.fin_max)
        y_err = e[ref.model.output]
        e_int = state.e_int + y_err * dt
        if abs(total) >= ref.fin_max and -k[0, -1] * y_err * total > 0.0:
            e_int = state.e_int
        return (fin, sigma, u_eq, v, nu_next, e_int), k[0]

    rng = np.random.default_rng(4)
    x = np.zeros(n)
    worst = 0.0
    for i in range(1500):
        x = x + rng.normal(size=n) * (0.01 if i % 100 else 0.3)
        x_d = x + rng.normal(size=n) * 0.2
        x_d_dot = rng.normal(size=n) * 0.05 if i % 5 else None
        speed = 0.3 + abs(math.sin(0.003 * i)) * 1.6
        state = LawState(t_s=0.02 * (i - 1) if i else None, nu=float(rng.normal() * 0.01), e_int=float(rng.normal()))
        out, st = fast.update(state, 0.02 * i, x, x_d, speed, x_d_dot)
        want, k = reference(state, 0.02 * i, x, x_d, speed, x_d_dot)
        assert np.array_equal(fast.last_gain, k) and np.array_equal(fast.solver._p, ref.solver._p)
        got = (out.fin_rad, out.sigma, out.u_eq_rad, out.u_sw_rad, st.nu, st.e_int)
        worst = max(worst, max(abs(g - w) / max(1.0, abs(w)) for g, w in zip(got, want)))
    assert worst <= 1e-12
    a, b = fast.augmented(x, 1.2)
    a_, b_ = fast.model.sdc(x, 1.2)
    assert np.array_equal(a[:n, :n], a_) and np.array_equal(b[:n], b_) and a[n, fast.model.output] == 1.0
