"""Robustness of the heading and depth laws by design: the SDRE-HOSMC's optimal part designed on the vehicle
file, closed around the plants that configs/scenarios/sweep_plant.toml flies, with the motion filter's lags.

    python -m benchmarks.robustness [--json PATH]

At the straight-run point (x = 0) the SDRE of eqs. (16)-(19) is the LQR of the linear models (11)-(12) with the
output integrator: u = -K x_a. Per subsystem and speed this prints
- the closed loop's slowest pole (spectral abscissa, 1/s) on the design model, and the worst over the corners
  of the +-20 % box of the subsystem's plant groups (derivatives, fin effectiveness), the gains unchanged;
- the input gain margin: the factors on the fin's effectiveness between which the nominal loop stays stable
  (an LQR without lags keeps [1/2, inf); the motion filter's low passes take some of that);
- the phase margin and delay margin at the fin (the loop broken at the fin, lags included): the fin servo
  and the 20 ms tick must stay well inside the delay margin;
- the constant deviations the output integrator has to hold: the fin trim against a 1 deg fin offset (the
  offset itself) and against a net buoyancy of 0.5 % of the weight (stern plane and pitch), against the fins'
  limit.
The super-twisting term (k1, k2 of configs/control.toml) is left out: it adds to these margins, and its gains
are small (a trim of the sliding variable, not the robustness). Pure numerics on the autopilot's design code.
"""
from __future__ import annotations

import argparse
import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.control import make_law
from autopilot.control.design_model import DesignModel, Subsystem
from autopilot.control.riccati import solve_care_scipy
from autopilot.control.sdre_hosmc import SdreHosmc
from benchmarks.common import finish
from configs.control import ControlConfig, load_control
from configs.navigation import load_navigation
from configs.scenario import PlantConfig
from configs.vehicle import VehicleConfig, load_vehicle

SPEEDS_M_S = (0.5, 1.0, 1.5)  # slow (a retry), docking, cruise
DEVIATION = 0.2  # +-20 %: configs/scenarios/sweep_plant.toml
GROUPS = {Subsystem.HEADING: ("yaw_sway_scale", "rudder_scale"),
          Subsystem.DEPTH: ("pitch_heave_scale", "stern_plane_scale")}


@dataclass(frozen=True)
class Lags:
    """First-order low passes on the measured velocity and rate (autopilot/nav/motion_filter.py); the angles
    and the depth are complementary-filtered without lag."""

    velocity_tau_s: float
    rate_tau_s: float


def _law(vehicle: VehicleConfig, control: ControlConfig, sub: Subsystem) -> SdreHosmc:
    law = make_law("sdre_hosmc", sub, vehicle, control)
    assert isinstance(law, SdreHosmc)
    return law


def augmented(vehicle: VehicleConfig, control: ControlConfig, sub: Subsystem,
              u: float) -> tuple[np.ndarray, np.ndarray]:
    """A_a, B_a of the law's own design model of `vehicle` at x = 0 and speed u (with the output integrator)."""
    law = _law(vehicle, control, sub)
    return law.augmented(np.zeros(law.model.n), u)


def design_gain(vehicle: VehicleConfig, control: ControlConfig, sub: Subsystem, u: float) -> np.ndarray:
    """K of eq. (19) at x = 0: the gain the law flies a straight run with, (n + 1,)."""
    law = _law(vehicle, control, sub)
    a, b = law.augmented(np.zeros(law.model.n), u)
    p = solve_care_scipy(a, b, law.solver.q, law.solver.r)
    return (np.linalg.inv(law.solver.r) @ b.T @ p)[0]


def loop(a: np.ndarray, b: np.ndarray, k: np.ndarray, lags: Lags | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(F, G, H) of the loop broken at the fin: state [x_a, filtered velocity, filtered rate], fin in, the
    law's -K x_a on the filtered states out (u = H s; closed: F + G H)."""
    n = a.shape[0]
    if lags is None:
        return a, b, -k.reshape(1, -1)
    f = np.zeros((n + 2, n + 2))
    f[:n, :n] = a
    for j, (idx, tau) in enumerate(((0, lags.velocity_tau_s), (1, lags.rate_tau_s))):
        f[n + j, idx] = 1.0 / tau
        f[n + j, n + j] = -1.0 / tau
    g = np.zeros((n + 2, 1))
    g[:n] = b
    h = np.zeros((1, n + 2))
    h[0, :n] = -k
    h[0, 0], h[0, 1] = 0.0, 0.0  # the law sees the filtered velocity and rate
    h[0, n], h[0, n + 1] = -k[0], -k[1]
    return f, g, h


def abscissa(a: np.ndarray, b: np.ndarray, k: np.ndarray, lags: Lags | None, fin_scale: float = 1.0) -> float:
    """Largest real part of the closed loop's poles (1/s), the fin's effectiveness times fin_scale."""
    f, g, h = loop(a, b * fin_scale, k, lags)
    return float(np.max(np.linalg.eigvals(f + g @ h).real))


def gain_margin(a: np.ndarray, b: np.ndarray, k: np.ndarray, lags: Lags | None) -> tuple[float, float]:
    """(low, high): the fin-effectiveness factors between which the loop stays stable (bisection from 1;
    high is inf when it holds to 1000)."""
    def stable(s: float) -> bool:
        return abscissa(a, b, k, lags, s) < 0.0

    def edge(lo: float, hi: float) -> float:  # stable at lo, unstable at hi
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if stable(mid) else (lo, mid)
        return lo

    low = 0.0 if stable(1e-3) else edge(1.0, 1e-3)
    high = math.inf if stable(1e3) else edge(1.0, 1e3)
    return low, high


def phase_delay_margin(a: np.ndarray, b: np.ndarray, k: np.ndarray, lags: Lags | None) -> tuple[float, float, float]:
    """(phase margin deg, crossover 1/s, delay margin s) of L(s) = -H (sI - F)^-1 G, the smallest over the
    gain crossovers."""
    f, g, h = loop(a, b, k, lags)
    w = np.logspace(-4, 2, 6001)
    eye = np.eye(f.shape[0])
    lw = np.array([(-h @ np.linalg.solve(1j * x * eye - f, g))[0, 0] for x in w])
    mag = np.abs(lw)
    cross = np.nonzero((mag[:-1] - 1.0) * (mag[1:] - 1.0) <= 0.0)[0]
    best = (math.inf, math.nan, math.inf)
    for i in cross:
        # interpolate in log |L| between the grid points
        t = math.log(mag[i]) / (math.log(mag[i]) - math.log(mag[i + 1]))
        wc = float(w[i] * (w[i + 1] / w[i]) ** t)
        lc = (-h @ np.linalg.solve(1j * wc * eye - f, g))[0, 0]
        pm = math.degrees(math.pi + math.atan2(lc.imag, lc.real)) % 360.0
        pm = pm - 360.0 if pm > 180.0 else pm
        dm = math.radians(pm) / wc if pm > 0 else 0.0
        if dm < best[2]:
            best = (pm, wc, dm)
    return best


def heave_trim(vehicle: VehicleConfig, u: float, heave_force_n: float) -> tuple[float, float]:
    """(stern plane rad, pitch rad) that hold depth in a straight run at u against a constant heave force
    (positive down: a heavy vehicle), from eq. (12) at rest (w_dot = q_dot = 0, q = 0, z_dot = w - u theta = 0)."""
    model = DesignModel(vehicle, Subsystem.DEPTH)
    a, b = model.linear(u)
    e = model._c.m_inv @ np.array([heave_force_n, 0.0])
    # rows 0-1 of A on [w, q, theta] with w = u theta, q = 0: unknowns theta, delta
    m = np.array([[a[0, 0] * u + a[0, 2], b[0, 0]], [a[1, 0] * u + a[1, 2], b[1, 0]]])
    theta, delta = np.linalg.solve(m, -e)
    return float(delta), float(theta)


def analyse(vehicle: VehicleConfig | None = None, control: ControlConfig | None = None,
            lags: Lags | None = None) -> dict:
    vehicle = vehicle or load_vehicle()
    control = control or load_control()
    if lags is None:
        m = load_navigation().motion
        lags = Lags(m["velocity_tau_s"], m["rate_tau_s"])
    out: dict = {}
    for sub in (Subsystem.HEADING, Subsystem.DEPTH):
        rows = []
        for u in SPEEDS_M_S:
            k = design_gain(vehicle, control, sub, u)
            a, b = augmented(vehicle, control, sub, u)
            worst, worst_at = -math.inf, None
            for f in itertools.product((1.0 - DEVIATION, 1.0 + DEVIATION), repeat=2):
                plant = PlantConfig.from_groups(dict(zip(GROUPS[sub], f))).apply(vehicle)
                ap, bp = augmented(plant, control, sub, u)
                s = abscissa(ap, bp, k, lags)
                if s > worst:
                    worst, worst_at = s, dict(zip(GROUPS[sub], f))
            low, high = gain_margin(a, b, k, lags)
            pm, wc, dm = phase_delay_margin(a, b, k, lags)
            row = {"speed_m_s": u, "abscissa_nominal_1_s": abscissa(a, b, k, lags),
                   "abscissa_nominal_no_lag_1_s": abscissa(a, b, k, None),
                   "abscissa_worst_1_s": worst, "worst_corner": worst_at,
                   "gain_margin": [low, high], "phase_margin_deg": pm, "crossover_1_s": wc, "delay_margin_s": dm}
            if sub is Subsystem.DEPTH:
                delta, theta = heave_trim(vehicle, u, 0.005 * vehicle.weight_n)
                row["buoyancy_trim_deg"] = {"stern_plane": math.degrees(delta), "pitch": math.degrees(theta)}
            rows.append(row)
        out[sub.value] = rows
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.robustness", description=__doc__.split("\n\n")[0])
    p.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = p.parse_args(argv)
    res = analyse()
    for sub, rows in res.items():
        print(f"{sub}: closed loop at x = 0, +-{DEVIATION * 100:.0f} % of {', '.join(GROUPS[Subsystem(sub)])}")
        for r in rows:
            lo, hi = r["gain_margin"]
            extra = ""
            if "buoyancy_trim_deg" in r:
                t = r["buoyancy_trim_deg"]
                extra = f"  0.5 % heavy: plane {t['stern_plane']:+.2f} deg pitch {t['pitch']:+.2f} deg"
            print(f"  u {r['speed_m_s']:.1f} m/s: slowest pole {r['abscissa_nominal_1_s']:+.3f} 1/s "
                  f"(no lags {r['abscissa_nominal_no_lag_1_s']:+.3f}), worst corner {r['abscissa_worst_1_s']:+.3f} "
                  f"at {r['worst_corner']}; fin gain margin [{lo:.2f}, {hi:.3g}]; phase margin "
                  f"{r['phase_margin_deg']:.0f} deg at {r['crossover_1_s']:.2f} 1/s, delay margin "
                  f"{r['delay_margin_s']:.2f} s{extra}")
    return finish(args.json, res)


if __name__ == "__main__":
    raise SystemExit(main())
