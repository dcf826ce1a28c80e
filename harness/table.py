"""The result table of a campaign, one row per run, kept so that a killed campaign loses at most the runs in
flight and a resumed one repeats none:

- `runs.jsonl`, the journal: each finished run appended as one JSON line, flushed and fsync'ed before the next
  is taken (a line torn by a kill is dropped on reading, and that run is run again);
- `results.parquet`, the table (pyarrow): rewritten from all rows, atomically (a temporary file in the same
  folder, fsync'ed, then os.replace), every `flush_s` and at the end; sorted by family, seed and variation.

Reading takes the union of both, keyed by the run's key (family/seed/variation)."""
from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any

__all__ = ["COLUMNS", "JOURNAL", "TABLE", "ResultTable", "read_rows"]

JOURNAL = "runs.jsonl"
TABLE = "results.parquet"

# column -> pyarrow type name; every row has every column (None where it has no value)
COLUMNS: dict[str, str] = {
    "key": "string", "campaign": "string", "family": "string", "sweep_seed": "int64", "variation": "int64",
    "scenario_seed": "int64", "law": "string", "scenario": "string", "sweep": "string",
    "docked": "bool", "reason": "string", "detail": "string", "attempts": "int64", "time_s": "float64",
    "lateral_err_m": "float64", "vertical_err_m": "float64", "heading_err_deg": "float64",
    "pitch_err_deg": "float64", "speed_m_s": "float64", "rudder_tv_deg_s": "float64", "stern_tv_deg_s": "float64",
    "final_mode": "string", "failsafes": "string",
    "start_north_m": "float64", "start_east_m": "float64", "start_heading_deg": "float64",
    "current_speed_m_s": "float64", "current_direction_deg": "float64", "lbl_range_sigma_m": "float64",
    "lbl_outlier_rate": "float64", "lbl_dropout_rate": "float64", "usbl_dropout_rate": "float64",
    "usbl_outlier_rate": "float64", "usbl_latency_s": "float64", "report_loss_rate": "float64",
    "net_buoyancy_n": "float64", "plant_nominal": "bool",
    "wall_s": "float64", "worker": "string",
}


def _clean(row: dict[str, Any]) -> dict[str, Any]:
    """The row with every column, non-finite floats as None (JSON and Parquet both take null)."""
    out: dict[str, Any] = {}
    for k in COLUMNS:
        v = row.get(k)
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        out[k] = v
    return out


def read_rows(folder: Path | str) -> dict[str, dict[str, Any]]:
    """{key: row} from a campaign folder's table and journal (the journal's row wins); {} if neither exists."""
    folder = Path(folder)
    rows: dict[str, dict[str, Any]] = {}
    table = folder / TABLE
    if table.is_file():
        import pyarrow.parquet as pq  # type: ignore[import-untyped]

        for r in pq.read_table(table).to_pylist():
            rows[r["key"]] = r
    journal = folder / JOURNAL
    if journal.is_file():
        with journal.open("rb") as f:
            for line in f:
                try:
                    r = json.loads(line)
                except (json.JSONDecodeError, UnicodeDecodeError):
                    continue  # a line torn by a kill: that run is run again
                if isinstance(r, dict) and isinstance(r.get("key"), str):
                    rows[r["key"]] = _clean(r)
    return rows


class ResultTable:
    """The rows of one campaign folder: `add(row)` journals it at once; the Parquet table follows every flush_s
    seconds and on `flush()`."""

    def __init__(self, folder: Path | str, flush_s: float = 5.0) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.rows = read_rows(self.folder)
        self.flush_s = flush_s
        self._last_flush = time.monotonic()
        path = self.folder / JOURNAL
        torn = path.is_file() and path.stat().st_size > 0 and path.read_bytes()[-1:] != b"\n"
        self._journal = path.open("ab")
        if torn:  # a line cut by a kill: the next row starts on a line of its own
            self._journal.write(b"\n")

    def __contains__(self, key: str) -> bool:
        return key in self.rows

    def add(self, row: dict[str, Any]) -> None:
        r = _clean(row)
        self.rows[r["key"]] = r
        self._journal.write(json.dumps(r, allow_nan=False).encode() + b"\n")
        self._journal.flush()
        os.fsync(self._journal.fileno())
        if time.monotonic() - self._last_flush >= self.flush_s:
            self.flush()

    def sorted_rows(self) -> list[dict[str, Any]]:
        return sorted(self.rows.values(), key=lambda r: (r["family"], r["sweep_seed"], r["variation"]))

    def flush(self) -> Path:
        """Write the Parquet table atomically; its path."""
        import pyarrow as pa  # type: ignore[import-untyped]
        import pyarrow.parquet as pq  # type: ignore[import-untyped]

        types = {"string": pa.string(), "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}
        schema = pa.schema([(k, types[t]) for k, t in COLUMNS.items()])
        rows = self.sorted_rows()
        table = pa.Table.from_pylist(rows, schema=schema)
        path = self.folder / TABLE
        tmp = path.with_name(f".{TABLE}.{os.getpid()}.tmp")
        pq.write_table(table, tmp)
        with tmp.open("rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        self._last_flush = time.monotonic()
        return path

    def close(self) -> None:
        self.flush()
        self._journal.close()
