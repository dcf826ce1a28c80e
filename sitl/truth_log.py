"""The simulator's truth log: per-step truth rows and the LBL replies with their truth, written as .npz, and a
hash of the arrays (bit-identical runs have identical hashes)."""
from __future__ import annotations

import hashlib
import io
from pathlib import Path

import numpy as np

from sitl.lbl import LblRange
from sitl.world import TRUTH_COLUMNS, truth_row

LBL_COLUMNS = ("t_s", "beacon_id", "range_m", "truth_range_m", "truth_outlier", "ping_time_s")


class TruthLog:
    def __init__(self) -> None:
        self.rows: list[list[float]] = []
        self.lbl: list[tuple[float, ...]] = []

    def add(self, row: list[float], ranges: list[LblRange]) -> None:
        self.rows.append(row)
        for r in ranges:
            self.lbl.append((r.time_s, r.beacon_id, r.range_m, r.truth_range_m, float(r.truth_outlier), r.ping_time_s))

    def add_parts(self, parts: tuple, ranges: list[LblRange]) -> None:
        """add(truth_row(*parts), ranges), with parts from World.truth_parts."""
        self.add(truth_row(*parts), ranges)

    def arrays(self) -> dict[str, np.ndarray]:
        truth = np.array(self.rows, dtype=np.float64).reshape(-1, len(TRUTH_COLUMNS))
        lbl = np.array(self.lbl, dtype=np.float64).reshape(-1, len(LBL_COLUMNS))
        return {"truth": truth, "lbl": lbl}

    def sha256(self) -> str:
        h = hashlib.sha256()
        for name, a in sorted(self.arrays().items()):
            h.update(name.encode())
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    def write(self, path: Path) -> None:
        """Atomically write the .npz (columns included), so a killed run never leaves half a file."""
        path.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        np.savez_compressed(buf, truth_columns=np.array(TRUTH_COLUMNS), lbl_columns=np.array(LBL_COLUMNS),
                            **self.arrays())  # type: ignore[arg-type]  # numpy stub: **dict vs allow_pickle: bool
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_bytes(buf.getvalue())
        tmp.replace(path)
