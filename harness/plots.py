"""The run folder's PNGs (matplotlib, Agg), from truth.npz and, when present, the autopilot's flight.npz:

  plan.png       plan view: obstacles, dock nodes, the dock's track, the planned paths, true and estimated track
  heading.png    true and measured heading, the set-point
  depth.png      true depth, the set-point
  fins.png       commanded and actual rudder and stern plane, propeller rpm
  sliding.png    the sliding surfaces of the heading and depth laws
  lbl.png        LBL range innovations by beacon, accepted and rejected
  nav_error.png  navigation error (estimate minus truth) and the filter's position sigma

    python -m harness.plots RUN_DIR [--scenario FILE]
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from configs.scenario import Scenario, load_scenario
from geometry.planar import Circle
from harness.report import read_flight_log, read_truth


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path.name


def _mode_spans(ax, flight: dict | None) -> None:
    """Shade the autopilot's modes behind a time plot."""
    if flight is None or not len(flight["s"]["t_s"]):
        return
    t, modes = flight["s"]["t_s"], flight["mode"]
    colours = {"HOMING": "#dde8f6", "DOCKING": "#e3f3e0", "SURFACE": "#f8dddd", "HOLD": "#f5efd6"}
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or modes[i] != modes[start]:
            c = colours.get(modes[start])
            if c:
                ax.axvspan(t[start], t[i - 1], color=c, lw=0, zorder=0)
            start = i


def write_plots(run_dir: Path, scenario: Scenario | None = None) -> list[str]:
    """Write the PNGs into run_dir; returns their names. Panels without their data (no flight log) are left out."""
    plt = _plt()
    run_dir = Path(run_dir)
    truth = read_truth(run_dir / "truth.npz")
    fpath = run_dir / "flight.npz"
    flight = read_flight_log(fpath) if fpath.is_file() else None
    figures = [("plan.png", _plan_view), ("heading.png", _heading), ("depth.png", _depth), ("fins.png", _fins)]
    if flight is not None:
        figures += [("sliding.png", _sliding), ("lbl.png", _lbl), ("nav_error.png", _nav_error)]
    return [_save(draw(plt, truth, flight, scenario), run_dir / name) for name, draw in figures]


def _label(ax: Any, xlabel: str, ylabel: str, **legend: Any) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(**legend)


def _plan_view(plt: Any, truth: Any, flight: Any, scenario: Scenario | None) -> Any:
    """Obstacles, dock nodes and track, planned paths, the true and the estimated track."""
    fig, ax = plt.subplots(figsize=(7.5, 7.0))
    if scenario is not None:
        for i, ob in enumerate(scenario.obstacles):
            if isinstance(ob, Circle):
                ax.add_patch(plt.Circle((ob.center[1], ob.center[0]), ob.radius_m, color="0.6", alpha=0.7,
                                        label="obstacles" if i == 0 else None))
            else:
                v = np.asarray(ob.vertices)
                ax.add_patch(plt.Polygon(v[:, ::-1], closed=True, color="0.6", alpha=0.7,
                                         label="obstacles" if i == 0 else None))
        d = scenario.dock
        nodes = np.array(list(d.node_positions_ned().values()))  # at the mean pose
        ax.plot(nodes[:, 1], nodes[:, 0], "k^", ms=8, label="dock nodes")
    dn, de = truth["dock_n"], truth["dock_e"]
    ok = np.isfinite(dn)
    if ok.any():
        ax.plot(de[ok], dn[ok], "m-", lw=2, label="dock track")
        h = truth["dock_heading_rad"][ok][-1]
        ax.annotate("", xy=(de[ok][-1] + 15 * math.sin(h), dn[ok][-1] + 15 * math.cos(h)),
                    xytext=(de[ok][-1], dn[ok][-1]), arrowprops={"arrowstyle": "->", "color": "m"})
    if flight is not None:
        for k, (_t, pts) in enumerate(flight["paths"]):
            last = k == len(flight["paths"]) - 1
            ax.plot(pts[:, 1], pts[:, 0], "--", color="tab:orange", lw=1.4 if last else 0.6,
                    alpha=1.0 if last else 0.35, label="planned path" if last else None)
        s = flight["s"]
        ax.plot(s["nav_e"], s["nav_n"], "-", color="tab:blue", lw=1.0, label="estimated")
    ax.plot(truth["x7"], truth["x6"], "-", color="k", lw=1.2, label="true")
    ax.plot(truth["x7"][0], truth["x6"][0], "go", label="start")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("plan view")
    return fig


def _heading(plt: Any, truth: Any, flight: Any, scenario: Scenario | None) -> Any:
    """True, commanded and measured heading, the set-point on the unwrapped truth's branch."""
    t = truth["t_s"]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    _mode_spans(ax, flight)
    ax.plot(t, np.degrees(np.unwrap(truth["x11"])), "k-", lw=1, label="true")
    if flight is not None:
        s = flight["s"]
        ok = np.isfinite(s["psi_rad"])
        ref = np.unwrap(truth["x11"])
        psi_d = s["psi_d_rad"]
        # set-point on the same branch as the unwrapped truth
        near = np.interp(s["t_s"], t, ref)
        psi_d_u = psi_d + 2 * np.pi * np.round((near - psi_d) / (2 * np.pi))
        ax.plot(s["t_s"], np.degrees(psi_d_u), "r--", lw=1, label="set-point")
        psi_u = s["psi_rad"] + 2 * np.pi * np.round((near - s["psi_rad"]) / (2 * np.pi))
        ax.plot(s["t_s"][ok], np.degrees(psi_u[ok]), "b-", lw=0.6, alpha=0.7, label="measured")
    _label(ax, "t (s)", "heading (deg)", fontsize=8)
    return fig


def _depth(plt: Any, truth: Any, flight: Any, scenario: Scenario | None) -> Any:
    fig, ax = plt.subplots(figsize=(9, 3.6))
    _mode_spans(ax, flight)
    ax.plot(truth["t_s"], truth["x8"], "k-", lw=1, label="true")
    if flight is not None:
        ax.plot(flight["s"]["t_s"], flight["s"]["depth_d_m"], "r--", lw=1, label="set-point")
    ax.invert_yaxis()
    _label(ax, "t (s)", "depth (m)", fontsize=8)
    return fig


def _fins(plt: Any, truth: Any, flight: Any, scenario: Scenario | None) -> Any:
    """Commanded and actual rudder, stern plane and propeller."""
    t = truth["t_s"]
    fig, axs = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for ax, cmd, act, label in ((axs[0], "cmd_rudder_rad", "x12", "rudder"), (axs[1], "cmd_stern_rad", "x13", "stern")):
        ax.plot(t, np.degrees(truth[cmd]), color="0.6", lw=0.5, label="commanded")
        ax.plot(t, np.degrees(truth[act]), "k-", lw=1, label="actual")
        ax.set_ylabel(f"{label} (deg)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axs[2].plot(t, truth["cmd_prop_rpm"], color="0.6", lw=0.8, label="commanded")
    axs[2].plot(t, truth["x16"], "k-", lw=1, label="actual")
    axs[2].set_ylabel("propeller (rpm)")
    axs[2].set_xlabel("t (s)")
    axs[2].grid(alpha=0.3)
    axs[2].legend(fontsize=8, loc="upper right")
    return fig


def _sliding(plt: Any, truth: Any, flight: Any, scenario: Scenario | None) -> Any:
    """The sliding surfaces of the two laws (from the flight log)."""
    s = flight["s"]
    fig, axs = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for ax, col, label in ((axs[0], "sigma_heading", "sigma heading"), (axs[1], "sigma_depth", "sigma depth")):
        _mode_spans(ax, flight)
        ax.plot(s["t_s"], s[col], "k-", lw=0.8)
        ax.axhline(0.0, color="r", lw=0.5)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axs[1].set_xlabel("t (s)")
    return fig


def _lbl(plt: Any, truth: Any, flight: Any, scenario: Scenario | None) -> Any:
    """LBL range innovations by beacon, accepted and rejected."""
    fig, ax = plt.subplots(figsize=(9, 4))
    lbl = flight["lbl"]
    acc = lbl["accepted"] > 0.5
    inn = lbl["innovation_m"]
    for b in sorted(set(lbl["beacon_id"][np.isfinite(lbl["beacon_id"])].tolist())):
        m = (lbl["beacon_id"] == b) & acc & np.isfinite(inn)
        ax.plot(lbl["rx_time_s"][m], inn[m], ".", ms=3, label=f"beacon {int(b)} accepted")
    rej = ~acc & np.isfinite(inn)
    if rej.any():
        ax.plot(lbl["rx_time_s"][rej], np.clip(inn[rej], -30, 30), "rx", ms=4, label="rejected (clipped at 30 m)")
    ax.set_ylim(-32, 32)
    _label(ax, "t (s)", "range innovation (m)", fontsize=8, ncol=2)
    return fig


def _nav_error(plt: Any, truth: Any, flight: Any, scenario: Scenario | None) -> Any:
    """The navigation error against the filter's own position sigma."""
    t = truth["t_s"]
    s = flight["s"]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    ok = np.isfinite(s["nav_n"])
    if ok.any():
        tn = np.interp(s["t_s"][ok], t, truth["x6"])
        te = np.interp(s["t_s"][ok], t, truth["x7"])
        ax.plot(s["t_s"][ok], np.hypot(s["nav_n"][ok] - tn, s["nav_e"][ok] - te), "k-", lw=1, label="|error|")
        ax.plot(s["t_s"][ok], s["pos_sigma_m"][ok], "b--", lw=1, label="position sigma")
    _label(ax, "t (s)", "m", fontsize=8)
    return fig


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m harness.plots", description="PNGs of a run folder")
    p.add_argument("run_dir", type=Path)
    p.add_argument("--scenario", type=Path, default=None, help="scenario for obstacles and nodes")
    args = p.parse_args(argv)
    sc = load_scenario(args.scenario) if args.scenario else None
    print("\n".join(write_plots(args.run_dir, sc)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
