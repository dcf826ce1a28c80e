"""The campaign engine measured (harness.engine on a Dask LocalCluster): one campaign run with 1 and with 2
worker processes, side by side in one run.

    python -m benchmarks.campaign [--runs 8] [--time-limit 150] [--json PATH]

Prints runs per hour with 1 and 2 workers (from the cluster being ready to the last row written; the cluster's
start is printed apart), the scaling efficiency rate(2) / (2 rate(1)), the engine's overhead per run with one
worker ((campaign wall time - sum of the runs' own wall times) / sum of the runs' wall times: scheduling,
transfer and the table's writing), and whether the two campaigns' rows are identical (but wall time and
worker). The runs are cut at --time-limit simulated seconds so that they are of about one length: the
figure is the engine's, not the tail of one long docking. Also printed: how much longer the same runs took two
at a time (run_slowdown_2: the machine's share of the loss). `--json` keys: runs, rate_1_runs_per_h,
rate_2_runs_per_h, scaling_efficiency, overhead_fraction, identical_rows (and run_slowdown_2, the startup and
wall times).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from benchmarks.common import write_json
from harness.campaign import CAMPAIGN_DIR, campaign_jobs, load_campaign
from harness.engine import run_campaign
from harness.inproc import Job
from harness.table import read_rows

VOLATILE = ("wall_s", "worker")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.campaign", description=__doc__.split("\n\n")[0])
    p.add_argument("--campaign", type=Path, default=CAMPAIGN_DIR / "quick.toml")
    p.add_argument("--runs", type=int, default=8, help="the campaign's first N runs")
    p.add_argument("--time-limit", type=float, default=150.0, help="each run's time limit (simulated s)")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    spec = load_campaign(args.campaign)
    jobs = [j._replace(time_limit_s=args.time_limit) for j in campaign_jobs(spec)]
    # the first N runs, taken round-robin over the families
    by_family: dict[str, list[Job]] = {}
    for j in jobs:
        by_family.setdefault(j.family, []).append(j)
    picked: list[Job] = []
    while len(picked) < args.runs and any(by_family.values()):
        for fam in list(by_family):
            if by_family[fam] and len(picked) < args.runs:
                picked.append(by_family[fam].pop(0))
    out: dict = {"runs": len(picked), "time_limit_s": args.time_limit}
    tables = {}
    with tempfile.TemporaryDirectory(prefix="auv-campaign-bench-") as tmp:
        for n in (1, 2):
            folder = Path(tmp) / f"w{n}"
            run = run_campaign(picked, folder, campaign=spec.name, workers=n)
            rows = read_rows(folder)
            tables[n] = {k: {c: v for c, v in r.items() if c not in VOLATILE} for k, r in rows.items()}
            work = sum(r["wall_s"] for r in rows.values())
            out[f"rate_{n}_runs_per_h"] = 3600.0 * run.done / run.wall_s
            out[f"startup_{n}_s"] = run.startup_s
            out[f"wall_{n}_s"] = run.wall_s
            out[f"run_wall_sum_{n}_s"] = work
            if n == 1:
                out["overhead_fraction"] = (run.wall_s - work) / work
            print(f"{n} worker{'s' if n > 1 else ''}: {run.done} runs in {run.wall_s:.1f} s (cluster start "
                  f"{run.startup_s:.1f} s): {out[f'rate_{n}_runs_per_h']:.0f} runs/h; the runs' own wall time "
                  f"{work:.1f} s", flush=True)
    out["scaling_efficiency"] = out["rate_2_runs_per_h"] / (2.0 * out["rate_1_runs_per_h"])
    # how much longer the same runs took two at a time (the two cores' shared caches, memory and clock): the
    # machine's share of what the efficiency loses, beside the engine's
    out["run_slowdown_2"] = out["run_wall_sum_2_s"] / out["run_wall_sum_1_s"]
    out["identical_rows"] = tables[1] == tables[2]
    print(f"scaling efficiency rate(2) / (2 rate(1)) = {out['scaling_efficiency']:.3f} (the runs themselves took "
          f"{100.0 * (out['run_slowdown_2'] - 1.0):.1f} % longer two at a time); engine overhead per run "
          f"{100.0 * out['overhead_fraction']:.2f} % of its wall time (1 worker); rows identical: "
          f"{out['identical_rows']}")
    if args.json is not None:
        write_json(args.json, out)
    return 0 if out["identical_rows"] else 1


if __name__ == "__main__":
    sys.exit(main())
