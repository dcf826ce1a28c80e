"""`auv-campaign`: Monte-Carlo docking campaigns on Dask (harness.engine), and their reports.

    auv-campaign configs/campaigns/quick.toml                    # on this machine's cores
    auv-campaign CAMPAIGN.toml --workers 2 --out out/campaigns/q # the folder of the table and the report
    auv-campaign CAMPAIGN.toml --scheduler tcp://HOST:8786       # on an existing Dask cluster
    auv-campaign CAMPAIGN.toml --out DIR --resume                # complete a killed campaign
    auv-campaign report DIR                                      # (re)write DIR's report

Exit status: 0 when the campaign ran (whatever its success rate), 2 for a bad command line or campaign file,
1 when it could not run (a scheduler that does not answer, a folder that already holds another campaign)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from configs.schema import ConfigError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def _echo(line: str) -> None:
    print(line, flush=True)


def _report_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="auv-campaign report", description="(Re)write a campaign folder's report")
    p.add_argument("folder", type=Path)
    args = p.parse_args(argv)
    from harness.campaign_report import write_campaign_report

    try:
        rep = write_campaign_report(args.folder)
    except FileNotFoundError as exc:
        print(f"auv-campaign report: {exc}", file=sys.stderr)
        return EXIT_FAILED
    _print_summary(rep, args.folder)
    return EXIT_OK


def _print_summary(rep: dict, folder: Path) -> None:
    for name, f in [*rep["families"].items(), ("overall", rep["overall"])]:
        print(f"{name:>12}: {f['docked']}/{f['runs']} docked ({100 * f['success_rate']:.1f} %, 95 % "
              f"[{100 * f['wilson_low']:.1f}, {100 * f['wilson_high']:.1f}]), first attempt "
              f"{100 * f['first_attempt_rate']:.1f} %, contacts {f['obstacle_contacts']} obstacle / "
              f"{f['platform_contacts']} platform / {f['floor_contacts']} floor")
    print(f"report: {folder / 'report.html'} (report.json, entrance.png, distributions.png)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="auv-campaign", description="Run a Monte-Carlo docking campaign on Dask "
                                "(`auv-campaign report DIR` rewrites a folder's report)")
    p.add_argument("campaign", type=Path, help="campaign file (configs/campaigns/*.toml)")
    p.add_argument("--out", type=Path, default=None, help="campaign folder (default out/campaigns/NAME)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="local worker processes (default: CPU count)")
    where.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="an existing Dask scheduler")
    p.add_argument("--resume", action="store_true", help="skip the runs already in the folder's table")
    p.add_argument("--no-report", action="store_true", help="write the table only")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["report"]:
        return _report_main(argv[1:])
    args = build_parser().parse_args(argv)
    from harness.campaign import campaign_jobs, load_campaign

    try:
        if args.workers is not None and args.workers <= 0:
            raise ValueError("--workers must be positive")
        spec = load_campaign(args.campaign)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"auv-campaign: {exc}", file=sys.stderr)
        return EXIT_USAGE
    folder = args.out if args.out is not None else Path("out/campaigns") / spec.name
    folder = folder.resolve()
    meta = {"name": spec.name, "file": str(spec.path.resolve()), "runs": spec.runs,
            "families": {f.name: {"runs": f.runs, "seed": f.seed, "start": f.start, "scenario": str(f.scenario),
                                  "sweep": str(f.sweep)} for f in spec.families},
            "law": spec.law, "time_limit_s": spec.time_limit_s}
    _echo(f"campaign {spec.name}: {spec.runs} runs in {len(spec.families)} families -> {folder}")
    from harness.engine import run_campaign

    try:
        run = run_campaign(campaign_jobs(spec), folder, campaign=spec.name, workers=args.workers,
                           scheduler=args.scheduler, resume=args.resume, echo=_echo, meta=meta)
    except FileExistsError as exc:
        print(f"auv-campaign: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except (OSError, TimeoutError) as exc:
        print(f"auv-campaign: could not run the campaign: {exc}", file=sys.stderr)
        return EXIT_FAILED
    _echo(f"{run.done} runs done in {run.startup_s + run.wall_s:.0f} s ({run.skipped} already in the table); "
          f"table {folder / 'results.parquet'}")
    if not args.no_report:
        from harness.campaign_report import write_campaign_report

        _print_summary(write_campaign_report(folder), folder)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
