"""Decoupled heading and depth design models (eqs. 11 and 12), built from the vehicle file at a given speed,
and their state-dependent coefficient (SDC) form A(x), B(x) for the SDRE of eqs. (16)-(19).

Heading, x = [v, r, psi], input rudder:   M_h [v r]_dot = F_h(u) [v r] + b_h(u) delta_r,  psi_dot = r.
Depth,   x = [w, q, theta, z], stern plane: M_d [w q]_dot = F_d(u) [w q theta] + b_d(u) delta_s,
         theta_dot = q, z_dot = w cos(theta) - u sin(theta).

Two typos of the paper are corrected here (the physics decides; tests/test_control.py checks both
against the 6-DOF model's Jacobian): in (11) the (2, 1) entry is N_v, not N_r; in (12) the heave-pitch
coupling is (Z_q + m u0) (Newton: m (w_dot - u q) = Z), not (Z_q - m u0), and the z row is
z_dot = w - u0 theta (the paper drops the w). The restoring moment is -(z_G W - z_B B) sin(theta).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from configs.vehicle import VehicleConfig


class Subsystem(str, Enum):
    HEADING = "heading"
    DEPTH = "depth"


@dataclass(frozen=True)
class _Coefficients:
    m_inv: np.ndarray  # inverse of the 2x2 mass block
    lin: np.ndarray  # 2 x n_dyn speed-proportional coefficients (multiply by u)
    const: np.ndarray  # 2 x n_dyn speed-independent coefficients (restoring)
    fin: np.ndarray  # (2,) fin coefficients (multiply by u^2)
    quad: np.ndarray  # (2,) quadratic cross-flow drag coefficients (multiply by |x_i|)
    # the same numbers as Python floats (nested lists), for DesignModel.sdc_rows
    lin_rows: list[list[float]] = field(init=False, repr=False, compare=False)
    const_rows: list[list[float]] = field(init=False, repr=False, compare=False)
    fin_vals: list[float] = field(init=False, repr=False, compare=False)
    quad_vals: list[float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, attr in (("lin", "lin_rows"), ("const", "const_rows"),
                           ("fin", "fin_vals"), ("quad", "quad_vals")):
            object.__setattr__(self, attr, getattr(self, name).tolist())


class DesignModel:
    """Linear (eq. 11 / 12) and SDC models of one subsystem; pure functions of state and speed."""

    def __init__(self, cfg: VehicleConfig, subsystem: Subsystem) -> None:
        self.subsystem = Subsystem(subsystem)
        m = cfg.mass_kg
        xg, _, zg = cfg.r_g_m
        mm = cfg.mass_matrix()
        d = cfg.dim
        rho2 = 0.5 * cfg.rho_kg_m3
        L = cfg.length_m
        # strip-theory cross-flow drag of a block section, at zero angle of attack of the other component:
        # Y = -rho/2 Cdy H L |v| v, N = -rho/2 Cdy H (L^4 / 32) |r| r (and likewise in heave and pitch)
        if self.subsystem is Subsystem.HEADING:
            idx = [1, 5]
            lin = np.array([[d("Yv"), d("Yr") - m], [d("Nv"), d("Nr") - m * xg]])
            const = np.zeros((2, 2))
            fin = np.array([d("Ydr"), d("Ndr")])
            cd, h = cfg.cf_cdy, cfg.cf_height_m
            self.n = 3
            self.output = 2  # psi
        else:
            idx = [2, 4]
            zgw = zg * cfg.weight_n - cfg.r_b_m[2] * cfg.buoyancy_n
            lin = np.array([[d("Zw"), d("Zq") + m, 0.0], [d("Muw"), d("Muq") - m * xg, 0.0]])
            const = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -zgw]])
            fin = np.array([d("Zds"), d("Mds")])
            cd, h = cfg.cf_cdz, cfg.cf_width_m
            self.n = 4
            self.output = 3  # z
        quad = -rho2 * cd * h * np.array([L, L**4 / 32.0])
        self._c = _Coefficients(np.linalg.inv(mm[np.ix_(idx, idx)]), lin, const, fin, quad)

    def linear(self, speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
        """A, B of eq. (11) or (12) at straight-run speed u0."""
        x0 = np.zeros(self.n)
        return self.sdc(x0, speed_m_s, quadratic=False)

    def turn_sway(self) -> tuple[float, float]:
        """(k_r, kappa) of the heading model's sway in a turn: v = k_r r + kappa r_dot / u.

        Eq. (11) with the rudder taken from its yaw row leaves the sway as the zero dynamics of r:
        v_dot = l_z v + c_r r + c_rd r_dot, l_z = a00 - b0 a10 / b1, c_r = a01 - b0 a11 / b1, c_rd = b0 / b1.
        Held quasi-steady (v_dot = 0; l_z is -0.18 1/s at 1 m/s for the NPS AUV): v = -(c_r r + c_rd r_dot) / l_z.
        A grows with u and b with u^2, so k_r = -c_r / l_z and kappa = -c_rd u / l_z do not depend on the speed."""
        if self.subsystem is not Subsystem.HEADING:
            raise ValueError("turn_sway is of the heading model")
        a, b = self.linear(1.0)
        b0, b1 = float(b[0, 0]), float(b[1, 0])
        l_z = float(a[0, 0]) - b0 * float(a[1, 0]) / b1
        c_r = float(a[0, 1]) - b0 * float(a[1, 1]) / b1
        return -c_r / l_z, -(b0 / b1) / l_z

    def sdc(self, x: np.ndarray, speed_m_s: float, quadratic: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """State-dependent coefficients with f(x) = A(x) x + B(x) u exactly for this model:
        speed dependence of every coefficient, sin(theta)/theta in restoring and depth rate, |v| v drag."""
        c, u = self._c, speed_m_s
        ndyn = c.lin.shape[1]
        f = c.lin * u + c.const
        if self.subsystem is Subsystem.DEPTH:
            th = x[2]
            f = f.copy()
            f[1, 2] *= _sinc(th)
        if quadratic:
            f = f.copy()
            f[0, 0] += c.quad[0] * abs(x[0])
            f[1, 1] += c.quad[1] * abs(x[1])
        a = np.zeros((self.n, self.n))
        a[:2, :ndyn] = c.m_inv @ f
        b = np.zeros((self.n, 1))
        b[:2, 0] = c.m_inv @ (c.fin * u * u)
        if self.subsystem is Subsystem.HEADING:
            a[2, 1] = 1.0
        else:
            th = x[2]
            a[2, 1] = 1.0
            a[3, 0] = math.cos(th)
            a[3, 2] = -u * _sinc(th)
        return a, b


    def sdc_rows(self, x: list[float], speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The state-dependent part of sdc(x, speed), bit for bit, for a caller that solves at every step: rows 0
        and 1 of A (2 x n_dyn; the rest of those rows is zero) and B's two non-zero entries (2,). The remaining
        rows of A are [0, 1, 0] (heading) or [0, 1, 0, 0] and [cos th, 0, -u sinc th, 0] (depth). The
        elementwise terms are computed on floats (the same IEEE operations as sdc's arrays); the two products
        with the inverse mass block stay numpy's, with the same shapes, because the CARE amplifies even a
        last-bit difference in A (BLAS sums in another order than plain floats)."""
        c, u = self._c, speed_m_s
        (l00, l01, *l0), (l10, l11, *l1) = c.lin_rows
        (c00, c01, *k0), (c10, c11, *k1) = c.const_rows
        q0, q1 = c.quad_vals
        f00 = l00 * u + c00 + q0 * abs(x[0])
        f01 = l01 * u + c01
        f10 = l10 * u + c10
        f11 = l11 * u + c11 + q1 * abs(x[1])
        if self.subsystem is Subsystem.DEPTH:
            f = np.array(((f00, f01, l0[0] * u + k0[0]), (f10, f11, (l1[0] * u + k1[0]) * _sinc(x[2]))))
        else:
            f = np.array(((f00, f01), (f10, f11)))
        g0, g1 = c.fin_vals
        return c.m_inv @ f, c.m_inv @ np.array((g0 * u * u, g1 * u * u))


def _sinc(th: float) -> float:
    return 1.0 - th * th / 6.0 if abs(th) < 1e-4 else math.sin(th) / th
