"""The run report: report.json from the files of one run folder (sitl_result.json, autopilot.json, truth.npz
and, when the autopilot wrote one, flight.npz). Reads files only: the simulator never imports the autopilot.

    python -m harness.report RUN_DIR        # (re)writes RUN_DIR/report.json and prints it
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any, cast

import numpy as np

from geometry.angles import wrap_pi

FIN_MAX_RAD = math.radians(20.0)  # fallback when the vehicle file cannot be read




def read_truth(path: Path) -> dict[str, np.ndarray]:
    """truth.npz as {column: array} plus "lbl" {column: array}."""
    with np.load(path, allow_pickle=False) as z:
        cols = [str(c) for c in z["truth_columns"]]
        tr = z["truth"]
        lcols = [str(c) for c in z["lbl_columns"]]
        lbl = z["lbl"]
    out: dict[str, Any] = {c: tr[:, i] for i, c in enumerate(cols)}
    out["lbl"] = {c: lbl[:, i] for i, c in enumerate(lcols)}
    return out


def read_flight_log(path: Path) -> dict[str, Any]:
    """The autopilot's flight.npz (autopilot/flight_log.py's format): {"s": {column: array}, "mode": [name per
    sample], "lbl": {column: array}, "lbl_reason": [name per range], "paths": [(t, (k, 2))], "meta": dict}."""
    with np.load(path, allow_pickle=False) as z:
        cols = [str(c) for c in z["sample_columns"]]
        s = z["samples"]
        modes = [str(m) for m in z["modes"]]
        lcols = [str(c) for c in z["lbl_columns"]]
        lbl = z["lbl"]
        reasons = [str(r) for r in z["lbl_reasons"]]
        starts, pts = z["path_start"], z["path_ne"]
        paths = [(float(t), pts[starts[i]:starts[i + 1]]) for i, t in enumerate(z["path_t"])]
        meta = json.loads(str(z["meta_json"]))
    samples = {c: s[:, i] for i, c in enumerate(cols)}
    ri = lcols.index("reason")
    return {"s": samples, "mode": [modes[int(i)] for i in samples["mode"]],
            "lbl": {c: lbl[:, i] for i, c in enumerate(lcols)},
            "lbl_reason": [reasons[int(i)] for i in lbl[:, ri]], "paths": paths, "meta": meta}


def _stats(x: np.ndarray) -> dict[str, float] | None:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return None
    return {"mean": float(np.mean(x)), "rms": float(np.sqrt(np.mean(x * x))),
            "p95": float(np.percentile(np.abs(x), 95)), "max_abs": float(np.max(np.abs(x)))}


def phase_times(modes: list, end_s: float) -> dict[str, float]:
    """Seconds spent in each mode from autopilot.json's [(t, mode)] transitions up to end_s."""
    out: dict[str, float] = {}
    for i, (t, m) in enumerate(modes):
        t_next = modes[i + 1][0] if i + 1 < len(modes) else end_s
        out[m] = out.get(m, 0.0) + max(0.0, float(t_next) - float(t))
    return out


HF_HZ = 1.0  # above this a fin command's motion counts as high frequency (no servo follows it usefully)


def fin_activity(t: np.ndarray, cmd_rad: np.ndarray) -> dict[str, float] | None:
    """How much a commanded fin moves: total variation (sum of |step to step change|) per second, deg/s, and
    the share of the command's power (linear trend removed) above HF_HZ, from the whole record: a phase's
    slow manoeuvres (periods of tens of seconds) would leak into every band of short segments, which is why
    this does not use benchmarks.controllers' Welch estimate (5 s segments, right for its step responses)."""
    t, c = np.asarray(t, dtype=float), np.asarray(cmd_rad, dtype=float)
    if c.size < 4 or t[-1] <= t[0]:
        return None
    tv = float(np.degrees(np.sum(np.abs(np.diff(c)))) / (t[-1] - t[0]))
    x = c - np.polyval(np.polyfit(t - t[0], c, 1), t - t[0])
    power = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(c.size, d=float(np.median(np.diff(t))))
    total = float(power[1:].sum())
    hf = float(power[f > HF_HZ].sum()) / total if total > 0.0 else 0.0
    return {"total_variation_deg_s": tv, "hf_share": hf}


def fin_activity_by_phase(t: np.ndarray, cmd_rad: np.ndarray, modes: list, end_s: float) -> dict[str, Any]:
    """fin_activity over the whole run ("all") and over each mode's time (autopilot.json's transitions;
    a mode entered more than once: its longest stretch)."""
    out: dict[str, Any] = {"all": fin_activity(t, cmd_rad)}
    spans: dict[str, tuple[float, float]] = {}
    for i, (t0, m) in enumerate(modes):
        t1 = float(modes[i + 1][0]) if i + 1 < len(modes) else end_s
        if t1 - float(t0) > (spans[m][1] - spans[m][0] if m in spans else -1.0):
            spans[m] = (float(t0), t1)
    for m, (t0, t1) in spans.items():
        sel = (t >= t0) & (t <= t1)
        out[m] = fin_activity(t[sel], cmd_rad[sel])
    return out


def _fin_max(scenario_path: str | None) -> float:
    try:
        from configs.scenario import load_scenario

        # None (no scenario in the result): Path(None) raises TypeError, caught below
        return float(load_scenario(cast(str, scenario_path)).vehicle.config.fin_max_rad)
    except Exception:  # noqa: BLE001 - the report still works from the logs alone
        return FIN_MAX_RAD


def build_report(run_dir: Path, launch: dict | None = None) -> dict:
    """Everything report.json holds; missing files give None sections (and are listed in "missing")."""
    run_dir = Path(run_dir)
    missing = [n for n in ("sitl_result.json", "autopilot.json", "truth.npz", "flight.npz")
               if not (run_dir / n).is_file()]
    res = json.loads((run_dir / "sitl_result.json").read_text()) if "sitl_result.json" not in missing else {}
    apj = json.loads((run_dir / "autopilot.json").read_text()) if "autopilot.json" not in missing else {}
    truth = read_truth(run_dir / "truth.npz") if "truth.npz" not in missing else None
    flight = read_flight_log(run_dir / "flight.npz") if "flight.npz" not in missing else None
    end_s = float(res.get("time_s", truth["t_s"][-1] if truth is not None and len(truth["t_s"]) else 0.0))
    rep: dict[str, Any] = {
        "docked": bool(res.get("docked", False)),
        # the launcher's reason (interrupted, a child died, timeout) wins over the simulator's "stopped by signal"
        "reason": (res["reason"] if res.get("docked") or not (launch or {}).get("reason")
                   else cast(dict, launch)["reason"])
                  if res else ((launch or {}).get("reason") or "no simulator result"),
        "detail": res.get("detail", ""),
        "time_s": end_s,
        "seed": res.get("seed"),
        "scenario": res.get("scenario"),
        "entrance": res.get("entrance"),
        "phases_s": phase_times(apj.get("modes", []), end_s),
        "final_mode": apj.get("final_mode"),
        "failsafes": apj.get("failsafes", {}),
        "events": len(apj.get("events", [])),
    }
    rep["time_to_dock_s"] = end_s if rep["docked"] else None
    # distance flown and controller statistics from the truth
    ctl: dict[str, Any] = {"law": (flight or {}).get("meta", {}).get("law")}
    if truth is not None and len(truth["t_s"]) > 1:
        n, e, d = truth["x6"], truth["x7"], truth["x8"]
        rep["distance_flown_m"] = float(np.sum(np.sqrt(np.diff(n) ** 2 + np.diff(e) ** 2 + np.diff(d) ** 2)))
        t = truth["t_s"]
        fmax = _fin_max(res.get("scenario"))
        for name, col in (("rudder", "cmd_rudder_rad"), ("stern", "cmd_stern_rad")):
            c = truth[col]
            rate = np.diff(c) / np.maximum(np.diff(t), 1e-9)
            ctl[f"{name}_cmd_rms_deg"] = float(np.degrees(np.sqrt(np.mean(c * c))))
            ctl[f"{name}_saturated_fraction"] = float(np.mean(np.abs(c) >= fmax * 0.999))
            ctl[f"{name}_cmd_rate_rms_deg_s"] = float(np.degrees(np.sqrt(np.mean(rate * rate))))
            ctl.setdefault("fins", {})[name] = fin_activity_by_phase(t, c, apj.get("modes", []), end_s)
    else:
        rep["distance_flown_m"] = None
    nav: dict[str, Any] = {}
    if flight is not None:
        s = flight["s"]
        steering = np.isfinite(s["psi_rad"]) & np.isfinite(s["psi_d_rad"])
        he = _stats(np.degrees(wrap_pi(s["psi_rad"][steering] - s["psi_d_rad"][steering])))
        de = _stats((s["depth_m"] - s["depth_d_m"])[np.isfinite(s["depth_m"])])
        ctl.update({"heading_err_deg": he, "depth_err_m": de, "sigma_heading": _stats(s["sigma_heading"]),
                    "sigma_depth": _stats(s["sigma_depth"]), "samples": int(len(s["t_s"])),
                    "plans": flight["meta"].get("plans")})
        ok = np.isfinite(s["nav_n"])
        if truth is not None and ok.any():
            tn = np.interp(s["t_s"][ok], truth["t_s"], truth["x6"])
            te = np.interp(s["t_s"][ok], truth["t_s"], truth["x7"])
            err = np.hypot(s["nav_n"][ok] - tn, s["nav_e"][ok] - te)
            nav.update({"initialised_at_s": float(s["t_s"][ok][0]), "error_m": _stats(err),
                        "error_final_m": float(err[-1])})
        nav["position_sigma_m"] = _stats(s["pos_sigma_m"])
        lbl = flight["lbl"]
        acc = lbl["accepted"] > 0.5
        reasons = flight["lbl_reason"]
        nav.update({"lbl_ranges": int(len(acc)), "lbl_accepted": int(acc.sum()),
                    "lbl_by_reason": {r: reasons.count(r) for r in sorted(set(reasons))},
                    "lbl_residual_accepted_m": _stats(lbl["innovation_m"][acc])})
        m = flight["meta"]
        nav.update({k: m.get(k) for k in ("reinits", "current_resets", "fixes_accepted", "fixes_rejected")})
    nav["initialised"] = apj.get("nav", {}).get("initialised")
    if apj.get("timing"):
        ctl["tick_us"] = apj["timing"].get("tick_us")
    rep["controller"] = ctl
    rep["navigation"] = nav
    fm = (flight or {}).get("meta", {})
    fin_rej = res.get("fin_node", {}).get("rejected", {})
    rep["counters"] = {
        "late_commands": res.get("late_commands"),
        "fin_node_rejected": fin_rej,
        "fin_node_rejected_total": int(sum(fin_rej.values())) if fin_rej else 0,
        "fin_node_timeouts": res.get("fin_node", {}).get("timeouts"),
        "sim_mavlink_bad_packets": res.get("mavlink_bad_packets"),
        "autopilot_bad_fin_frames": apj.get("bad_fin_frames"),
        "autopilot_overruns": apj.get("overruns"),
        "nav_ranges_rejected": fm.get("rejected_by_reason"),
        "nav_dvl_rejected": fm.get("dvl_rejected"),
        "nav_input_faults": fm.get("input_faults"),
        "failsafes": len(apj.get("failsafes", {}) or {}),
        "flight_log_errors": fm.get("record_errors"),
    }
    if launch:
        rep["launch"] = launch
    rep["missing"] = missing
    return rep


def write_report(run_dir: Path, launch: dict | None = None) -> dict:
    """build_report, written atomically to run_dir/report.json."""
    rep = build_report(run_dir, launch)
    tmp = Path(run_dir) / "report.json.tmp"
    tmp.write_text(json.dumps(_nan_to_none(rep), indent=2, default=float, allow_nan=False))
    tmp.replace(Path(run_dir) / "report.json")
    return rep


def _nan_to_none(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _nan_to_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_nan_to_none(v) for v in x]
    if isinstance(x, (float, np.floating)) and not math.isfinite(x):
        return None
    return x


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m harness.report RUN_DIR", file=sys.stderr)
        return 2
    print(json.dumps(write_report(Path(argv[0])), indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
