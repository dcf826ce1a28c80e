"""6-DOF nonlinear NPS AUV model, eq. (2) in Fossen's form:

    M nu_dot + C_RB(nu) nu + [C_A(nu_r) nu_r + D(nu_r) nu_r] + g(eta) = tau_fins + tau_prop + tau_ext

with nu_r = nu - nu_c the velocity relative to an irrotational ocean current that is constant in NED.

- M = M_RB + M_A from the vehicle file (added mass from the acceleration derivatives).
- C_RB(nu) is derived from M_RB by Fossen's skew-symmetric construction (Fossen 2011, eq. 3.56), which
  fixes both the heave sign (m (w_dot - u q) = Z, i.e. (Z_q + m u0) q in the linear model) and the
  (I_z - I_x) p r pitch term that the 2024 MSS rewrite got wrong.
- The Healey & Lienard velocity derivatives are captive-model (PMM) totals: they already contain the
  ideal-fluid part C_A(nu_r) nu_r (the Munk moment among it). Adding C_A built from M_A on top would count
  it twice (the linear yaw coefficient of v would move from -0.050 to -0.333 1/s at 1.63 m/s, see
  tests/test_physics.py), so the bracket is evaluated as the measured derivative terms
  sum value * r_k * product(terms) plus strip-theory cross-flow drag.
- Restoring g(eta) from W, B, r_G, r_B; fins and propeller after Healey & Lienard (MSS form).
- The sea surface: the hull's section is the cross-flow block (height h), so when the depth z of the
  origin (on the centreline) is less than h/2 only the share clip((z + h/2) / h, 0, 1) of the hull is wet
  and the buoyancy is that share of B, still acting at r_B (the shift of the centre of buoyancy as the
  hull breaches, and wave making, are left out). A breaching hull therefore sinks back: the vehicle floats
  with its deck at the waterline (z = h/2 when neutrally buoyant) and z never goes negative. While it
  breaches, wave radiation damps the heave: Z = -c w with c = 2 zeta sqrt(m33 B / h) (zeta from the
  vehicle file's [surface]).

`SixDofModel.step` runs the RK4 step in the optional C kernel `sitl.vehicle._sixdof` (built by setup.py;
the same formulas term by term, from the arrays precomputed here, agreeing with the Python RK4 to ~1e-15
relative, see tests/test_sixdof_kernel.py) when it is built; otherwise, or with the environment variable
`AUV_SIXDOF_NO_KERNEL=1` (any value other than empty/"0") at construction, the Python RK4 of
`step_python`. `derivative`, `generalized_force` and the force terms are always the Python reference.
"""
from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from configs.kernels import load_kernel
from configs.vehicle import VehicleConfig
from sitl.vehicle.actuators import ActuatorModel
from sitl.vehicle.integrator import rk4_step
from sitl.vehicle.kinematics import euler_rate_matrix, rotation_body_to_ned

# optional compiled kernel, built by setup.py (python setup.py build_ext --inplace); a build of another version
# of the C file is refused (configs.kernels)
_ckernel: Any = load_kernel("sitl.vehicle._sixdof", "sitl/vehicle/_sixdof.c", "AUV_SIXDOF_NO_KERNEL")

# State vector layout: nu (6), eta (6), actuators (5).
NU = slice(0, 6)
ETA = slice(6, 12)
ACT = slice(12, 17)
N_STATE = 17

# Variables a derivative's monomial may contain, indices into the per-call vector z (0 is the constant 1).
_Z_INDEX = {"u": 1, "v": 2, "w": 3, "p": 4, "q": 5, "r": 6, "dr": 7, "ds": 8, "db2": 9, "eps": 10}
_MAX_FACTORS = 5


@dataclass
class Environment:
    """Inputs held constant over one integration step."""

    current_ned_m_s: np.ndarray  # (3,) water velocity in NED
    tau_ext: np.ndarray  # (6,) extra body force/moment (disturbance), N and N m


def still_water() -> Environment:
    return Environment(np.zeros(3), np.zeros(6))


def kernel_available() -> bool:
    """True if the compiled kernel ``sitl.vehicle._sixdof`` could be imported."""
    return _ckernel is not None


def _kernel_disabled() -> bool:
    return os.environ.get("AUV_SIXDOF_NO_KERNEL", "").strip() not in ("", "0")


class SixDofModel:
    """The NPS AUV as a pure function x_dot = f(x, command, environment), plus a fixed-step RK4."""

    def __init__(self, cfg: VehicleConfig) -> None:
        self.cfg = cfg
        self.m_rb = cfg.rigid_body_mass_matrix()
        self.m_a = cfg.added_mass_matrix()
        self.m_inv = np.linalg.inv(self.m_rb + self.m_a)
        self.actuators = ActuatorModel(cfg)
        derivs = list(cfg.hydro.values())
        self._coeff = np.array([d.value * cfg.r(d.scale_k) for d in derivs])
        self._dof = np.array([d.dof for d in derivs])
        idx = np.zeros((len(derivs), _MAX_FACTORS), dtype=int)
        for i, d in enumerate(derivs):
            idx[i, : len(d.terms)] = [_Z_INDEX[t] for t in d.terms]
        self._idx = idx
        L = cfg.length_m
        dx = L / cfg.cf_strips
        self._cf_x = -L / 2 + dx * (np.arange(cfg.cf_strips) + 0.5)
        self._cf_k = 0.5 * cfg.rho_kg_m3 * dx
        self._r2 = cfg.r(2)
        self._ct = cfg.prop_ct_coeff * L**2 / 2.0
        self._sqrt_ct1 = math.sqrt(self._ct + 1.0) - 1.0
        self._w = cfg.weight_n
        self._b = cfg.buoyancy_n
        self._rg = np.array(cfg.r_g_m)
        self._rb = np.array(cfg.r_b_m)
        self._half_h = 0.5 * cfg.cf_height_m
        m33 = float((self.m_rb + self.m_a)[2, 2])
        self._surf_c = 2.0 * cfg.surface_heave_damping_ratio * math.sqrt(m33 * cfg.buoyancy_n / cfg.cf_height_m)
        self._ck = None if _ckernel is None or _kernel_disabled() else self._build_kernel()

    def kernel_params(self) -> dict:
        """Keyword arguments of `sitl.vehicle._sixdof.Model`: the precomputed arrays and constants above."""
        cfg = self.cfg
        f64 = np.ascontiguousarray
        return dict(
            m_inv=f64(self.m_inv, dtype=np.float64),
            m_rb=f64(self.m_rb, dtype=np.float64),
            m_a3=f64(self.m_a[:, :3], dtype=np.float64),
            coeff=f64(self._coeff, dtype=np.float64),
            dof=f64(self._dof, dtype=np.int64),
            idx=f64(self._idx, dtype=np.int64),
            cf_x=f64(self._cf_x, dtype=np.float64),
            cf_k=float(self._cf_k),
            cf_cdy_h=cfg.cf_cdy * cfg.cf_height_m,
            cf_cdz_w=cfg.cf_cdz * cfg.cf_width_m,
            prop_k=float(cfg.prop_advance_k_m),
            prop_r2_cd0=self._r2 * cfg.prop_cd0,
            prop_drag_scale=float(cfg.surge_drag_scale),
            prop_ct=float(self._ct),
            prop_sqrt_ct1=float(self._sqrt_ct1),
            weight=float(self._w),
            buoyancy=float(self._b),
            r_g=f64(self._rg, dtype=np.float64),
            r_b=f64(self._rb, dtype=np.float64),
            limit=f64(self.actuators.limit, dtype=np.float64),
            inv_lag=f64(self.actuators.inv_lag, dtype=np.float64),
            rate=f64(self.actuators.rate, dtype=np.float64),
            prop_u_min=float(cfg.prop_min_advance_speed_m_s),
            half_height=float(self._half_h),
            surface_damping=float(self._surf_c),
        )

    def _build_kernel(self):
        """The C model, parsed once from `kernel_params`; None, with a warning, if it rejects them."""
        try:
            return _ckernel.Model(**self.kernel_params())
        except (TypeError, ValueError) as exc:
            warnings.warn(f"sitl.vehicle._sixdof rejected the model ({exc}); using the Python RK4", RuntimeWarning,
                          stacklevel=2)
            return None

    @property
    def kernel(self) -> str:
        """"c" if `step` runs in the compiled kernel, else "python"."""
        return "c" if self._ck is not None else "python"

    # -- force terms ---------------------------------------------------------------------------------
    def propeller_factor(self, u_r: float, n_rpm: float) -> tuple[float, float]:
        """Thrust-deduction surge force X_prop and the propeller factor eps (0 at the equilibrium speed)."""
        cfg = self.cfg
        kn = cfg.prop_advance_k_m * n_rpm * 2.0 * math.pi / 60.0
        x_prop = self._r2 * cfg.prop_cd0 * (abs(kn) * kn - cfg.surge_drag_scale * abs(u_r) * u_r)
        if n_rpm == 0.0:
            return x_prop, -1.0
        u_eff = math.copysign(max(abs(u_r), cfg.prop_min_advance_speed_m_s), u_r if u_r != 0.0 else 1.0)
        eta = kn / u_eff
        ct = self._ct * eta * abs(eta)
        sign = math.copysign(1.0, n_rpm) * math.copysign(1.0, u_eff)
        eps = -1.0 + sign * (math.sqrt(abs(ct) + 1.0) - 1.0) / self._sqrt_ct1
        return x_prop, eps

    def hydrodynamic(self, nu_r: np.ndarray, act: np.ndarray, eps: float) -> np.ndarray:
        """Measured derivative terms (velocity, fin and propeller-coupling), N and N m."""
        z = np.array(
            [1.0, nu_r[0], nu_r[1], nu_r[2], nu_r[3], nu_r[4], nu_r[5], act[0], act[1], act[2] + act[3], eps]
        )
        return np.bincount(self._dof, self._coeff * z[self._idx].prod(axis=1), minlength=6)

    def crossflow(self, nu_r: np.ndarray) -> np.ndarray:
        """Strip-theory cross-flow drag of a block-shaped hull (MSS form), integrated over the length."""
        cfg = self.cfg
        x = self._cf_x
        vs = nu_r[1] + x * nu_r[5]
        ws = nu_r[2] - x * nu_r[4]
        ucf = np.sqrt(vs * vs + ws * ws) + 1e-9
        drag = (cfg.cf_cdy * cfg.cf_height_m * vs * vs + cfg.cf_cdz * cfg.cf_width_m * ws * ws) / ucf
        fy = -self._cf_k * drag * vs
        fz = -self._cf_k * drag * ws
        # moments about the origin of forces acting at (x, 0, 0): M = -x Z, N = x Y
        return np.array([0.0, fy.sum(), fz.sum(), 0.0, -(x * fz).sum(), (x * fy).sum()])

    def coriolis_rigid_body(self, nu: np.ndarray) -> np.ndarray:
        """C_RB(nu) nu from M_RB: [nu2 x a1; nu1 x a1 + nu2 x a2], a = M_RB nu (Fossen 2011, eq. 3.56)."""
        a = self.m_rb @ nu
        n1, n2 = nu[:3], nu[3:]
        return np.concatenate([_cross(n2, a[:3]), _cross(n1, a[:3]) + _cross(n2, a[3:])])

    def wet_share(self, depth_m: float) -> float:
        """The share of the hull below the sea surface at origin depth z: 1 below h/2, 0 above -h/2."""
        h2 = self._half_h
        if depth_m >= h2:
            return 1.0
        return min(max((depth_m + h2) / (2.0 * h2), 0.0), 1.0)

    def restoring(self, phi: float, theta: float, depth_m: float = math.inf) -> np.ndarray:
        """g(eta): gravity and buoyancy (Fossen 2011, eq. 4.6), the buoyancy scaled by `wet_share`."""
        W, B, rg, rb = self._w, self._b, self._rg, self._rb
        if depth_m < self._half_h:
            B = B * self.wet_share(depth_m)
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        return np.array(
            [
                (W - B) * st,
                -(W - B) * ct * sf,
                -(W - B) * ct * cf,
                -(rg[1] * W - rb[1] * B) * ct * cf + (rg[2] * W - rb[2] * B) * ct * sf,
                (rg[2] * W - rb[2] * B) * st + (rg[0] * W - rb[0] * B) * ct * cf,
                -(rg[0] * W - rb[0] * B) * ct * sf - (rg[1] * W - rb[1] * B) * st,
            ]
        )

    def generalized_force(self, x: np.ndarray, env: Environment) -> np.ndarray:
        """Everything on the right of M nu_dot = ... at state x (actuators at their actual positions)."""
        nu, act = x[NU], x[ACT]
        phi, theta, psi = x[9], x[10], x[11]
        rot = rotation_body_to_ned(phi, theta, psi)
        vc = rot.T @ env.current_ned_m_s
        nu_r = nu.copy()
        nu_r[:3] -= vc
        x_prop, eps = self.propeller_factor(nu_r[0], act[4])
        tau = self.hydrodynamic(nu_r, act, eps) + self.crossflow(nu_r)
        tau[0] += x_prop
        tau += env.tau_ext - self.coriolis_rigid_body(nu) - self.restoring(phi, theta, x[8])
        # M_A acts on the relative acceleration; for a current constant in NED, d/dt(nu_c) = nu_c x omega.
        tau += self.m_a[:, :3] @ _cross(vc, nu[3:])
        if -self._half_h < x[8] < self._half_h:  # breaching: wave radiation damps the heave
            tau[2] -= self._surf_c * nu[2]
        return tau

    def derivative(self, x: np.ndarray, command_sat: np.ndarray, env: Environment) -> np.ndarray:
        """x_dot = f(x, u): eq. (2) for nu, eq. (1) for eta, actuator dynamics for the fins and propeller."""
        nu = x[NU]
        phi, theta, psi = x[9], x[10], x[11]
        xdot = np.empty(N_STATE)
        xdot[NU] = self.m_inv @ self.generalized_force(x, env)
        xdot[6:9] = rotation_body_to_ned(phi, theta, psi) @ nu[:3]
        xdot[9:12] = euler_rate_matrix(phi, theta) @ nu[3:]
        xdot[ACT] = self.actuators.derivative(x[ACT], command_sat)
        return xdot

    def step(self, x: np.ndarray, command: np.ndarray, env: Environment, dt: float) -> np.ndarray:
        """Advance the state by dt (finite, > 0) with RK4; the command is saturated and held over the step.

        Runs in the C kernel when it is available (see `kernel`), else `step_python`; returns a new array."""
        ck = self._ck
        if ck is None:
            return self.step_python(x, command, env, dt)
        out = np.empty(N_STATE)
        try:  # fast path: float64 C-contiguous arrays of the right shapes go straight in
            return ck.step(x, command, env.current_ned_m_s, env.tau_ext, dt, out)
        except (TypeError, ValueError):
            pass
        # anything else (lists, other dtypes, strided views) is converted; a real error is raised from here
        f64 = np.ascontiguousarray
        return ck.step(
            f64(x, dtype=np.float64),
            f64(command, dtype=np.float64),
            f64(env.current_ned_m_s, dtype=np.float64),
            f64(env.tau_ext, dtype=np.float64),
            _check_dt(dt),
            out,
        )

    def step_python(self, x: np.ndarray, command: np.ndarray, env: Environment, dt: float) -> np.ndarray:
        """The reference RK4 step in Python/numpy (what the C kernel reproduces)."""
        dt = _check_dt(dt)
        u = self.actuators.saturate(np.asarray(command, dtype=float))
        return rk4_step(lambda s: self.derivative(s, u, env), x, dt)

    def trim_state(self, u_m_s: float, depth_m: float = 10.0, psi_rad: float = 0.0) -> np.ndarray:
        """Straight, level run at speed u with neutral fins and the equilibrium propeller speed (submerged:
        at the surface, `restoring` takes buoyancy away)."""
        x = np.zeros(N_STATE)
        x[0] = u_m_s
        x[8] = depth_m
        x[11] = psi_rad
        x[16] = self.cfg.propeller_rpm_for_speed(u_m_s)
        return x


def _check_dt(dt: float) -> float:
    if isinstance(dt, (str, bytes)):
        raise TypeError("step: dt must be a real number")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError("step: dt must be finite and > 0")
    return dt


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
