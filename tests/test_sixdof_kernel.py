"""The optional C kernel sitl.vehicle._sixdof against the Python reference RK4 of SixDofModel.

Skipped when the extension is not built (python setup.py build_ext --inplace). The models here are built
with AUV_SIXDOF_NO_KERNEL cleared, so the comparisons also run when the suite is run with it set."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.vehicle.dynamics import N_STATE, Environment, SixDofModel, still_water

_sixdof = pytest.importorskip("sitl.vehicle._sixdof", reason="C kernel sitl.vehicle._sixdof not built")

STEP_RTOL = 1e-12
TRAJ_TOL = 1e-9


def _model(cfg, monkeypatch: pytest.MonkeyPatch) -> SixDofModel:
    monkeypatch.delenv("AUV_SIXDOF_NO_KERNEL", raising=False)
    model = SixDofModel(cfg)
    assert model.kernel == "c"
    return model


@pytest.fixture()
def model(vehicle, monkeypatch) -> SixDofModel:
    return _model(vehicle, monkeypatch)


def rel_err(a: np.ndarray, ref: np.ndarray) -> float:
    """Largest per-component difference scaled by max(1, |ref|)."""
    return float(np.max(np.abs(a - ref) / np.maximum(1.0, np.abs(ref))))


def random_cases(model: SixDofModel, n: int, seed: int):
    """(x, command, env, dt) over the awkward corners of the model."""
    rng = np.random.default_rng(seed)
    lim = model.actuators.limit
    for i in range(n):
        x = np.empty(N_STATE)
        x[0] = rng.uniform(-1.0, 2.5)
        x[1:3] = rng.normal(0.0, 0.4, 2)
        x[3:6] = rng.normal(0.0, 0.3, 3)
        x[6:9] = rng.normal(0.0, 200.0, 3)
        x[9] = rng.uniform(-math.pi, math.pi)  # large roll
        x[10] = rng.uniform(-1.45, 1.45)  # large pitch, up to 83 deg
        x[11] = rng.uniform(-12.0, 12.0)  # unwrapped heading
        x[12:16] = rng.uniform(-1.0, 1.0, 4) * lim[:4]
        x[16] = rng.uniform(-1.0, 1.0) * lim[4]  # reverse propeller too
        kind = i % 8
        if kind == 0:
            x[16] = 0.0  # the n == 0 branch of the propeller factor
        elif kind == 1:
            x[0] = rng.choice([0.0, -0.0, 1e-4, -1e-3, 0.05, -0.099, 0.1])  # u near 0, the 0.1 m/s floor
        elif kind == 2:
            x[16] = -abs(x[16])
            x[0] = abs(x[0])  # reversing while moving ahead
        elif kind == 3:
            x[:6] = 0.0  # at rest
        elif kind == 4:
            x[8] = rng.uniform(-0.4, 0.4)  # breaching the sea surface (half height 0.265 m)
        cmd = rng.uniform(-1.0, 1.0, 5) * lim
        if i % 3 == 0:
            cmd *= rng.uniform(1.0, 4.0, 5)  # saturating commands
        if i % 11 == 0:
            cmd[4] = 0.0
        cur = rng.normal(0.0, 0.5, 3) if i % 2 else np.zeros(3)
        tau = rng.normal(0.0, 1.0, 6) * [200.0, 200.0, 200.0, 50.0, 300.0, 300.0] if i % 4 >= 2 else np.zeros(6)
        dt = float(rng.choice([0.001, 0.01, 0.02, 0.05, 0.1]))
        yield x, cmd, Environment(cur, tau), dt


def test_kernel_selection(vehicle, monkeypatch):
    monkeypatch.delenv("AUV_SIXDOF_NO_KERNEL", raising=False)
    assert SixDofModel(vehicle).kernel == "c"
    monkeypatch.setenv("AUV_SIXDOF_NO_KERNEL", "0")
    assert SixDofModel(vehicle).kernel == "c"
    monkeypatch.setenv("AUV_SIXDOF_NO_KERNEL", "1")
    py = SixDofModel(vehicle)
    assert py.kernel == "python"
    x = py.trim_state(1.5, depth_m=5.0)
    cmd = np.array([0.1, -0.05, 0.0, 0.0, 1200.0])
    np.testing.assert_array_equal(py.step(x, cmd, still_water(), 0.02), py.step_python(x, cmd, still_water(), 0.02))


def test_random_states_match_python_rk4(model):
    n = 0
    for x, cmd, env, dt in random_cases(model, 400, seed=20240611):
        x0 = x.copy()
        c = model.step(x, cmd, env, dt)
        p = model.step_python(x, cmd, env, dt)
        assert np.all(np.isfinite(p))
        assert rel_err(c, p) <= STEP_RTOL, (x, cmd, env, dt, c - p)
        np.testing.assert_array_equal(x, x0)  # inputs untouched
        n += 1
    assert n >= 200


def test_derivative_matches_python(model):
    """The kernel's x_dot for an already saturated command against SixDofModel.derivative."""
    ck = model._ck
    for x, cmd, env, _ in random_cases(model, 200, seed=7):
        u = model.actuators.saturate(cmd)
        ref = model.derivative(x, u, env)
        got = ck.derivative(x, u, env.current_ned_m_s, env.tau_ext, np.empty(N_STATE))
        assert rel_err(got, ref) <= STEP_RTOL, (x, cmd, got - ref)


def test_perturbed_vehicle_matches(vehicle, monkeypatch):
    """The term table is data, not code: a vehicle with scaled derivatives agrees as well."""
    rng = np.random.default_rng(3)
    names = list(vehicle.hydro) + list(vehicle.added_mass)
    scaled = vehicle.with_scaled_derivatives({n: float(rng.uniform(0.5, 1.5)) for n in names})
    model = _model(scaled, monkeypatch)
    for x, cmd, env, dt in random_cases(model, 50, seed=11):
        assert rel_err(model.step(x, cmd, env, dt), model.step_python(x, cmd, env, dt)) <= STEP_RTOL


def autopilot(x: np.ndarray, t: float) -> np.ndarray:
    """A crude heading/depth hold with gains that saturate the fins, a propeller stop and reversal."""
    e_psi = math.remainder(0.8 * math.sin(0.05 * t) - x[11], 2 * math.pi)
    e_z = 20.0 + 5.0 * math.sin(0.03 * t) - x[8]
    rpm = 1300.0 if t < 25.0 else (0.0 if t < 32.0 else (-600.0 if t < 40.0 else 1800.0))
    return np.array([-1.5 * e_psi + 0.5 * x[5], -0.2 * e_z + 1.0 * x[10], 0.1 * math.sin(0.7 * t),
                     -0.1 * math.sin(0.7 * t), rpm])
@pytest.mark.slow
def test_closed_trajectory_60s(model):
    """3000 steps of 0.02 s, each loop closed on its own state, with a current and a disturbance: the C and
    Python trajectories stay within 1e-9 (per component, scaled by max(1, |x|))."""
    dt = 0.02
    env = Environment(np.array([0.15, -0.25, 0.02]), np.array([30.0, -40.0, 25.0, 5.0, -60.0, 80.0]))
    xc = model.trim_state(1.5, depth_m=20.0, psi_rad=0.3)
    xp = xc.copy()
    worst = 0.0
    traj = []
    for k in range(3000):
        t = k * dt
        xc = model.step(xc, autopilot(xc, t), env, dt)
        xp = model.step_python(xp, autopilot(xp, t), env, dt)
        worst = max(worst, rel_err(xc, xp))
        traj.append(xp)
    assert worst <= TRAJ_TOL, worst
    traj = np.array(traj)
    assert np.all(np.isfinite(traj))
    # the run exercised the model: it turned, changed depth, saturated the rudder, reversed the propeller
    assert np.ptp(traj[:, 11]) > 0.3 and np.ptp(traj[:, 8]) > 1.0
    assert np.abs(traj[:, 12]).max() > 0.99 * model.actuators.limit[0]
    assert traj[:, 16].min() < -100.0 and traj[:, 0].min() < 1.0


def test_conversions_and_aliasing(model):
    env = Environment([0.1, 0.0, 0.0], [0, 0, 0, 0, 0, 0])  # lists: converted on the slow path
    x = model.trim_state(1.2, depth_m=3.0)
    cmd = [0.1, 0.0, 0.0, 0.0, 1000]
    ref = model.step_python(x, cmd, env, 0.02)
    np.testing.assert_allclose(model.step(x, cmd, env, 0.02), ref, rtol=STEP_RTOL, atol=STEP_RTOL)
    strided = np.zeros((N_STATE, 2))
    strided[:, 0] = x
    np.testing.assert_allclose(model.step(strided[:, 0], cmd, env, 0.02), ref, rtol=STEP_RTOL, atol=STEP_RTOL)
    np.testing.assert_allclose(model.step(x.astype(np.float32).astype(np.float64), cmd, env, np.float64(0.02)),
                               model.step_python(x.astype(np.float32).astype(np.float64), cmd, env, 0.02),
                               rtol=STEP_RTOL, atol=STEP_RTOL)
    # out may be x itself (in-place step)
    ck = model._ck
    y = x.copy()
    res = ck.step(y, np.asarray(cmd, float), np.array([0.1, 0.0, 0.0]), np.zeros(6), 0.02, y)
    assert res is y
    np.testing.assert_allclose(y, ref, rtol=STEP_RTOL, atol=STEP_RTOL)


def test_bad_step_inputs_raise(model):
    ck = model._ck
    x = model.trim_state(1.0)
    u, c, t, out = np.zeros(5), np.zeros(3), np.zeros(6), np.empty(N_STATE)
    ro = np.empty(N_STATE)
    ro.flags.writeable = False
    bad_value = [
        (np.zeros(16), u, c, t, 0.02, out),
        (np.zeros((17, 1)), u, c, t, 0.02, out),
        (x, np.zeros(4), c, t, 0.02, out),
        (x, u, np.zeros(6), t, 0.02, out),
        (x, u, c, np.zeros(3), 0.02, out),
        (x, u, c, t, 0.02, np.empty(18)),
        (x, u, c, t, 0.02, ro),
        (np.zeros((17, 2))[:, 0], u, c, t, 0.02, out),
        (x, u, c, t, 0.0, out),
        (x, u, c, t, -0.02, out),
        (x, u, c, t, float("nan"), out),
        (x, u, c, t, float("inf"), out),
    ]
    for args in bad_value:
        with pytest.raises(ValueError):
            ck.step(*args)
    bad_type = [
        (list(x), u, c, t, 0.02, out),
        (x.astype(np.float32), u, c, t, 0.02, out),
        (x, u.astype(np.int64), c, t, 0.02, out),
        (x, u, c, t, "0.02", out),
        (x, u, c, t, None, out),
        (x, u, c, t, 0.02, None),
        (x, u, c, t, 0.02),
        (x, u, c, t, 0.02, out, out),
    ]
    for args in bad_type:
        with pytest.raises(TypeError):
            ck.step(*args)
    with pytest.raises(ValueError):
        ck.derivative(x, u, c, t, np.empty(3))
    # through the public API, both paths
    for step in (model.step, model.step_python):
        for dt in (0.0, -1.0, float("nan"), float("inf")):
            with pytest.raises(ValueError):
                step(x, u, still_water(), dt)
    with pytest.raises(ValueError):
        model.step(np.zeros(16), u, still_water(), 0.02)
    with pytest.raises(ValueError):
        model.step(x, np.zeros(6), still_water(), 0.02)


def test_bad_model_parameters_raise(model):
    good = model.kernel_params()
    _sixdof.Model(**good)  # sanity
    cases_value = {
        "m_inv": np.eye(5),
        "m_a3": np.zeros((6, 6)),
        "dof": good["dof"][:-1],
        "idx": good["idx"][:, :4].copy(),
        "cf_x": np.zeros(0),
        "limit": np.zeros(4),
        "r_g": np.zeros(2),
        "cf_k": float("nan"),
        "weight": float("inf"),
        "half_height": 0.0,
    }
    for key, val in cases_value.items():
        with pytest.raises(ValueError):
            _sixdof.Model(**{**good, key: val})
    nan_minv = good["m_inv"].copy()
    nan_minv[2, 3] = np.nan
    bad_dof = good["dof"].copy()
    bad_dof[0] = 6
    bad_idx = good["idx"].copy()
    bad_idx[1, 2] = 11
    neg_idx = good["idx"].copy()
    neg_idx[0, 0] = -1
    for key, val in {"m_inv": nan_minv, "dof": bad_dof, "idx": bad_idx, "idx ": neg_idx}.items():
        with pytest.raises(ValueError):
            _sixdof.Model(**{**good, key.strip(): val})
    for key, val in {"m_rb": good["m_rb"].tolist(), "coeff": good["coeff"].astype(np.float32),
                     "dof": good["dof"].astype(np.float64), "cf_k": "x"}.items():
        with pytest.raises(TypeError):
            _sixdof.Model(**{**good, key: val})
    with pytest.raises(TypeError):
        _sixdof.Model()
