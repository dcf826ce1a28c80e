"""The compiled SDRE-HOSMC step (autopilot/control/_care.c SdreKernel) against the Python reference:
SdreHosmc.update (eqs. 16-19 with the super-twisting step) and Steering's reference models, bit for bit."""
from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import make_law
from autopilot.control.base import LawState
from autopilot.control.design_model import Subsystem
from autopilot.control.reference import RefState, depth_desired, heading_desired, reference_step
from autopilot.steering import Steering, SteeringOutput
from configs.control import load_control

try:
    from autopilot.control import _care
except ImportError:  # extension not built
    _care = None

SUBS = [Subsystem.HEADING, Subsystem.DEPTH]
SOLVER_FIELDS = ("fast_solves", "fallback_solves", "last_path", "last_status", "last_iterations", "last_residual")


@pytest.fixture(scope="module")
def control():
    return load_control()


def _compiled_law(sub, vehicle, control):
    law = make_law("sdre_hosmc", sub, vehicle, control)
    if not law.compiled:
        pytest.skip("compiled SDRE-HOSMC step off: kernel not built, AUV_CARE_NO_KERNEL set, or numpy rounds its "
                    "2x2 products otherwise here (sdre_hosmc.numpy_products_as_kernel)")
    return law


def _same(a: object, b: object) -> bool:
    """==, with NaN equal to NaN (last_residual before the first fast solve)."""
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def _assert_same_law(fast, ref) -> None:
    assert np.array_equal(fast.solver._p, ref.solver._p)
    assert fast.solver.has_warm_start == ref.solver.has_warm_start
    assert np.array_equal(fast.last_gain, ref.last_gain) and fast.last_gain.shape == ref.last_gain.shape
    for name in SOLVER_FIELDS:
        assert _same(getattr(fast.solver, name), getattr(ref.solver, name)), name

@pytest.mark.slow
@pytest.mark.parametrize("sub", SUBS)
def test_compiled_step_equals_update(vehicle, control, sub):
    """update_floats (the kernel) and update on the same inputs: every output, the next state, the gain, the
    solver's P and counters, ==. Inputs: random walks with jumps (saturation), large integrators (anti-windup
    clamp), speeds below min_speed, no / repeated / backwards time, with and without x_d_dot."""
    fast, ref = _compiled_law(sub, vehicle, control), make_law("sdre_hosmc", sub, vehicle, control)
    n, fm = ref.model.n, ref.fin_max
    rng = np.random.default_rng(11)
    x = np.zeros(n)
    scale = np.array([0.1, 0.05, 0.3, 5.0])[:n]
    seen = dict.fromkeys(("saturated", "unsaturated", "nu_held", "nu_clamped", "e_int_held", "slow", "no_ff",
                          "dt0"), 0)
    for i in range(3000):
        x = 0.95 * x + rng.normal(size=n) * scale * (0.05 if i % 50 else 1.0)  # with a jump now and then
        x_d = x + rng.normal(size=n) * scale * (0.02 if i % 3 else 0.5)
        x_d_dot = None if i % 9 == 0 else rng.normal(size=n) * 0.05
        speed = float(rng.uniform(0.0, 0.3)) if i % 10 == 0 else 0.3 + abs(math.sin(0.002 * i)) * 1.5
        t_s = 0.02 * i
        t_prev = None if i % 250 == 0 else (t_s if i % 31 == 0 else t_s - float(rng.choice([0.02, 0.1, -0.02])))
        nu = float(rng.normal() * (0.5 if i % 5 == 0 else 0.01))
        e_int = float(rng.normal() * (2.0 if i % 4 == 0 else 0.05))
        out, st = ref.update(LawState(t_s=t_prev, nu=nu, e_int=e_int), t_s, x, x_d, speed, x_d_dot)
        args = x.tolist() + x_d.tolist() + ([] if x_d_dot is None else x_d_dot.tolist())
        got = fast.update_floats(t_s, t_prev, nu, e_int, speed, *args)
        assert got == (out.fin_rad, out.sigma, out.u_eq_rad, out.u_sw_rad, st.nu, st.e_int), i
        assert st == LawState(t_s=t_s, nu=got[4], e_int=got[5], fin_rad=got[0])
        _assert_same_law(fast, ref)
        total = out.u_eq_rad + out.u_sw_rad
        dt = 0.0 if t_prev is None else max(0.0, t_s - t_prev)
        seen["saturated"] += abs(total) >= fm
        seen["unsaturated"] += abs(total) < fm
        seen["nu_held"] += abs(total) >= fm and st.nu == nu and dt > 0.0 and out.sigma != 0.0
        seen["nu_clamped"] += abs(st.nu) == fm
        seen["e_int_held"] += abs(total) >= fm and st.e_int == e_int and dt > 0.0
        seen["slow"] += speed < ref.min_speed
        seen["no_ff"] += x_d_dot is None
        seen["dt0"] += dt == 0.0
    assert all(v >= 20 for v in seen.values()), seen
    assert fast.solver.fast_solves > 2000 and fast.solver.fallback_solves >= 12  # mostly the kernel, some SciPy


@pytest.mark.parametrize("sub", SUBS)
def test_cold_start_and_uncertified_solves_go_through_scipy(vehicle, control, sub):
    """No warm start: the kernel declines and update() (SciPy) answers. A non-stabilising warm start: the
    kernel declines without touching anything, update() repeats the attempt (status 1) and SciPy answers.
    Either way the state is the Python path's."""
    fast, ref = _compiled_law(sub, vehicle, control), make_law("sdre_hosmc", sub, vehicle, control)
    n = ref.model.n
    x = np.array([0.05, 0.01, 0.2, 8.0][:n])
    x_d = np.array([0.0, 0.0, 0.1, 9.0][:n])
    xdd = np.array([0.0, 0.001, 0.002, 0.01][:n])
    args = x.tolist() + x_d.tolist() + xdd.tolist()
    state = LawState()
    assert fast.kernel.step(0.0, None, 0.0, 0.0, 1.5, *args) is None  # cold: nothing to warm-start from
    assert fast.solver.fast_solves == 0 and not fast.solver.has_warm_start
    for i in range(4):
        out, nxt = ref.update(state, 0.02 * i, x, x_d, 1.5, xdd)
        got = fast.update_floats(0.02 * i, state.t_s, state.nu, state.e_int, 1.5, *args)
        assert got == (out.fin_rad, out.sigma, out.u_eq_rad, out.u_sw_rad, nxt.nu, nxt.e_int)
        _assert_same_law(fast, ref)
        state = nxt
    assert fast.solver.fallback_solves == 1 and fast.solver.fast_solves == 3 and fast.solver.last_path == "fast"
    for law in (fast, ref):
        law.solver.set_warm_start(-law.solver._p)  # sign-flipped: Newton-Kleinman is not stabilising from it
    p_bad, counters = fast.solver._p.copy(), [getattr(fast.solver, f) for f in SOLVER_FIELDS]
    steps, gain = fast.kernel.steps, fast.last_gain
    assert fast.kernel.step(0.1, state.t_s, state.nu, state.e_int, 1.5, *args) is None
    assert np.array_equal(fast.solver._p, p_bad) and [getattr(fast.solver, f) for f in SOLVER_FIELDS] == counters
    assert fast.kernel.steps == steps and fast.last_gain is gain
    out, nxt = ref.update(state, 0.1, x, x_d, 1.5, xdd)
    got = fast.update_floats(0.1, state.t_s, state.nu, state.e_int, 1.5, *args)
    assert got == (out.fin_rad, out.sigma, out.u_eq_rad, out.u_sw_rad, nxt.nu, nxt.e_int)
    _assert_same_law(fast, ref)
    assert fast.solver.last_status == 1 and fast.solver.last_path == "scipy" and fast.solver.fallback_solves == 2
    # and the kernel takes over again from SciPy's answer
    got = fast.update_floats(0.12, 0.1, nxt.nu, nxt.e_int, 1.5, *args)
    out, _ = ref.update(nxt, 0.12, x, x_d, 1.5, xdd)
    assert got[:4] == (out.fin_rad, out.sigma, out.u_eq_rad, out.u_sw_rad) and fast.solver.last_path == "fast"
    _assert_same_law(fast, ref)


class _PythonSteering:
    """Steering.step as it was before the compiled path: RefState reference models, arrays, update()."""

    def __init__(self, vehicle, control, law: str = "sdre_hosmc") -> None:
        self.control = control
        self.heading = make_law(law, Subsystem.HEADING, vehicle, control)
        self.depth = make_law(law, Subsystem.DEPTH, vehicle, control)
        self.hs, self.ds = LawState(), LawState()
        self.ref_h = self.ref_d = self.t_prev = None
        self.heading_ref_omega = self.heading_ref_rate_max = None

    def step(self, t_s, psi_d, depth_d, *, psi, r, theta, q, depth, v_r, w_r, u_r) -> SteeringOutput:
        g = self.control
        if self.ref_h is None:
            self.ref_h, self.ref_d = RefState(psi, 0.0), RefState(depth, 0.0)
        dt = 0.0 if self.t_prev is None else max(0.0, t_s - self.t_prev)
        self.t_prev = t_s
        if dt > 0:
            om = g.heading.ref_omega if self.heading_ref_omega is None else self.heading_ref_omega
            rmax = g.heading.ref_rate_max if self.heading_ref_rate_max is None else self.heading_ref_rate_max
            self.ref_h = reference_step(self.ref_h, psi_d, dt, om, rmax, angular=True)
            self.ref_d = reference_step(self.ref_d, depth_d, dt, g.depth.ref_omega, g.depth.ref_rate_max)
        xd_h, xdd_h = heading_desired(self.ref_h, u_r, g.min_speed_m_s, self.heading.model.turn_sway())
        xd_d, xdd_d = depth_desired(self.ref_d, u_r, g.min_speed_m_s)
        oh, self.hs = self.heading.update(self.hs, t_s, np.array([v_r, r, psi]), xd_h, u_r, xdd_h)
        od, self.ds = self.depth.update(self.ds, t_s, np.array([w_r, q, theta, depth]), xd_d, u_r, xdd_d)
        return SteeringOutput(oh.fin_rad, od.fin_rad, oh.sigma, od.sigma)


def _run_side_by_side(fast: Steering, ref: _PythonSteering, steps: int, fin_max: float) -> int:
    """Drive both over set-point steps and turns across +-pi, repeated and backward time stamps, speeds below
    min_speed and a terminal-homing reference; outputs, law and reference states, gains and solver states ==.
    Returns the number of steps with a saturated fin."""
    rng = np.random.default_rng(5)
    psi, depth, t = 3.0, 5.0, 0.0
    psi_d, depth_d = -3.0, 5.0
    saturated = 0
    sdre = fast.law_name == "sdre_hosmc"
    for i in range(steps):
        if i % 300 == 0:
            psi_d, depth_d = float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(0.0, 30.0))
        if i % 700 == 350:
            for s in (fast, ref):
                s.heading_ref_omega, s.heading_ref_rate_max = 0.4, 0.2
        elif i % 700 == 0:
            for s in (fast, ref):
                s.heading_ref_omega = s.heading_ref_rate_max = None
        t += float(rng.choice([0.02, 0.02, 0.02, 0.0, -0.01, 0.1]))
        # a vehicle that roughly follows the reference models
        if ref.ref_h is not None:
            psi_err = (ref.ref_h.y - psi + math.pi) % (2 * math.pi) - math.pi
            psi = (psi + 0.2 * psi_err + float(rng.normal() * 0.002) + math.pi) % (2 * math.pi) - math.pi
            depth += 0.2 * (ref.ref_d.y - depth) + float(rng.normal() * 0.005)
        meas = dict(psi=psi, r=float(rng.normal() * 0.005), theta=float(rng.normal() * 0.03),
                    q=float(rng.normal() * 0.005), depth=depth, v_r=float(rng.normal() * 0.02),
                    w_r=float(rng.normal() * 0.02),
                    u_r=float(rng.uniform(0.0, 0.3)) if i % 97 == 0 else float(rng.uniform(1.2, 1.6)))
        got, want = fast.step(t, psi_d, depth_d, **meas), ref.step(t, psi_d, depth_d, **meas)
        assert got == want and fast.last is got, i
        assert fast.hs == ref.hs and fast.ds == ref.ds and fast.t_prev == ref.t_prev
        assert fast.ref_h == ref.ref_h and fast.ref_d == ref.ref_d
        for a, b in ((fast.heading, ref.heading), (fast.depth, ref.depth)):
            if sdre:
                _assert_same_law(a, b)
        saturated += abs(got.rudder_rad) == fin_max or abs(got.stern_rad) == fin_max
    return saturated

@pytest.mark.slow
def test_compiled_steering_equals_the_python_steering(vehicle, control):
    """Steering.step with the kernels' steer() (reference models in C too) against the Python algorithm."""
    fast = Steering(vehicle, control, "sdre_hosmc")
    if not fast._compiled:
        pytest.skip("compiled SDRE-HOSMC step off: kernel not built, AUV_CARE_NO_KERNEL set, or numpy rounds its "
                    "2x2 products otherwise here (sdre_hosmc.numpy_products_as_kernel)")
    saturated = _run_side_by_side(fast, _PythonSteering(vehicle, control), 2500, vehicle.fin_max_rad)
    assert fast.heading.solver.fast_solves > 2000 and fast.depth.solver.fast_solves > 2000
    assert fast.heading.solver.fallback_solves > 10 and fast.depth.solver.fallback_solves > 10  # via Python
    assert 50 < saturated < 2450


@pytest.mark.parametrize("law", ["sdre_hosmc", "hosmc", "smc_tanh"])
def test_python_steering_path_is_unchanged(vehicle, control, law):
    """The Python path of Steering.step (other laws, no kernel) against the algorithm as it was."""
    fast = Steering(vehicle, control, law)
    fast._compiled = False
    assert _run_side_by_side(fast, _PythonSteering(vehicle, control, law), 400, vehicle.fin_max_rad) > 0


def test_steering_state_views_round_trip(vehicle, control):
    """hs, ds, ref_h and ref_d read and assign as LawState / RefState (Autopilot.reconfigure_control copies them)."""
    a = Steering(vehicle, control)
    assert a.hs == LawState() and a.ds == LawState() and a.ref_h is None and a.ref_d is None
    for i in range(5):
        a.step(0.02 * i, 0.3, 4.0, psi=0.1, r=0.0, theta=0.0, q=0.0, depth=3.0, v_r=0.0, w_r=0.0, u_r=1.5)
    b = Steering(vehicle, control)
    b.ref_h, b.ref_d, b.t_prev, b.hs, b.ds = a.ref_h, a.ref_d, a.t_prev, a.hs, a.ds
    assert isinstance(b.ref_h, RefState) and isinstance(b.hs, LawState)
    assert (b.ref_h, b.ref_d, b.hs, b.ds) == (a.ref_h, a.ref_d, a.hs, a.ds)
    assert a.hs.t_s == 0.08 and a.ref_h.y_dot != 0.0


def test_no_kernel_environment_switches_the_compiled_step_off(vehicle, control, monkeypatch):
    monkeypatch.setenv("AUV_CARE_NO_KERNEL", "1")
    law = make_law("sdre_hosmc", Subsystem.DEPTH, vehicle, control)
    assert law.solver.kernel == "numpy" and not law.compiled and law.kernel is None
    s = Steering(vehicle, control, "sdre_hosmc")
    assert not s._compiled
    out = s.step(0.0, 0.2, 4.0, psi=0.0, r=0.0, theta=0.0, q=0.0, depth=3.0, v_r=0.0, w_r=0.0, u_r=1.5)
    assert math.isfinite(out.rudder_rad) and math.isfinite(out.stern_rad)
    assert not Steering(vehicle, control, "hosmc")._compiled


@pytest.mark.skipif(_care is None or not hasattr(_care, "SdreKernel"), reason="C kernel not built")
def test_kernel_rejects_bad_arguments(vehicle, control):
    law = _compiled_law(Subsystem.HEADING, vehicle, control)
    with pytest.raises(TypeError, match="takes 11 or 14 arguments"):
        law.kernel.step(0.0, None, 0.0, 0.0, 1.5, 0.0)
    with pytest.raises(TypeError, match="takes 16 arguments"):
        law.kernel.steer(0.0, None, 0.0, 0.0, 1.5)
    with pytest.raises(TypeError):
        law.kernel.step(0.0, None, "nu", 0.0, 1.5, *([0.0] * 6))
    assert len(law.kernel.gain) == 4 and law.kernel.steps == 0


def test_the_kernel_is_used_only_where_numpy_rounds_as_it_does(vehicle, control, monkeypatch):
    """The compiled step is bit for bit update() only where numpy's 2x2 products are the fused multiply-adds the
    kernel uses: the probe decides, and with a numpy that sums otherwise the Python path runs (same outputs)."""
    from autopilot.control import sdre_hosmc

    if _care is None or not hasattr(_care, "SdreKernel"):
        pytest.skip("compiled kernel not built")
    probe = sdre_hosmc.numpy_products_as_kernel()
    assert make_law("sdre_hosmc", Subsystem.HEADING, vehicle, control).compiled == probe
    ref = Steering(vehicle, control, "sdre_hosmc")  # compiled where the probe says so
    monkeypatch.setattr(sdre_hosmc, "numpy_products_as_kernel", lambda: False)
    assert not make_law("sdre_hosmc", Subsystem.DEPTH, vehicle, control).compiled
    off = Steering(vehicle, control, "sdre_hosmc")
    assert not off._compiled and ref._compiled == probe
    for k in range(50):
        kw = dict(psi=0.01 * k, r=0.001, theta=0.0, q=0.0, depth=8.0 + 0.01 * k, v_r=0.0, w_r=0.0, u_r=1.5)
        assert off.step(0.02 * k, 0.3, 10.0, **kw) == ref.step(0.02 * k, 0.3, 10.0, **kw)


def test_a_step_without_a_certified_care_solution_holds_the_last_one(vehicle, control, monkeypatch):
    """Surfacing from rest (the depth model at 0.4 m/s, B ~ u^2 tiny, 7 m of depth error) SciPy's CARE solution
    can fail the eigenvalue check: the law then holds the last certified solution (or, before any, the linear
    design at min speed) instead of raising in the tick, and counts it."""
    law = make_law("sdre_hosmc", Subsystem.DEPTH, vehicle, control)
    ref = make_law("sdre_hosmc", Subsystem.DEPTH, vehicle, control)
    x, xd = np.array([-0.03, -0.001, -0.045, 7.09]), np.array([0.0, 0.0, 0.0003, 0.0008])
    s = r = LawState()
    for k in range(5):
        _, s = law.update(s, 0.02 * k, x, xd, 0.4)
        _, r = ref.update(r, 0.02 * k, x, xd, 0.4)
    gain = law.last_gain.copy()

    def no_solution(a, b):
        raise RuntimeError("CARE fallback: SciPy's solution does not stabilise A - B K")

    monkeypatch.setattr(law.solver, "solve", no_solution)
    out, s2 = law.update(s, 0.1, x, xd, 0.4)
    assert law.held_solves == 1 and np.array_equal(law.last_gain, gain)
    # the same step as the law that solved, with the last certified P and K (the state did not move)
    want, r2 = ref.update(r, 0.1, x, xd, 0.4)
    assert out.fin_rad == pytest.approx(want.fin_rad, rel=1e-9, abs=1e-12) and s2.e_int == r2.e_int
    # no solution ever: the min-speed linear design, a finite command
    fresh = make_law("sdre_hosmc", Subsystem.DEPTH, vehicle, control)
    monkeypatch.setattr(fresh.solver, "solve", no_solution)
    out, _ = fresh.update(LawState(), 0.0, x, xd, 0.4)
    assert fresh.held_solves == 1 and math.isfinite(out.fin_rad) and abs(out.fin_rad) <= fresh.fin_max
    assert np.all(np.isfinite(fresh.last_gain)) and np.any(fresh.last_gain != 0.0)
