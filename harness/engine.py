"""The one engine for running many missions: Dask distributed, on a LocalCluster of worker processes on this
machine by default, or on any cluster whose scheduler address is given (`dask scheduler` / `dask worker`,
dask-jobqueue, Kubernetes). One task is one mission in the in-process harness (harness.inproc: no ports, runs
anywhere the package is installed); no scheduler, queue or RPC of our own.

- `run_campaign(jobs, folder, ...)`: the campaign's runs into its result table (harness.table) as they arrive,
  skipping runs already there (`resume`), with a progress line (runs done, success so far, runs per minute,
  time left) and the Dask dashboard's address;
- `run_many(jobs, workers)`: the full result dicts of the jobs, in order (benchmarks.inproc --sweep and
  benchmarks.docking); one worker runs them in this process, more on a LocalCluster.

Every cluster this module starts listens on 127.0.0.1 only (scheduler, workers, dashboard)."""
from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from drivers.atomic_file import write_atomic
from harness.families import NO_CROSSING
from harness.inproc import Job, job_scenario, run_job, run_scenario
from harness.table import ResultTable

__all__ = ["CampaignRun", "cluster_client", "run_campaign", "run_many", "run_row"]


def _worker_name() -> str:
    try:
        from distributed import get_worker

        w = get_worker()
        return str(w.name if w.name is not None else w.address)
    except (ImportError, ValueError):
        return "local"


def run_row(job: Job, campaign: str = "") -> dict[str, Any]:
    """One mission of a campaign, as its table row (harness.table.COLUMNS). A run that raises is a row with
    reason "error" and the exception in detail: one broken run never ends the campaign."""
    from harness.families import attempts

    t0 = time.perf_counter()
    row: dict[str, Any] = {"key": job.key, "campaign": campaign, "family": job.family, "sweep_seed": job.sweep_seed,
                           "variation": job.variation, "law": job.law, "scenario": job.scenario, "sweep": job.sweep}
    try:
        sc = job_scenario(job)
        v, cur, dk = sc.vehicle, sc.current, sc.dock
        row.update(scenario_seed=sc.run.seed, start_north_m=v.north_m, start_east_m=v.east_m,
                   start_heading_deg=math.degrees(v.heading_rad), current_speed_m_s=cur.speed_m_s,
                   current_direction_deg=math.degrees(cur.direction_rad), lbl_range_sigma_m=sc.lbl.range_sigma_m,
                   lbl_outlier_rate=sc.lbl.outlier_rate, lbl_dropout_rate=sc.lbl.dropout_rate,
                   usbl_dropout_rate=dk.usbl.dropout_rate, usbl_outlier_rate=dk.usbl.outlier_rate,
                   usbl_latency_s=dk.usbl.latency_s, report_loss_rate=dk.report_loss_rate,
                   net_buoyancy_n=sc.plant.net_buoyancy_n, plant_nominal=sc.plant.nominal)
        res = run_scenario(sc, law=job.law, truth=False)
        e = res["entrance"]
        if res["reason"] in NO_CROSSING:  # no entrance crossing: the judge's pose figures are not entrance errors
            e = dict.fromkeys(e)
        row.update(docked=res["docked"], reason=res["reason"], detail=res["detail"], attempts=attempts(res),
                   time_s=res["time_s"], lateral_err_m=e["lateral_err_m"], vertical_err_m=e["vertical_err_m"],
                   heading_err_deg=e["heading_err_deg"], pitch_err_deg=e["pitch_err_deg"], speed_m_s=e["speed_m_s"],
                   rudder_tv_deg_s=res["fin_tv_deg_s"]["rudder"], stern_tv_deg_s=res["fin_tv_deg_s"]["stern"],
                   final_mode=res["final_mode"], failsafes=",".join(sorted(res["failsafes"])))
    except Exception as exc:  # noqa: BLE001 - reported in the row, the campaign goes on
        row.update(docked=False, reason="error", detail=f"{type(exc).__name__}: {exc}")
    row["wall_s"] = time.perf_counter() - t0
    row["worker"] = _worker_name()
    return row


@contextlib.contextmanager
def cluster_client(workers: int | None = None, scheduler: str | None = None,
                   echo: Callable[[str], None] | None = None) -> Iterator[Any]:
    """A distributed.Client: on the scheduler at `scheduler`, else on a LocalCluster of `workers` single-thread
    worker processes (default: this machine's cores), all on 127.0.0.1. The dashboard's address goes to echo."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        client = Client(scheduler, timeout="20s")
        try:
            if echo is not None:
                echo(f"scheduler {scheduler}, {len(client.scheduler_info().get('workers', {}))} workers; dashboard "
                     f"{client.dashboard_link}")
            yield client
        finally:
            client.close()
        return
    n = workers if workers is not None else (os.cpu_count() or 1)
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        if echo is not None:
            echo(f"local cluster: {n} worker processes; dashboard {client.dashboard_link}")
        yield client
    finally:
        client.close()
        cluster.close()


class CampaignRun:
    """What run_campaign did: rows run now, rows skipped (already in the table), wall time."""

    def __init__(self) -> None:
        self.done = 0
        self.skipped = 0
        self.docked = 0
        self.startup_s = 0.0  # connecting to (or starting) the cluster
        self.wall_s = 0.0  # from the cluster being ready to the last row written
        self.table: Path | None = None


def _progress(done: int, total: int, docked: int, t0: float, skipped: int) -> str:
    el = time.perf_counter() - t0
    rate = done / el * 60.0 if el > 0 else 0.0
    left = (total - done) / rate if rate > 0 else math.inf
    ok = f"{docked} docked ({100.0 * docked / done:.1f} %)" if done else "0 docked"
    more = f", {skipped} already in the table" if skipped else ""
    return (f"{done}/{total} runs, {ok}, {rate:.1f} runs/min, "
            f"{'?' if not math.isfinite(left) else f'{left:.1f} min'} left{more}")


def run_campaign(jobs: Iterable[Job], folder: Path | str, *, campaign: str = "", workers: int | None = None,
                 scheduler: str | None = None, resume: bool = False, echo: Callable[[str], None] | None = None,
                 flush_s: float = 5.0, meta: dict[str, Any] | None = None) -> CampaignRun:
    """Run the jobs on Dask into the table in `folder`. Without resume, a folder whose table already holds
    rows is refused (FileExistsError); with it, the runs already there are skipped. meta: the campaign's
    description, written to FOLDER/campaign.json once the folder is accepted; a folder with rows whose
    campaign.json names another campaign is refused (FileExistsError), before anything is written."""
    jobs = list(jobs)
    keys = [j.key for j in jobs]
    if len(set(keys)) != len(keys):
        raise ValueError("a campaign lists the same run twice")
    table = ResultTable(folder, flush_s=flush_s)
    out = CampaignRun()
    try:
        if table.rows and not resume:
            raise FileExistsError(f"{folder} already holds {len(table.rows)} runs: --resume to complete it, or "
                                  "another --out")
        if meta is not None:
            meta_path = table.folder / "campaign.json"
            if table.rows and meta_path.is_file():
                other = json.loads(meta_path.read_text()).get("name")
                if other != meta.get("name"):
                    raise FileExistsError(f"{folder} holds campaign {other!r}, not {meta.get('name')!r}: another "
                                          "--out")
            write_atomic(meta_path, json.dumps(meta, indent=2).encode())
        todo = [j for j in jobs if j.key not in table]
        out.skipped = len(jobs) - len(todo)
        t0 = time.perf_counter()
        if todo:
            from distributed import as_completed

            with cluster_client(workers, scheduler, echo) as client:
                t_ready = time.perf_counter()
                out.startup_s = t_ready - t0
                futures = [client.submit(run_row, j, campaign, key=f"auv-run-{campaign}-{j.key}", pure=False)
                           for j in todo]
                for fut in as_completed(futures):
                    row = fut.result()
                    table.add(row)
                    out.done += 1
                    out.docked += bool(row.get("docked"))
                    out.wall_s = time.perf_counter() - t_ready
                    if echo is not None:
                        echo(_progress(out.done, len(todo), out.docked, t0, out.skipped))
                    fut.release()
    finally:
        table.close()
    out.table = table.folder
    return out


def run_many(jobs: Iterable[Job], workers: int = 1, scheduler: str | None = None) -> Iterator[dict]:
    """The results of the jobs (harness.inproc.run_job's dicts, with events), in order, each as soon as it and
    those before it are done; workers <= 1 (and no scheduler) runs them in this process."""
    jobs = list(jobs)
    if workers <= 1 and scheduler is None:
        yield from map(run_job, jobs)
        return
    with cluster_client(workers, scheduler) as client:
        futures = client.map(run_job, jobs, pure=False)
        for fut in futures:
            yield fut.result()
            fut.release()
