"""Controller comparison (paper Figs. 1-3): heading and depth steps for smc_sign, smc_sat, smc_tanh, hosmc and
sdre_hosmc on the nonlinear 6-DOF NPS AUV, plus the Riccati solver timing.

    python -m benchmarks.controllers --json out/controllers.json --plots out/plots

Two comparisons: "heading" / "depth" feed the laws the true state (as the paper's figures do), "noisy"
feeds them what the vehicle flies on in the SITL: the default scenario's AHRS, depth and DVL noise on the
measured states (configs/scenarios/dock.toml [sensors]), through the autopilot's motion filter
(autopilot/nav/motion_filter.py, configs/navigation.toml [motion]).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
import scipy.signal

from autopilot.control import make_law
from autopilot.control.design_model import Subsystem
from autopilot.control.reference import RefState, depth_desired, heading_desired, reference_step
from benchmarks.common import finish
from configs.control import LAWS, ControlConfig, load_control
from configs.schema import CONFIG_DIR, Table, read_toml
from configs.vehicle import VehicleConfig, load_vehicle
from sitl.vehicle.dynamics import Environment, SixDofModel
from sitl.vehicle.kinematics import rotation_body_to_ned

if TYPE_CHECKING:
    from autopilot.control.sdre_hosmc import SdreHosmc

SCENARIO = CONFIG_DIR / "benchmarks" / "controllers.toml"


@dataclass(frozen=True)
class Scenario:
    control_rate_hz: float
    sim_dt_s: float
    rpm: float
    duration_s: float
    settle_band: float
    steady_window_s: float
    hf_cutoff_hz: float
    heading_start_rad: float
    heading_target_rad: float
    heading_depth_m: float
    depth_start_m: float
    depth_target_m: float
    depth_heading_rad: float
    current_ned: np.ndarray
    bias_moment: np.ndarray
    seed: int
    spread: float


def load_scenario(path: Path | str = SCENARIO) -> Scenario:
    root = Table(read_toml(path), path)
    run, hd, dp, dist, err = (root.table(k) for k in ("run", "heading", "depth", "disturbance", "model_error"))
    sc = Scenario(
        control_rate_hz=run.number("control_rate_hz", 10.0, 200.0),
        sim_dt_s=run.number("sim_dt_s", 1e-4, 0.05),
        rpm=run.number("propeller_rpm", 100.0, 1500.0),
        duration_s=run.number("duration_s", 5.0, 3600.0),
        settle_band=run.number("settle_band", 1e-4, 0.5),
        steady_window_s=run.number("steady_window_s", 1.0, 600.0),
        hf_cutoff_hz=run.number("hf_cutoff_hz", 0.01, 25.0),
        heading_start_rad=math.radians(hd.number("start_deg", -180.0, 180.0)),
        heading_target_rad=math.radians(hd.number("target_deg", -180.0, 180.0)),
        heading_depth_m=hd.number("depth_m", 0.0, 500.0),
        depth_start_m=dp.number("start_m", 0.0, 500.0),
        depth_target_m=dp.number("target_m", 0.0, 500.0),
        depth_heading_rad=math.radians(dp.number("heading_deg", -180.0, 180.0)),
        current_ned=np.array(dist.vector("current_ned_m_s", 3, -3.0, 3.0)),
        bias_moment=np.array(dist.vector("bias_moment_nm", 3, -1e5, 1e5)),
        seed=err.integer("seed", 0, 2**31 - 1),
        spread=err.number("spread", 0.0, 0.9),
    )
    for t in (run, hd, dp, dist, err, root):
        t.finish()
    if sc.sim_dt_s * sc.control_rate_hz > 1.0 + 1e-9:
        raise ValueError(f"{path}: sim_dt_s must not exceed the control period")
    return sc


def water_relative(x: np.ndarray, current_ned: np.ndarray) -> np.ndarray:
    """Body-frame velocity relative to the water, nu_1 - R^T v_c (what a water-track log measures)."""
    return x[:3] - rotation_body_to_ned(x[9], x[10], x[11]).T @ current_ned


def perturbed_truth(vehicle: VehicleConfig, seed: int, spread: float) -> VehicleConfig:
    """The truth vehicle: every derivative scaled by a seeded uniform factor in [1 - spread, 1 + spread]."""
    rng = np.random.default_rng(seed)
    names = sorted(vehicle.hydro) + sorted(vehicle.added_mass)
    factors = rng.uniform(1.0 - spread, 1.0 + spread, size=len(names))
    return vehicle.with_scaled_derivatives(dict(zip(names, factors)))


@dataclass
class Run:
    t: np.ndarray
    output: np.ndarray  # psi (rad) or z (m)
    target: float
    start: float
    fin_cmd: np.ndarray  # commanded fin of the stepped channel (rad)
    fin_actual: np.ndarray
    sigma: np.ndarray
    reference: np.ndarray  # the reference model's output (rad or m)
    sdre_solver: dict | None


@dataclass(frozen=True)
class SensorNoise:
    """White noise on the measured states (the SITL's sensors) and the filter the autopilot puts after them."""

    yaw_rad: float
    pitch_rad: float
    rate_rad_s: float
    depth_m: float
    dvl_m_s: float
    motion: object  # autopilot.nav.motion_filter.MotionFilterParams
    seed: int


def sitl_noise(seed: int) -> SensorNoise:
    """The default scenario's sensor noise (white parts) and the autopilot's motion-filter settings."""
    from autopilot.nav.motion_filter import MotionFilterParams
    from configs.navigation import load_navigation
    from configs.scenario import load_scenario as load_sitl_scenario

    s = load_sitl_scenario().sensors
    d = s.depth
    return SensorNoise(s.ahrs.angle_sigma_rad[2], s.ahrs.angle_sigma_rad[1], s.ahrs.rate_sigma_rad_s[2],
                       d.sigma_hpa * 100.0 / (d.rho_kg_m3 * d.g_m_s2), s.dvl.sigma_m_s,
                       MotionFilterParams(**load_navigation().motion), seed)


def simulate_step(law_name: str, channel: Subsystem, sc: Scenario, vehicle: VehicleConfig,
                  truth: VehicleConfig, control: ControlConfig, duration_s: float | None = None,
                  noise: SensorNoise | None = None) -> Run:
    """Closed loop: both channels run the same law; the stepped channel is recorded at the control rate. With
    `noise`, the laws see noisy measurements through the motion filter (the same noise for every law)."""
    model = SixDofModel(truth)
    heading = make_law(law_name, Subsystem.HEADING, vehicle, control)
    turn_sway = heading.model.turn_sway()  # v_d of a turn, as Steering flies it
    depth = make_law(law_name, Subsystem.DEPTH, vehicle, control)
    hs, ds = heading.initial_state(), depth.initial_state()
    if channel is Subsystem.HEADING:
        psi0, psi_d, z0, z_d = sc.heading_start_rad, sc.heading_target_rad, sc.heading_depth_m, sc.heading_depth_m
    else:
        psi0 = psi_d = sc.depth_heading_rad
        z0, z_d = sc.depth_start_m, sc.depth_target_m
    u0 = truth.prop_advance_k_m * sc.rpm * 2 * math.pi / 60
    x = model.trim_state(u0, depth_m=z0, psi_rad=psi0)
    x[16] = sc.rpm
    env = Environment(sc.current_ned, np.concatenate([np.zeros(3), sc.bias_moment]))
    substeps = int(round(1.0 / (sc.control_rate_hz * sc.sim_dt_s)))
    n = int(round((duration_s or sc.duration_s) * sc.control_rate_hz))
    rec = np.zeros((n, 6))
    cmd = np.array([0.0, 0.0, 0.0, 0.0, sc.rpm])
    ref_h, ref_d = RefState(psi0, 0.0), RefState(z0, 0.0)
    gh, gd = control.heading, control.depth
    dt = 1.0 / sc.control_rate_hz
    if noise is not None:
        from autopilot.nav.motion_filter import MotionFilter

        rng = np.random.default_rng(noise.seed)
        mf = MotionFilter(noise.motion)  # type: ignore[arg-type]
    for i in range(n):
        t = i * dt
        # The comparison feeds true state, as the paper's; the autopilot uses its estimates. The design models
        # are written in velocities relative to the water, so the laws get u_r, v_r, w_r.
        nu_r = water_relative(x, sc.current_ned)
        speed = nu_r[0]
        v, w, q, r, theta, psi, z = nu_r[1], nu_r[2], x[4], x[5], x[10], x[11], x[8]
        if noise is not None:
            e = rng.standard_normal(7)
            est = mf.update(t, x[9], theta + noise.pitch_rad * e[0], psi + noise.yaw_rad * e[1],
                            q + noise.rate_rad_s * e[2], r + noise.rate_rad_s * e[3], z + noise.depth_m * e[4],
                            speed, v + noise.dvl_m_s * e[5], w + noise.dvl_m_s * e[6])
            psi, theta, z, v, w, q, r = est
        xd_h, xdd_h = heading_desired(ref_h, speed, control.min_speed_m_s, turn_sway)
        xd_d, xdd_d = depth_desired(ref_d, speed, control.min_speed_m_s)
        oh, hs = heading.update(hs, t, np.array([v, r, psi]), xd_h, speed, xdd_h)
        od, ds = depth.update(ds, t, np.array([w, q, theta, z]), xd_d, speed, xdd_d)
        ref_h = reference_step(ref_h, psi_d, dt, gh.ref_omega, gh.ref_rate_max, angular=True)
        ref_d = reference_step(ref_d, z_d, dt, gd.ref_omega, gd.ref_rate_max)
        cmd[0], cmd[1] = oh.fin_rad, od.fin_rad
        stepped = oh if channel is Subsystem.HEADING else od
        rec[i] = (t, x[11] if channel is Subsystem.HEADING else x[8], stepped.fin_rad,
                  x[12] if channel is Subsystem.HEADING else x[13], stepped.sigma,
                  ref_h.y if channel is Subsystem.HEADING else ref_d.y)
        for _ in range(substeps):
            x = model.step(x, cmd, env, sc.sim_dt_s)
    solver = None
    if law_name == "sdre_hosmc":
        law = cast("SdreHosmc", heading if channel is Subsystem.HEADING else depth)  # make_law("sdre_hosmc")
        solver = {"fast_solves": law.solver.fast_solves, "fallback_solves": law.solver.fallback_solves,
                  "kernel": law.solver.kernel}
    return Run(rec[:, 0], rec[:, 1], psi_d if channel is Subsystem.HEADING else z_d,
               psi0 if channel is Subsystem.HEADING else z0, rec[:, 2], rec[:, 3], rec[:, 4], rec[:, 5], solver)


def metrics(run: Run, channel: Subsystem, sc: Scenario) -> dict:
    """Step-response and chattering figures; heading in degrees, depth in metres, fins in degrees."""
    scale = math.degrees(1.0) if channel is Subsystem.HEADING else 1.0
    err = (run.output - run.target) * scale
    step = (run.target - run.start) * scale
    dt = 1.0 / sc.control_rate_hz
    band = sc.settle_band * abs(step)
    outside = np.nonzero(np.abs(err) > band)[0]
    # None (null in the JSON) when the output never settles within the band
    settling = float(run.t[outside[-1] + 1]) if len(outside) and outside[-1] + 1 < len(run.t) else (
        0.0 if not len(outside) else None)
    overshoot = max(0.0, float(np.max(err * math.copysign(1.0, step)))) / abs(step) * 100.0
    tail = run.t >= run.t[-1] - sc.steady_window_s
    fin_deg = np.degrees(run.fin_cmd)
    f, pxx = scipy.signal.welch(fin_deg, fs=sc.control_rate_hz, nperseg=min(256, len(fin_deg)), detrend="constant")
    total = float(np.sum(pxx))
    return {
        "iae": float(np.sum(np.abs(err)) * dt),
        "iae_ref": float(np.sum(np.abs(run.output - run.reference)) * scale * dt),  # against the reference model
        "settling_time_s": settling,
        "overshoot_pct": overshoot,
        "steady_state_error": float(np.mean(np.abs(err[tail]))),
        "fin_tv_deg_per_s": float(np.sum(np.abs(np.diff(fin_deg))) / (run.t[-1] - run.t[0])),
        "fin_hf_power_fraction": float(np.sum(pxx[f > sc.hf_cutoff_hz]) / total) if total > 0 else 0.0,
        "max_fin_deg": float(np.max(np.abs(fin_deg))),
    }


def plot(runs: dict, sc: Scenario, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    files = []
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    panels = ((Subsystem.HEADING, "(a) heading: rudder"), (Subsystem.DEPTH, "(b) depth: stern plane"))
    for ax, (ch, label) in zip(axes, panels):
        for law in ("smc_sign", "smc_sat", "smc_tanh"):
            r = runs[ch][law]
            ax.plot(r.t, np.degrees(r.fin_cmd), lw=0.8, label=law)
        ax.set_ylabel("fin command (deg)")
        ax.set_title(f"Fig. 1 {label} with disturbance")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    files.append(str(out / "fig1_control_effort.png"))
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    for ch, name, unit, conv in ((Subsystem.HEADING, "fig2_heading", "heading (deg)", math.degrees(1)),
                                 (Subsystem.DEPTH, "fig3_depth", "depth (m)", 1.0)):
        fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
        twin = axes[2].twinx()
        for law, color in (("smc_tanh", "C0"), ("hosmc", "C1"), ("sdre_hosmc", "C2")):
            r = runs[ch][law]
            axes[0].plot(r.t, r.output * conv, color=color, label=law)
            axes[1].plot(r.t, np.degrees(r.fin_cmd), color=color, lw=0.8, label=law)
            (twin if law == "sdre_hosmc" else axes[2]).plot(r.t, r.sigma, color=color, lw=0.8, label=law)
        twin.set_ylabel("SDRE-HOSMC sigma (fin rad)", color="C2")
        axes[0].axhline(runs[ch]["sdre_hosmc"].target * conv, color="k", ls="--", lw=0.7)
        if ch is Subsystem.DEPTH:
            axes[0].invert_yaxis()
        axes[0].set_ylabel(unit)
        axes[1].set_ylabel("fin command (deg)")
        axes[2].set_ylabel(f"SMC / HOSMC sigma ({'rad' if ch is Subsystem.HEADING else 'm'})")
        axes[2].set_xlabel("time (s)")
        axes[0].set_title(f"Fig. {2 if ch is Subsystem.HEADING else 3}: {ch.value} control with disturbance, "
                          "SMC, HOSMC and SDRE-HOSMC")
        for ax in axes:
            ax.grid(alpha=0.3)
            ax.legend(loc="best")
        fig.tight_layout()
        files.append(str(out / f"{name}.png"))
        fig.savefig(files[-1], dpi=110)
        plt.close(fig)
    return files


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, help="write the figures here")
    ap.add_argument("--plots", type=Path, help="write Figs. 1-3 as PNG into this folder")
    ap.add_argument("--scenario", type=Path, default=SCENARIO)
    ap.add_argument("--control", type=Path, default=None, help="control gains file (default configs/control.toml)")
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--solver-calls", type=int, default=2000)
    args = ap.parse_args(argv)
    from benchmarks import riccati

    sc = load_scenario(args.scenario)
    vehicle = load_vehicle()
    control = load_control(args.control) if args.control else load_control()
    truth = perturbed_truth(vehicle, sc.seed, sc.spread)
    laws = [s for s in args.laws.split(",") if s]
    result: dict = {"heading": {}, "depth": {}, "noisy": {"heading": {}, "depth": {}}}
    runs: dict = {Subsystem.HEADING: {}, Subsystem.DEPTH: {}}
    noise = sitl_noise(sc.seed)
    for noisy in (False, True):
        for ch in (Subsystem.HEADING, Subsystem.DEPTH):
            for law in laws:
                t0 = time.perf_counter()
                run = simulate_step(law, ch, sc, vehicle, truth, control, noise=noise if noisy else None)
                table = result["noisy"][ch.value] if noisy else result[ch.value]
                if not noisy:
                    runs[ch][law] = run
                table[law] = metrics(run, ch, sc)
                if run.sdre_solver:
                    table[law]["riccati"] = run.sdre_solver
                m = table[law]
                settle = "never" if m["settling_time_s"] is None else f"{m['settling_time_s']:5.1f} s"
                label = ("noisy " if noisy else "") + ch.value
                print(f"{label:14s} {law:11s} iae {m['iae']:7.1f} (ref {m['iae_ref']:6.1f})  settle {settle:>7s}  "
                  f"overshoot {m['overshoot_pct']:5.1f} %  sse {m['steady_state_error']:.4f}  "
                  f"tv {m['fin_tv_deg_per_s']:8.2f} deg/s  hf {m['fin_hf_power_fraction']:.3f}  "
                  f"max {m['max_fin_deg']:5.1f} deg  ({time.perf_counter() - t0:.1f} s)", flush=True)
    result["sdre_solver"] = riccati.measure(args.solver_calls)
    s = result["sdre_solver"]
    print(f"riccati   fast {s['fast_us_median']:.1f} us  scipy {s['scipy_us_median']:.1f} us  "
          f"speedup {s['speedup']:.1f}  max_rel_err {s['max_rel_err']:.2e}  kernel {s['kernel']}")
    result["scenario"] = {"file": str(args.scenario), "control": control.path, "truth_seed": sc.seed,
                          "truth_spread": sc.spread}
    if args.plots and all(law in laws for law in LAWS):
        result["plots"] = plot(runs, sc, args.plots)
    return finish(args.json, result, allow_nan=False)


if __name__ == "__main__":
    sys.exit(main())
