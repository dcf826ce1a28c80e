"""The DVL's own current (autopilot.nav.water_track) and the collector's reading of a DVL sample's reference:
bottom track over ground, water track through the water, an unknown reference refused."""
from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.inputs import DVL_BOTTOM, DVL_WATER, InputCollector
from autopilot.nav.water_track import WaterTrackCurrent


def test_the_current_is_bottom_less_water_track_in_ned_low_passed_and_forgotten_when_stale():
    wt = WaterTrackCurrent(tc_s=10.0, max_age_s=2.0)
    assert wt.current(0.0) is None and wt.speed(0.0, -1.0) == -1.0
    # heading east: body x is east, body y south; over ground 1.0 ahead and 0.1 to starboard, through the
    # water 0.8 ahead and 0.2 to starboard -> the water moves 0.2 east and 0.1 north
    wt.update(0.0, (1.0, 0.1, 0.0), (0.8, 0.2, 0.0), 0.0, 0.0, math.pi / 2)
    assert wt.current(0.5) == pytest.approx([0.1, 0.2])
    assert wt.speed(0.5, -1.0) == pytest.approx(0.8)
    # a sample 1 s later with no current: a tenth of the way to it (tc 10 s)
    wt.update(1.0, (1.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.0, 0.0, math.pi / 2)
    assert wt.current(1.0) == pytest.approx([0.09, 0.18])
    wt.update(11.0, (1.3, 0.0, 0.0), (1.0, 0.0, 0.0), 0.0, 0.0, 0.0)  # 0.3 north, 10 s on: all the way
    assert wt.current(11.0) == pytest.approx([0.3, 0.0]) and wt.samples == 3
    assert wt.current(13.5) is None and wt.speed(13.5, -1.0) == -1.0  # 2.5 s without a sample


def _dvl(coll: InputCollector, reference: int, v=(1.25, -0.5, 0.125), valid: int = 1) -> None:
    coll.feed_fields("AUV_DVL", (valid, *v, reference))


def test_the_collector_keeps_bottom_and_water_track_apart_and_refuses_an_unknown_reference():
    coll = InputCollector()
    _dvl(coll, DVL_BOTTOM)
    _dvl(coll, DVL_WATER, (1.0, 0.25, 0.0))
    snap = coll._cur
    assert snap.dvl_body == (1.25, -0.5, 0.125) and snap.dvl_water_body == (1.0, 0.25, 0.0)
    _dvl(coll, 7, (9.0, 9.0, 9.0))  # not a reference this autopilot knows: not taken for bottom track
    assert snap.dvl_body == (1.25, -0.5, 0.125) and snap.rejected == 1
    _dvl(coll, DVL_WATER, (float("nan"), 0.0, 0.0))  # an invalid reading changes nothing
    _dvl(coll, DVL_WATER, (2.0, 0.0, 0.0), valid=0)
    assert snap.dvl_water_body == (1.0, 0.25, 0.0)
    assert np.isfinite(snap.dvl_body).all()
