"""benchmarks.guided_hold's judgement: what counts as a hold, and the shares it reports."""
from __future__ import annotations

import math

import pytest

from benchmarks.guided_hold import held, summarise


def _r(current: float, max_off: float, reason: str = "time_limit", arrived: float | None = 200.0,
       circling: float | None = None, case: str = "1#0") -> dict:
    return {"case": case, "reason": reason, "current_m_s": current, "arrived_s": arrived, "circling_s": circling,
            "max_off_m": max_off, "depth_err_m": 0.3, "clearance_m": 40.0}


def test_a_hold_is_arrived_within_5_m_to_the_end_untouched_and_not_given_up():
    assert held(_r(0.2, 4.9))
    assert not held(_r(0.2, 5.1))
    assert not held(_r(0.2, 3.0, reason="obstacle"))
    assert not held(_r(0.2, math.nan, arrived=None))
    assert not held(_r(0.2, 3.0, circling=400.0))


def test_shares_split_at_the_strong_current_and_leave_still_water_and_the_plant_family_out():
    rows = [_r(0.2, 3.0), _r(0.3, 6.0), _r(0.12, 4.0), _r(0.12, 9.0), _r(0.0, 1.0, case="still"),
            _r(0.2, 3.0, circling=300.0, case="plant1#0")]
    s = summarise(rows)
    assert s["all"][:2] == (2, 4) and s["strong"][:2] == (1, 2) and s["weak"][:2] == (1, 2)
    lo, hi = s["all"][2:]
    assert lo == pytest.approx(0.15, abs=0.01) and hi == pytest.approx(0.85, abs=0.01)  # Wilson, 2 of 4
