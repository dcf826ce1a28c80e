"""The autopilot's flight log: what it believed and commanded, decimated to a fixed rate, for the launcher's
report and plots (the simulator's truth log holds what really happened).

`FlightLog.record(t, ap, out)` is called once per tick by the daemon, after the command has gone out; it only
reads the autopilot. Per sample (at `rate_hz`, default 10 Hz): time, mode, navigation north/east, position
sigma, estimated current, heading and its set-point, depth and its set-point, the commanded fins and rpm and
the sliding surfaces of the heading and depth laws. Not decimated: every planned path (the mission's
waypoints, stored whenever the mission replaces them) and every LBL range outcome (time of reception, beacon,
innovation, d^2, accepted or not, the filter's reason). `save(path)` writes one .npz atomically (tmp file,
then os.replace). A tick the recorder cannot read is counted (`record_errors`), never raised into the loop.
"""
from __future__ import annotations

import io
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

SAMPLE_COLUMNS = ("t_s", "mode", "nav_n", "nav_e", "pos_sigma_m", "current_n", "current_e", "psi_rad", "psi_d_rad",
                  "depth_m", "depth_d_m", "cmd_rudder_rad", "cmd_stern_rad", "cmd_bow_port_rad", "cmd_bow_stbd_rad",
                  "cmd_rpm", "sigma_heading", "sigma_depth")
LBL_COLUMNS = ("rx_time_s", "beacon_id", "innovation_m", "d2", "accepted", "reason")
_NAN = math.nan


def _f(x: Any) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return _NAN


class FlightLog:
    """Recorder of one flight; see the module docstring."""

    def __init__(self, rate_hz: float = 10.0, max_samples: int = 500_000, max_paths: int = 2_000,
                 max_ranges: int = 500_000) -> None:
        if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= 1000.0):
            raise ValueError("FlightLog rate_hz must be within (0, 1000]")
        self.period_s = 1.0 / rate_hz
        self.max_samples, self.max_paths, self.max_ranges = max_samples, max_paths, max_ranges
        self.samples: list[tuple[float, ...]] = []
        self.modes: list[str] = []  # mode names; the samples hold their index
        self.reasons: list[str] = []  # LBL outcome reasons; the range rows hold their index
        self.paths: list[tuple[float, np.ndarray]] = []
        self.ranges: list[tuple[float, ...]] = []
        self.next_t = -math.inf
        self.range_seq = 0
        self._path_obj: object = None
        self.record_errors = 0
        self.dropped = 0  # samples, paths or ranges beyond the caps
        self.first_error = ""
        self.counters: dict[str, Any] = {}

    def _code(self, table: list[str], name: str) -> int:
        try:
            return table.index(name)
        except ValueError:
            table.append(name)
            return len(table) - 1

    def record(self, t: float, ap: Any, out: Any) -> None:
        """One tick: the autopilot `ap` after its tick at time t produced `out` (a TickOutput)."""
        try:
            self._record(float(t), ap, out)
        except Exception as exc:  # noqa: BLE001 - logging must never stop the control loop
            self.record_errors += 1
            if not self.first_error:
                self.first_error = f"{type(exc).__name__}: {exc}"

    def _record(self, t: float, ap: Any, out: Any) -> None:
        if not math.isfinite(t):
            raise ValueError(f"non-finite tick time {t!r}")
        ekf = ap.ekf
        if ekf.range_seq != self.range_seq:  # every range outcome since the last tick
            new = ekf.range_seq - self.range_seq
            entries = list(ekf.recent_ranges)[-new:]
            self.dropped += new - len(entries)  # more than the filter's record holds arrived in one tick
            for _, t_rx, beacon, res in entries:
                if len(self.ranges) >= self.max_ranges:
                    self.dropped += 1
                    continue
                self.ranges.append((_f(t_rx), _f(beacon), _f(res.innovation_m), _f(res.d2), float(bool(res.accepted)),
                                    float(self._code(self.reasons, str(res.reason)))))
            self.range_seq = ekf.range_seq
        path = ap.mission.path
        if path is not self._path_obj:
            self._path_obj = path
            if path is not None:
                if len(self.paths) < self.max_paths:
                    self.paths.append((t, np.array(path, dtype=float).reshape(-1, 2)))
                else:
                    self.dropped += 1
        if t + 1e-9 < self.next_t:
            return
        self.next_t += self.period_s
        if self.next_t <= t:  # the first sample, or time jumped: restart the grid here
            self.next_t = t + self.period_s
        if len(self.samples) >= self.max_samples:
            self.dropped += 1
            return
        st = ap.steering
        fresh = st.last is not None and st.t_prev is not None and abs(st.t_prev - t) < 1e-6  # laws ran this tick
        sh, sd = (st.last.sigma_heading, st.last.sigma_depth) if fresh else (_NAN, _NAN)
        psi, depth = (st.last_psi, st.last_depth) if fresh else (_NAN, _NAN)
        if ekf.initialised:
            n, e = ekf.x[0], ekf.x[1]
            cn, ce = ekf.x[2], ekf.x[3]
            sig = ekf.position_sigma()
        else:
            n = e = cn = ce = sig = _NAN
        c = out.command
        mode = getattr(out.mode, "value", str(out.mode))
        self.samples.append((t, float(self._code(self.modes, mode)), _f(n), _f(e), _f(sig), _f(cn), _f(ce), _f(psi),
                             _f(out.psi_d_rad), _f(depth), _f(out.depth_d_m), _f(c[0]), _f(c[1]), _f(c[2]), _f(c[3]),
                             _f(c[4]), _f(sh), _f(sd)))
        self.counters = self._counters(ap)

    @staticmethod
    def _counters(ap: Any) -> dict[str, Any]:
        e = ap.ekf
        return {"ranges_accepted": e.ranges_accepted, "ranges_rejected": e.ranges_rejected,
                "rejected_by_reason": dict(e.rejected_by_reason), "dvl_accepted": e.dvl_accepted,
                "dvl_rejected": e.dvl_rejected, "fixes_accepted": e.fixes_accepted, "fixes_rejected": e.fixes_rejected,
                "reinits": e.reinits, "current_resets": e.current_resets, "input_faults": e.input_faults,
                "plans": ap.mission.plans, "failsafes": dict(ap.failsafes.active), "law": ap.steering.law_name}

    def arrays(self) -> dict[str, np.ndarray]:
        """The log as the arrays save() writes."""
        samples = np.array(self.samples, dtype=np.float64).reshape(-1, len(SAMPLE_COLUMNS))
        ranges = np.array(self.ranges, dtype=np.float64).reshape(-1, len(LBL_COLUMNS))
        starts = np.cumsum([0] + [len(p) for _, p in self.paths]).astype(np.int64)
        pts = np.concatenate([p for _, p in self.paths]) if self.paths else np.zeros((0, 2))
        meta = dict(self.counters, record_errors=self.record_errors, dropped=self.dropped,
                    first_error=self.first_error, rate_hz=1.0 / self.period_s)
        return {"samples": samples, "sample_columns": np.array(SAMPLE_COLUMNS),
                "modes": np.array(self.modes, dtype=str),
                "lbl": ranges, "lbl_columns": np.array(LBL_COLUMNS), "lbl_reasons": np.array(self.reasons, dtype=str),
                "path_t": np.array([t for t, _ in self.paths], dtype=np.float64), "path_start": starts,
                "path_ne": pts, "meta_json": np.array(json.dumps(meta, default=str))}

    def save(self, path: Path | str) -> None:
        """Write the .npz atomically: a crash never leaves half a file under the final name."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        np.savez_compressed(buf, **self.arrays())  # type: ignore[arg-type]  # numpy's stub: **kwds as allow_pickle
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_bytes(buf.getvalue())
        os.replace(tmp, path)

