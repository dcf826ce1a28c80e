"""The report of a campaign folder (`auv-campaign report DIR`): from its result table only.

- report.json: per family and overall, runs, docked, success rate with its Wilson 95 % interval, first-attempt
  success, obstacle and platform contacts, runs that raised, attempts, time to dock; the failure taxonomy by
  the judge's reason; the worst runs, each with the one command that replays it as a full `auv-launch` run
  folder (plots, tlog): the in-process run equals the two processes step for step;
- entrance.png: lateral and heading error at the entrance plane against the judge's window, docked and missed;
- distributions.png: time to dock (docked runs) and approaches flown;
- report.html: all of it on one self-contained page (the PNGs inlined)."""
from __future__ import annotations

import base64
import html
import json
import math
import shlex
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from harness.families import spread, wilson
from harness.table import read_rows

__all__ = ["replay_command", "summarise_rows", "write_campaign_report"]

CONTACT = ("obstacle", "floor", "platform")


def summarise_rows(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The figures of a set of table rows."""
    n = len(rows)
    docked = [r for r in rows if r["docked"]]
    lo, hi = wilson(len(docked), n)
    return {
        "runs": n, "docked": len(docked), "success_rate": len(docked) / n if n else 0.0,
        "wilson_low": lo, "wilson_high": hi,
        "first_attempt_rate": sum(1 for r in docked if r["attempts"] == 1) / n if n else 0.0,
        "obstacle_contacts": sum(1 for r in rows if r["reason"] == "obstacle"),
        "platform_contacts": sum(1 for r in rows if r["reason"] == "platform"),
        "floor_contacts": sum(1 for r in rows if r["reason"] == "floor"),
        "errors": sum(1 for r in rows if r["reason"] == "error"),
        "attempts_mean": float(np.mean([r["attempts"] for r in rows if r["attempts"] is not None]))
        if any(r["attempts"] is not None for r in rows) else None,
        "time_to_dock_s": spread(r["time_s"] for r in docked),
        # a row's entrance errors are None when it never crossed the entrance plane (harness.engine.run_row)
        "lateral_err_m": spread(abs(r["lateral_err_m"]) for r in rows if r["lateral_err_m"] is not None),
        "heading_err_deg": spread(abs(r["heading_err_deg"]) for r in rows if r["heading_err_deg"] is not None),
        "reasons": dict(Counter(r["reason"] for r in rows).most_common()),
    }


def replay_command(row: dict[str, Any], out_root: str = "out/replay") -> str:
    """The auv-launch command that flies this run with the two processes, into its own run folder."""
    cmd = ["auv-launch", "--scenario", row["scenario"], "--sweep-ranges", row["sweep"],
           "--vary", f"{row['sweep_seed']},{row['variation']}"]
    if row.get("law"):
        cmd += ["--law", row["law"]]
    cmd += ["--out", f"{out_root}/{row['family']}-{row['sweep_seed']}-{row['variation']}"]
    return shlex.join(cmd)


def _badness(r: dict[str, Any], window_m: float, tol_deg: float) -> tuple[int, float]:
    """Sort key, worst first: contacts, errors, misses, time limits, then docked runs by their use of the window."""
    ranks = {"obstacle": 0, "floor": 0, "platform": 0, "error": 1, "time_limit": 3}
    rank = ranks.get(r["reason"], 2 if not r["docked"] else 4)
    lat, hdg = r["lateral_err_m"], r["heading_err_deg"]
    use = max(abs(lat) / window_m if lat is not None else 0.0, abs(hdg) / tol_deg if hdg is not None else 0.0)
    return rank, -use


def _plots(rows: list[dict[str, Any]], folder: Path, window_m: float, tol_deg: float) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    crossed = [r for r in rows if r["lateral_err_m"] is not None and r["heading_err_deg"] is not None]
    fig, ax = plt.subplots(figsize=(6.5, 5.0))
    for ok, colour, label in ((True, "tab:green", "docked"), (False, "tab:red", "missed")):
        pts = [(r["lateral_err_m"], r["heading_err_deg"]) for r in crossed if bool(r["docked"]) is ok]
        if pts:
            x, y = zip(*pts)
            ax.scatter(x, y, s=14, c=colour, label=f"{label} ({len(pts)})", alpha=0.75)
    ax.add_patch(plt.Rectangle((-window_m, -tol_deg), 2 * window_m, 2 * tol_deg, fill=False, ls="--", color="k",
                               label="judge's window"))
    ax.set_xlabel("lateral error at the entrance plane (m)")
    ax.set_ylabel("heading error (deg)")
    ax.set_title(f"Entrance errors, {len(crossed)} of {len(rows)} runs crossed the plane")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    p1 = folder / "entrance.png"
    fig.savefig(p1, dpi=110)
    plt.close(fig)

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.0, 4.0))
    t = [r["time_s"] for r in rows if r["docked"] and r["time_s"] is not None]
    if t:
        a1.hist(t, bins=min(30, max(5, len(t) // 3)), color="tab:blue")
    a1.set_xlabel("time to dock (s)")
    a1.set_ylabel("runs")
    a1.set_title(f"Time to dock ({len(t)} docked runs)")
    att = Counter(r["attempts"] for r in rows if r["attempts"] is not None)
    if att:
        ks = sorted(att)
        a2.bar([str(k) for k in ks], [att[k] for k in ks], color="tab:gray")
    a2.set_xlabel("approaches flown")
    a2.set_title("Approaches per run")
    fig.tight_layout()
    p2 = folder / "distributions.png"
    fig.savefig(p2, dpi=110)
    plt.close(fig)
    return [p1, p2]


def _html(report: dict[str, Any], pngs: list[Path]) -> str:
    def fig(p: Path) -> str:
        return f'<img alt="{p.stem}" src="data:image/png;base64,{base64.b64encode(p.read_bytes()).decode()}">'

    def pct(x: float) -> str:
        return f"{100.0 * x:.1f} %"

    rows = []
    for name, f in [("overall", report["overall"]), *report["families"].items()]:
        t = f["time_to_dock_s"]
        t_mean = "-" if t is None else f"{t['mean']:.0f}"
        rows.append(f"<tr><td>{html.escape(name)}</td><td>{f['runs']}</td><td>{f['docked']}</td>"
                    f"<td>{pct(f['success_rate'])}</td><td>[{pct(f['wilson_low'])}, {pct(f['wilson_high'])}]</td>"
                    f"<td>{pct(f['first_attempt_rate'])}</td><td>{f['obstacle_contacts']}</td>"
                    f"<td>{f['platform_contacts']}</td><td>{f['errors']}</td>"
                    f"<td>{t_mean}</td></tr>")
    reasons = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{v}</td></tr>"
                      for k, v in report["overall"]["reasons"].items())
    worst = "".join(f"<tr><td>{html.escape(w['key'])}</td><td>{html.escape(str(w['reason']))}</td>"
                    f"<td>{html.escape(str(w['detail'] or ''))}</td>"
                    f"<td><code>{html.escape(w['replay'])}</code></td></tr>"
                    for w in report["worst"])
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>Campaign {html.escape(report['campaign'])}</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:75em}}table{{border-collapse:collapse;margin:1em 0}}
td,th{{border:1px solid #bbb;padding:.25em .6em;text-align:right}}td:first-child{{text-align:left}}
code{{font-size:85%}}img{{max-width:48%;margin:.5em}}</style></head><body>
<h1>Campaign {html.escape(report['campaign'])}</h1>
<p>{report['overall']['runs']} runs from {html.escape(report['folder'])}; Wilson 95 % intervals.</p>
<table><tr><th>family</th><th>runs</th><th>docked</th><th>success</th><th>95 % interval</th><th>first attempt</th>
<th>obstacle contacts</th><th>platform contacts</th><th>errors</th><th>time to dock (s, mean)</th></tr>
{''.join(rows)}</table>
<h2>Failure taxonomy (judge's reason)</h2><table><tr><th>reason</th><th>runs</th></tr>{reasons}</table>
<h2>Entrance errors and distributions</h2>{''.join(fig(p) for p in pngs)}
<h2>Worst runs</h2><p>Each command replays the run with the simulator and autopilot processes into a full run
folder (plots, tlog, report.json).</p>
<table><tr><th>run</th><th>reason</th><th>judge</th><th>replay</th></tr>{worst}</table>
</body></html>
"""


def write_campaign_report(folder: Path | str, worst_n: int = 10) -> dict[str, Any]:
    """Write report.json, entrance.png, distributions.png and report.html into the campaign folder; the report."""
    folder = Path(folder)
    rows = sorted(read_rows(folder).values(), key=lambda r: (r["family"], r["sweep_seed"], r["variation"]))
    if not rows:
        raise FileNotFoundError(f"{folder} holds no campaign results (results.parquet or runs.jsonl)")
    from configs.scenario import load_scenario

    try:
        judge = load_scenario(Path(rows[0]["scenario"])).judge
        window_m, tol_deg = judge.lateral_window_m, math.degrees(judge.heading_tol_rad)
    except (OSError, ValueError):
        window_m, tol_deg = 0.5, 10.0
    fams: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        fams.setdefault(r["family"], []).append(r)
    ranked = sorted(rows, key=lambda r: _badness(r, window_m, tol_deg))
    worst = [{"key": r["key"], "docked": r["docked"], "reason": r["reason"], "detail": r["detail"],
              "replay": replay_command(r)} for r in ranked[:worst_n]]
    meta_path = folder / "campaign.json"
    name = json.loads(meta_path.read_text()).get("name", folder.name) if meta_path.is_file() else folder.name
    report = {"campaign": name, "folder": str(folder), "window": {"lateral_m": window_m, "heading_deg": tol_deg},
              "overall": summarise_rows(rows), "families": {k: summarise_rows(v) for k, v in fams.items()},
              "worst": worst}
    pngs = _plots(rows, folder, window_m, tol_deg)
    tmp = folder / ".report.json.tmp"
    tmp.write_text(json.dumps(report, indent=2, allow_nan=False, default=float))
    tmp.replace(folder / "report.json")
    (folder / "report.html").write_text(_html(report, pngs))
    return report
