"""Heading and depth control stage of the tick: set-points through the reference models, then the configured
control law (SMC, HOSMC or SDRE-HOSMC) for the rudder and the stern plane. Pure: state in the object, time and
measurements as arguments.

With the SDRE-HOSMC law and its compiled kernel (SdreHosmc.compiled), each subsystem's reference model and law
step is one call of the kernel's steer(): the same numbers bit for bit as reference_step, heading_desired /
depth_desired and SdreHosmc.update, without the arrays and state objects; the Python path runs a step whenever
the kernel declines it (no warm start yet, or a solve it cannot certify). The law and reference states are kept
as tuples of floats; hs, ds, ref_h and ref_d are views of them (LawState, RefState) that can also be assigned."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from autopilot.control import make_law
from autopilot.control.base import LawState
from autopilot.control.design_model import Subsystem
from autopilot.control.reference import RefState, depth_desired, heading_desired, reference_step_floats
from configs.control import ControlConfig
from configs.vehicle import VehicleConfig

if TYPE_CHECKING:
    from autopilot.control.sdre_hosmc import SdreHosmc


class _TupleView:
    """An attribute kept as the tuple of a state dataclass's fields (the form the compiled path reads and
    writes), read and assigned as the dataclass (None stays None)."""

    def __init__(self, cls: type, fields: tuple[str, ...], store: str) -> None:
        self.cls, self.fields, self.store = cls, fields, store

    def __get__(self, obj: object, owner: type | None = None):
        if obj is None:
            return self
        v = getattr(obj, self.store)
        return None if v is None else self.cls(*v)

    def __set__(self, obj: object, state) -> None:
        setattr(obj, self.store, None if state is None else tuple(getattr(state, f) for f in self.fields))


_LAW_FIELDS = ("t_s", "nu", "e_int", "fin_rad")
_REF_FIELDS = ("y", "y_dot", "y_ddot", "y_dddot")


@dataclass(frozen=True)
class SteeringOutput:
    rudder_rad: float
    stern_rad: float
    sigma_heading: float
    sigma_depth: float


class Steering:
    # the laws' states (LawState) and the reference models' states (RefState), kept as tuples of floats
    hs = _TupleView(LawState, _LAW_FIELDS, "_hs")
    ds = _TupleView(LawState, _LAW_FIELDS, "_ds")
    ref_h = _TupleView(RefState, _REF_FIELDS, "_ref_h")
    ref_d = _TupleView(RefState, _REF_FIELDS, "_ref_d")

    def __init__(self, vehicle: VehicleConfig, control: ControlConfig, law: str | None = None) -> None:
        self.control = control
        self.law_name = law or control.law
        # Any: the three laws share update() and initial_state(); only SDRE-HOSMC has the compiled step
        self.heading: Any = cast(Any, make_law(self.law_name, Subsystem.HEADING, vehicle, control))
        self.depth: Any = cast(Any, make_law(self.law_name, Subsystem.DEPTH, vehicle, control))
        # both laws have the compiled step (whose depth reference uses the law's min_speed): step()'s fast path
        self._compiled = bool(getattr(self.heading, "compiled", False) and getattr(self.depth, "compiled", False)
                              and self.depth.min_speed == control.min_speed_m_s)
        self._hk: Any = self.heading.kernel if self._compiled else None
        self._dk: Any = self.depth.kernel if self._compiled else None
        self._hs: tuple[Any, ...] = ()  # (t_s | None, nu, e_int, fin_rad) of a LawState
        self._ds: tuple[Any, ...] = ()
        self.hs, self.ds = self.heading.initial_state(), self.depth.initial_state()
        # the heading model's sway in a turn, for heading_desired's v_d (the compiled step has the same)
        self._turn_sway = self.heading.model.turn_sway()
        self._ref_h: tuple[float, ...] | None = None  # (y, y_dot, y_ddot, y_dddot) of a RefState
        self._ref_d: tuple[float, ...] | None = None
        self.t_prev: float | None = None
        # the heading reference model's natural frequency and rate limit when not None (a guidance phase that
        # needs a faster heading loop than the configured one: terminal homing), else control.heading's
        self.heading_ref_omega: float | None = None
        self.heading_ref_rate_max: float | None = None
        # read-only view of the last step for logging: its output and the measured heading and depth
        self.last: SteeringOutput | None = None
        self.last_psi: float = float("nan")
        self.last_depth: float = float("nan")

    @property
    def kernel(self) -> str:
        """"c" if step() runs the compiled SDRE-HOSMC step (autopilot.control._care.SdreKernel), else "python"."""
        return "c" if self._compiled else "python"

    def step(self, t_s: float, psi_d: float, depth_d: float, *, psi: float, r: float, theta: float, q: float,
             depth: float, v_r: float, w_r: float, u_r: float, psi_d_rate: float = 0.0) -> SteeringOutput:
        """One step of both subsystems. psi_d_rate: the heading set-point's own rate (a path's curve), fed forward
        to the heading reference through its target: the reference's rate command is omega (target - y) within
        its rate limit, so psi_d + psi_d_rate / omega makes it omega (psi_d - y) + psi_d_rate, and a set-point
        turning steadily is tracked without the lag psi_d_rate / omega. The rate is held within the reference's
        rate limit (more means nothing to it, and a kink's rate would shift the target by radians)."""
        g = self.control
        rh, rd = self._ref_h, self._ref_d
        if rh is None or rd is None:  # both or neither: they are set together
            rh, rd = (psi, 0.0, 0.0, 0.0), (depth, 0.0, 0.0, 0.0)
        dt = 0.0 if self.t_prev is None else max(0.0, t_s - self.t_prev)
        self.t_prev = t_s
        om = g.heading.ref_omega if self.heading_ref_omega is None else self.heading_ref_omega
        rmax = g.heading.ref_rate_max if self.heading_ref_rate_max is None else self.heading_ref_rate_max
        if psi_d_rate != 0.0:
            psi_d = psi_d + max(-rmax, min(rmax, psi_d_rate)) / om
        hs, ds = self._hs, self._ds
        if self._compiled:
            # (fin, sigma, nu, e_int, *reference state); fin None: the kernel declined the law step
            oh = self._hk.steer(t_s, hs[0], hs[1], hs[2], u_r, v_r, r, psi, rh[0], rh[1], rh[2], rh[3], psi_d, dt,
                                om, rmax)
            if oh[0] is None:
                ref = RefState(*oh[4:])
                xd = heading_desired(ref, u_r, g.min_speed_m_s, self._turn_sway)
                oh = self._sdre_python(self.heading, hs, t_s, (v_r, r, psi), xd, u_r) + oh[4:]
            od = self._dk.steer(t_s, ds[0], ds[1], ds[2], u_r, w_r, q, theta, depth, rd[0], rd[1], rd[2], rd[3],
                                depth_d, dt, g.depth.ref_omega, g.depth.ref_rate_max)
            if od[0] is None:
                ref = RefState(*od[4:])
                od = self._sdre_python(self.depth, ds, t_s, (w_r, q, theta, depth),
                                       depth_desired(ref, u_r, g.min_speed_m_s), u_r) + od[4:]
            self._ref_h, self._ref_d = oh[4:], od[4:]
            self._hs = (t_s, oh[2], oh[3], oh[0])
            self._ds = (t_s, od[2], od[3], od[0])
            self.last = SteeringOutput(oh[0], od[0], oh[1], od[1])
        else:
            if dt > 0:
                rh = reference_step_floats(rh[0], rh[1], rh[2], psi_d, dt, om, rmax, True)
                rd = reference_step_floats(rd[0], rd[1], rd[2], depth_d, dt, g.depth.ref_omega,
                                           g.depth.ref_rate_max)
            self._ref_h, self._ref_d = rh, rd
            xd_h, xdd_h = heading_desired(RefState(*rh), u_r, g.min_speed_m_s, self._turn_sway)
            xd_d, xdd_d = depth_desired(RefState(*rd), u_r, g.min_speed_m_s)
            oh, self.hs = self.heading.update(LawState(*hs), t_s, np.array([v_r, r, psi]), xd_h, u_r, xdd_h)
            od, self.ds = self.depth.update(LawState(*ds), t_s, np.array([w_r, q, theta, depth]), xd_d, u_r, xdd_d)
            self.last = SteeringOutput(oh.fin_rad, od.fin_rad, oh.sigma, od.sigma)
        self.last_psi, self.last_depth = psi, depth
        return self.last

    @staticmethod
    def _sdre_python(law: SdreHosmc, s: tuple, t_s: float, x: tuple[float, ...],
                     desired: tuple[np.ndarray, np.ndarray], u_r: float) -> tuple[float, float, float, float]:
        """SdreHosmc.update from the state tuple s where the kernel declined: (fin, sigma, nu, e_int)."""
        xd, xdd = desired
        out, st = law.update(LawState(*s), t_s, np.array(x), xd, u_r, xdd)
        return out.fin_rad, out.sigma, st.nu, st.e_int
